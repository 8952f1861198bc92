"""The learner's logic without ROS: trial bags in, the next memory out, under a certificate and a
divergence guard, into a crash-safe store. The learner node and ``ilc learn`` both run it, so
learning offline on a directory of bags gives the node's memories bit for bit.

For each trial k, in order:

1. the bag must hold a complete trial of this scenario: its path inside the trial directory,
   not aborted, every topic there, the scenario's joints (any order: matched by name), sample
   period, length, injection and reference. Otherwise the trial is REJECTED, with the reason,
   and the memory in force stays;
2. the error norm e_k (RMS over joints and samples) is compared with the best trial's: above
   ``growth_tolerance`` times it (and, once the noise floor is measured, above the best memory's
   by more than ``growth_spreads`` measured non-repeating spreads: ``guard``) for
   ``growth_trials`` trials in a row, the guard ROLLS BACK: the
   best memory is in force again, and the learning bandwidth is narrowed (``bandwidth``) once,
   and further until the certificate no longer says may_diverge. A memory whose trial grew is
   never served again. After ``max_rollbacks`` rollbacks learning stops: the best memory is HELD
   (frozen) until an operator resets or rolls back the store;
3. otherwise the update about to be applied is certified (``ilc analyze``'s certificate of the
   law with its current bandwidth). A ``may_diverge`` verdict is not applied unless
   ``allow_may_diverge``: the bandwidth is narrowed step by step until the certificate passes
   (then UPDATED, saying so), and when no narrowing passes the memory is HELD;
4. the new memory is checked against the safety envelope (``envelope``: guard.max_abs, max_rate,
   and max_change from the memory the trial played): outside it, the update is HELD, or with
   guard.envelope_action clip the memory is clipped into it (UPDATED, the reason says which
   limits);
5. the new memory, its report and provenance, and the guard's state are committed together,
   with the noise floor estimator's state (``floor_tracking``): every report carries the floor
   measured so far and whether the trial is at it.

An identification trial (its bag records ``ilc.excitation``) is learned from the input it applied,
memory + excitation: an ILC step from that input, whose excitation share the law's contraction
decays.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import pathlib
import time
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ilc_core.certificate import Verdict
from ilc_core.learning import bandwidth
from ilc_core.identification.excitation import Excitation, excitation_of_recording
from ilc_core.learning.admission import (BagRefused, confine, identity_of, mismatch,
                                         parameters_digest, played_memory, played_trajectory,
                                         reordered, with_applied_values)
from ilc_core.learning.envelope import EnvelopeOutcome, EnvelopeResult, SafetyEnvelope
from ilc_core.learning.floor_tracking import FloorTracker
from ilc_core.learning.guard import GuardSettings, default_max_abs
from ilc_core.learning.records import Action, CertificateRecord, LearningReport
from ilc_core.learning.retention import RetentionPolicy, apply_retention
from ilc_core.learning.store import BestMemory, MemoryStore, StoreError, StoreState
from ilc_core.laws import StatefulLaw
from ilc_core.scenario.analysis import analyze
from ilc_core.trial import ILCInputError, Memory, MemoryProvenance, TrialData
from ilc_core.trial_bag import read_trial_bag, read_trial_bags, trial_index_of
from ilc_formats.parameter_files import Parameters


@dataclasses.dataclass(frozen=True)
class ServedMemory:
    """The memory for a trial, and why it is that one (``message`` empty when it was learned from
    the trial just before)."""

    memory: Memory
    memory_id: int
    message: str
    up_to_date: bool
    certificate: Optional[CertificateRecord]


class LawMayDiverge(ILCInputError):
    """A law change refused because its certificate says may_diverge (``certificate``: why)."""

    def __init__(self, message: str, certificate: CertificateRecord):
        super().__init__(message)
        self.certificate = certificate


class LearningSession:
    def __init__(self, scenario, store_directory, guard: GuardSettings = GuardSettings(),
                 learner: str = "ilc learn", trial_directory=None, require_digest: bool = False,
                 retention: RetentionPolicy = RetentionPolicy()):
        self.scenario = scenario
        self.guard = guard
        self.learner = learner
        self.retention = retention  # what a long run keeps of the memories (and of the bags)
        # refuse bags without our writer's seal (a user's recording)
        # instead of learning with a note
        self.require_digest = require_digest
        self.trial_directory = (None if trial_directory is None
                                else pathlib.Path(trial_directory).resolve())
        self.identity = identity_of(scenario)
        self.parameters_digest = parameters_digest(scenario.parameters)
        self.store = MemoryStore(store_directory, self.identity)
        plant = scenario.plant
        self._joints = tuple(plant.joint_names)
        self._reference = plant.reference.position
        self.envelope = self._envelope(guard)
        self._base_bandwidth_hz = (bandwidth.law_bandwidth_hz(scenario.law, plant.sample_period,
                                                              self._joints)
                                   if bandwidth.is_narrowable(scenario.law) else None)
        self._laws: Dict[int, object] = {0: scenario.law}
        self._certificates: Dict[int, CertificateRecord] = {}
        # the measured noise floor, as committed; what the trial being learned makes of it waits
        # in _pending_floor until the trial is committed
        self.floor = FloorTracker(self._joints, plant.sample_period)
        floor_state = self.store.floor_state()
        if floor_state is not None:
            self.floor.load_state(floor_state)
        self._pending_floor: Optional[FloorTracker] = None
        law_state = self.store.law_state()
        if law_state is not None:
            if not isinstance(scenario.law, StatefulLaw):
                raise ILCInputError(f"memory store {self.store.directory}: the "
                                    f"{scenario.law.name} law keeps no state between trials, "
                                    f"the store has {sorted(law_state)}")
            scenario.law.load_state(law_state)
        elif self.store.state.learned and isinstance(scenario.law, StatefulLaw):
            raise ILCInputError(f"memory store {self.store.directory}: the {scenario.law.name} "
                                "law keeps an estimate between trials, and the store has none: "
                                "cannot resume it")

    # ----------------------------------------------------------------- laws and certificates
    @property
    def narrowable(self) -> bool:
        return self._base_bandwidth_hz is not None

    def bandwidth_hz(self, narrowings: int) -> Optional[float]:
        if not self.narrowable:
            return None
        return bandwidth.narrowed_cutoff_hz(self._base_bandwidth_hz, self.guard.narrowing_factor,
                                            narrowings)

    def law(self, narrowings: int):
        if narrowings not in self._laws:
            self._laws[narrowings] = bandwidth.narrowed(self.scenario.law,
                                                        self.bandwidth_hz(narrowings))
        return self._laws[narrowings]

    def certificate(self, narrowings: int) -> CertificateRecord:
        """The certificate of the law after ``narrowings`` narrowings (cached: it depends on the
        law only)."""
        if narrowings not in self._certificates:
            # The frequency test always; the lifted test of the whole trial only up to
            # guard.lifted_max_samples (seconds per law for a 9 s trial at 400 us, and the guard
            # may try a dozen narrowings; ilc analyze gives it at full length).
            self._certificates[narrowings] = self._certificate_of(self.scenario,
                                                                  self.law(narrowings))
        return self._certificates[narrowings]

    def _certificate_of(self, scenario, law) -> CertificateRecord:
        limit = min(self.guard.lifted_max_samples, scenario.parameters.integer(
            "certificate.max_lifted_samples", self.guard.lifted_max_samples, minimum=0))
        parameters = Parameters({**scenario.parameters.as_dict(),
                                 "certificate.max_lifted_samples": limit},
                                scenario.parameters.source)
        scenario = dataclasses.replace(scenario, law=law, parameters=parameters)
        return CertificateRecord.from_analysis(analyze(scenario), scenario.margin)

    # ----------------------------------------------------------------- serving
    def memory_for(self, trial_index: int) -> ServedMemory:
        """The memory for trial ``trial_index`` (0: the latest), and why it is that one."""
        state = self.store.state
        k = state.next_trial_index if trial_index == 0 else int(trial_index)
        certificate = self.certificate(state.narrowings)
        if k > state.next_trial_index:
            memory_id = state.memory_in_force
            message = (f"no memory for trial {k} yet: trial {k - 1} has not been learned "
                       f"(the latest learned is "
                       f"{'none' if not state.learned else f'trial {state.learned[-1]}'}); "
                       f"serving the memory in force, {self.describe_memory(memory_id)}")
            return ServedMemory(self.store.memory(memory_id), memory_id, message, False,
                                certificate)
        memory_id = state.memory_for.get(k)
        if memory_id is None:
            raise ILCInputError(f"no memory was ever in force for trial {k} "
                                f"(the store starts at trial {min(state.memory_for)})")
        message = ""
        if memory_id != k and k > 1:
            learned = k - 1 in state.learned
            why = (self.store.report(k - 1).reason if learned
                   else f"trial {k - 1} was never learned from")
            message = f"serving {self.describe_memory(memory_id)} for trial {k}: {why}"
        return ServedMemory(self.store.memory(memory_id), memory_id, message, not message,
                            certificate)

    @staticmethod
    def describe_memory(memory_id: int) -> str:
        """A memory in words, for the reports and the log."""
        return "the zero memory" if memory_id == 0 else f"the memory learned for trial {memory_id}"

    # ----------------------------------------------------------------- learning
    def learn_bag(self, bag_path, trial_index: int = 0, dry_run: bool = False) -> LearningReport:
        """Learn from one trial bag; a bag that cannot be learned from gives a REJECTED report."""
        began = time.perf_counter()
        try:
            path = (confine(bag_path, self.trial_directory) if self.trial_directory
                    else pathlib.Path(bag_path))
        except BagRefused as error:  # not a byte is read from outside the trial directory
            return self._reject(int(trial_index), str(bag_path), str(error), began, dry_run)
        try:
            # played: what a ros2_control recording (controller_state) is checked against
            record = read_trial_bag(path, trial_index=trial_index or None, allow_aborted=True,
                                    require_digest=self.require_digest,
                                    played=played_trajectory(self.scenario, self.store,
                                                             int(trial_index)))
        except ILCInputError as error:
            # the trial still ended: the announcement (or what the bag's metadata says) names it
            return self._reject(int(trial_index) or trial_index_of(path), str(path), str(error),
                                began, dry_run)
        return self._learn_record(record, int(trial_index) or record.trial.trial_index, str(path),
                                  dry_run, began)

    def note_aborted(self, trial_index: int, bag_path, reason: str) -> LearningReport:
        """Trial ``trial_index`` was announced aborted: REJECTED without reading its bag (it may
        hold nothing at all); the next trial plays the memory in force."""
        return self._reject(int(trial_index), str(bag_path),
                            f"trial {trial_index} was aborted ({reason}): not learned from",
                            time.perf_counter(), False)

    def learn_recording(self, bag_path, dry_run: bool = False) -> List[LearningReport]:
        """Every trial of a bag not learned yet, in order: a user's ``ros2 bag record`` of the live
        topics may hold several. A bag that cannot be read at all gives one REJECTED report."""
        began = time.perf_counter()
        try:
            path = (confine(bag_path, self.trial_directory) if self.trial_directory
                    else pathlib.Path(bag_path))
            records = read_trial_bags(path, allow_aborted=True, require_digest=self.require_digest,
                                      played=played_trajectory(self.scenario, self.store))
        except ILCInputError as error:
            k = 0 if isinstance(error, BagRefused) else trial_index_of(bag_path)
            return [self._reject(k, str(bag_path), str(error), began, dry_run)]
        reports = []
        for record in records:
            k = record.trial.trial_index
            if k in self.store.state.learned or 0 < k < self.store.state.next_trial_index:
                continue  # learned already (announced, or an earlier look at this directory)
            reports.append(self._learn_record(record, k, str(path), dry_run, time.perf_counter()))
        return reports

    def _learn_record(self, record, k: int, path: str, dry_run: bool,
                      began: float) -> LearningReport:
        if record.outcome != "complete":
            return self._reject(k, path,
                                f"trial {k} was aborted ({record.abort_reason}): not learned from",
                                began, dry_run)
        names = record.trial.joint_names
        if set(names) != set(self._joints):
            missing, extra = (sorted(set(self._joints) - set(names)),
                              sorted(set(names) - set(self._joints)))
            return self._reject(k, path,
                                f"the trial's joints {list(names)} are not the scenario's "
                                f"{list(self._joints)}"
                                + (f": {missing} missing" if missing else "")
                                + (f", {extra} extra" if extra else ""), began, dry_run)
        trial = reordered(record.trial, self._joints)
        if trial.trial_index != k:
            trial = dataclasses.replace(trial, trial_index=k)
        try:
            excitation = excitation_of_recording(record.custom_data)
        except ILCInputError as error:
            return self._reject(k, path, str(error), began, dry_run)
        return self.learn_trial(trial, record.memory, path, dry_run, began, excitation,
                                bag_notes=record.notes)

    def learn_trial(self, trial: TrialData, played: Optional[Memory], bag_path: str = "",
                    dry_run: bool = False, began: Optional[float] = None,
                    excitation: Optional[Excitation] = None,
                    bag_notes: Sequence[str] = ()) -> LearningReport:
        """Learn from ``trial``, which played the memory ``played`` (plus ``excitation``, if
        any)."""
        began = time.perf_counter() if began is None else began
        k = int(trial.trial_index)
        problem = mismatch(trial, self.identity, self._reference) or self._order_problem(k)
        if problem:
            return self._reject(k, bag_path, problem, began, dry_run)
        state = self.store.state
        played = played_memory(trial, played, self._joints)
        norms = trial.error_norms()
        rms = tuple(norms["rms"][joint] for joint in self._joints)
        error_norm = float(np.sqrt(np.mean(np.square(rms))))
        served_id = state.memory_for.get(k, state.memory_in_force)
        # What the trial played is what was served unless the controller fell back (zeros after a
        # timeout, a refusal): then the error says nothing about the served memory.
        played_ours = np.array_equal(played.values, self.store.memory(served_id).values)
        prior_floor = self.floor.record  # what the guard judges this trial against
        # an identification trial's error holds its excitation's response: no noise
        tracker = (self.floor.observed(trial.error) if played_ours and excitation is None
                   else self.floor)
        floor = tracker.record
        best = state.best
        if played_ours and (best is None or error_norm < best.error_norm):
            best = BestMemory(served_id, k, error_norm,
                              floor_norm=None if floor is None else floor.floor_norm,
                              spread=None if floor is None else floor.error_norm_spread)
        grows, growth_reason = self.guard.growth(error_norm, state.best, prior_floor)
        streak = state.growth_streak + 1 if grows else 0
        common = dict(trial_index=k, bag_path=bag_path, joint_names=self._joints, rms_error=rms,
                      max_abs_error=tuple(norms["max_abs"][joint] for joint in self._joints),
                      floor=floor, at_floor=() if floor is None else floor.at_floor(rms))
        self._pending_floor = tracker
        notes = tuple(bag_notes) + (() if played_ours else (
            f"trial {k} did not play the memory served for it "
            f"({self.describe_memory(served_id)})",))
        if excitation is not None:
            notes += (f"identification trial ({excitation.kind.value}, seed {excitation.seed}): "
                      "an update starts from the input it applied, memory + excitation",)
        if grows and streak >= self.guard.growth_trials:
            # the memory goes back: the floor is measured afresh (and the report says what the
            # trial was judged against)
            self._pending_floor = self.floor.restarted()
            common.update(floor=prior_floor,
                          at_floor=() if prior_floor is None else prior_floor.at_floor(rms))
            return self._roll_back(state, common, growth_reason, streak, best, notes, began,
                                   dry_run)
        if state.frozen:
            new_state = self._advance(state, k, state.memory_in_force, best, streak,
                                      state.narrowings)
            report = LearningReport(**common, action=Action.HELD, reason=(
                f"learning stopped after {state.rollbacks} rollback(s): "
                f"{self.describe_memory(state.memory_in_force)} stays in force "
                "(reset the store, roll it back, or retune the law to learn again)"),
                next_trial_index=k + 1, memory_in_force=state.memory_in_force,
                certificate=self.certificate(state.narrowings),
                learning_bandwidth_hz=self.bandwidth_hz(state.narrowings),
                update_seconds=time.perf_counter() - began, notes=notes)
            return self._commit(new_state, report, None, dry_run)
        narrowings, reason = self._certified_narrowings(state.narrowings)
        if narrowings is None:
            new_state = self._advance(state, k, state.memory_in_force, best, streak,
                                      state.narrowings)
            report = LearningReport(**common, action=Action.HELD, reason=reason,
                                    next_trial_index=k + 1, memory_in_force=state.memory_in_force,
                                    certificate=self.certificate(state.narrowings),
                                    learning_bandwidth_hz=self.bandwidth_hz(state.narrowings),
                                    update_seconds=time.perf_counter() - began, notes=notes)
            return self._commit(new_state, report, None, dry_run)
        law = self.law(narrowings)
        if dry_run and isinstance(law, StatefulLaw):  # a dry run must not move the law's estimate
            law = copy.deepcopy(law)
        certificate = self.certificate(narrowings)
        try:
            memory = law.update(trial, with_applied_values(played, trial) if excitation
                                else played).memory
        except ILCInputError as error:  # e.g. a signal the law needs was not recorded
            return self._reject(k, bag_path, f"the {law.name} update refused the trial: {error}",
                                began, dry_run)
        checked = self.envelope.check(memory, played) if self.envelope.limited else None
        if checked is not None and checked.held:
            return self._held_by_envelope(state, common, checked, reason, best, streak, narrowings,
                                          notes, began, dry_run)
        if checked is not None and checked.record.outcome is EnvelopeOutcome.CLIPPED:
            memory, reason = checked.memory, (f"{reason}; clipped by the safety envelope: "
                                              f"{checked.record.summary}")
        memory = dataclasses.replace(memory, provenance=self._provenance(
            memory, k, bag_path, certificate, rms, narrowings, checked))
        new_state = self._advance(state, k, k + 1, best, streak, narrowings, new_memory=k + 1)
        report = LearningReport(**common, action=Action.UPDATED, reason=reason,
                                next_trial_index=k + 1, memory_in_force=k + 1,
                                certificate=certificate,
                                learning_bandwidth_hz=self.bandwidth_hz(narrowings),
                                update_seconds=time.perf_counter() - began, notes=notes,
                                envelope=None if checked is None else checked.record)
        return self._commit(new_state, report, memory, dry_run)

    def _held_by_envelope(self, state: StoreState, common: dict, checked: EnvelopeResult,
                          reason: str, best, streak: int, narrowings: int, notes, began,
                          dry_run) -> LearningReport:
        """The memory learned is outside the safety envelope: the memory in force stays (the law's
        own estimate, if it keeps one, has still learned from the trial)."""
        k = common["trial_index"]
        new_state = self._advance(state, k, state.memory_in_force, best, streak, narrowings)
        report = LearningReport(**common, action=Action.HELD, reason=(
            f"update held by the safety envelope ({checked.record.summary}): "
            f"{self.describe_memory(state.memory_in_force)} stays in force"),
            next_trial_index=k + 1, memory_in_force=state.memory_in_force,
            certificate=self.certificate(narrowings),
            learning_bandwidth_hz=self.bandwidth_hz(narrowings),
            update_seconds=time.perf_counter() - began,
            notes=notes + (reason,), envelope=checked.record)
        return self._commit(new_state, report, None, dry_run)

    def _roll_back(self, state: StoreState, common: dict, growth_reason: str, streak: int, best,
                   notes, began, dry_run) -> LearningReport:
        """The best memory back in force, the band narrowed until it certifies (or learning
        stopped)."""
        k, previous = common["trial_index"], state.best
        rollbacks = state.rollbacks + 1
        reason = (f"{growth_reason} (trial {previous.trial_index}) for {streak} trial(s): "
                  f"{self.describe_memory(previous.memory_id)} is back in force")
        narrowings = state.narrowings
        if self.narrowable and narrowings < self.guard.max_narrowings:
            narrowings += 1
            while (narrowings < self.guard.max_narrowings
                   and self.certificate(narrowings).verdict == Verdict.MAY_DIVERGE):
                narrowings += 1
            reason += f"; learning bandwidth narrowed to {self.bandwidth_hz(narrowings):.4g} Hz"
        elif not self.narrowable:
            reason += "; the bandwidth of this law cannot be narrowed"
        frozen = rollbacks > self.guard.max_rollbacks
        if frozen:
            reason += (f"; rollback {rollbacks} of at most {self.guard.max_rollbacks}: "
                       f"learning stops")
        new_state = dataclasses.replace(self._advance(state, k, previous.memory_id, best, 0,
                                                      narrowings),
                                        rollbacks=rollbacks, frozen=frozen)
        report = LearningReport(**common, action=Action.ROLLED_BACK, reason=reason,
                                next_trial_index=k + 1, memory_in_force=previous.memory_id,
                                certificate=self.certificate(narrowings),
                                learning_bandwidth_hz=self.bandwidth_hz(narrowings),
                                update_seconds=time.perf_counter() - began, notes=notes)
        return self._commit(new_state, report, None, dry_run)

    def _certified_narrowings(self, narrowings: int) -> Tuple[Optional[int], str]:
        """(narrowings to learn with, reason), or (None, why the update is held)."""
        certificate = self.certificate(narrowings)
        if certificate.verdict != Verdict.MAY_DIVERGE:
            return narrowings, f"learned: certificate {certificate.verdict.replace('_', ' ')}"
        if self.guard.allow_may_diverge:
            return narrowings, (f"learned although the certificate says may diverge "
                                f"(guard.allow_may_diverge): {certificate.summary}")
        if not self.narrowable:
            return None, (f"update held: the certificate says may diverge "
                          f"({certificate.summary}) and this law's bandwidth cannot be narrowed; "
                          "set guard.allow_may_diverge to force it")
        for candidate in range(narrowings + 1, self.guard.max_narrowings + 1):
            narrowed = self.certificate(candidate)
            if narrowed.verdict != Verdict.MAY_DIVERGE:
                return candidate, (f"the law as it stood may diverge ({certificate.summary}); "
                                   f"learned with the bandwidth narrowed to "
                                   f"{self.bandwidth_hz(candidate):.4g} Hz, where the "
                                   f"certificate says {narrowed.verdict.replace('_', ' ')}")
        return None, (f"update held: the certificate says may diverge ({certificate.summary}), "
                      f"also with the bandwidth narrowed to "
                      f"{self.bandwidth_hz(self.guard.max_narrowings):.4g} Hz")

    def _order_problem(self, k: int) -> str:
        state = self.store.state
        if k < 1:
            return "the trial index is unknown (0): give it, or learn from a bag that records it"
        if k in state.learned:
            return (f"trial {k} was already learned from "
                    f"(action {self.store.report(k).action.value})")
        if k < state.next_trial_index:
            return (f"trial {k} is older than the next trial expected, {state.next_trial_index}: "
                    f"trials are learned in order")
        return ""

    def _provenance(self, memory: Memory, k: int, bag_path: str, certificate: CertificateRecord,
                    rms, narrowings: int,
                    checked: Optional[EnvelopeResult] = None) -> MemoryProvenance:
        details = dict(memory.provenance.details)
        details.update({"certificate": certificate.verdict,
                        "certificate_summary": certificate.summary,
                        "error_rms": json.dumps(dict(zip(self._joints, rms))),
                        "reference_digest": self.identity.reference_digest,
                        "scenario": self.scenario.name})
        if narrowings:
            details["learning_bandwidth_hz"] = repr(self.bandwidth_hz(narrowings))
        if checked is not None:
            details["safety_envelope"] = (f"{checked.record.outcome.value}: "
                                          f"{checked.record.summary}")
        return MemoryProvenance(law=self.scenario.law.name, source_trial_index=k,
                                source_bags=(bag_path,) if bag_path else (), learner=self.learner,
                                parameters_digest=self.parameters_digest, details=details)

    @staticmethod
    def _advance(state: StoreState, k: int, memory_id: int, best, streak: int, narrowings: int,
                 new_memory: Optional[int] = None) -> StoreState:
        return dataclasses.replace(
            state, next_trial_index=k + 1, memory_for={**state.memory_for, k + 1: memory_id},
            learned=state.learned + (k,),
            memories=state.memories + ((new_memory,) if new_memory is not None else ()),
            best=best, growth_streak=streak, narrowings=narrowings)

    def _reject(self, k: int, bag_path: str, reason: str, began: float,
                dry_run: bool) -> LearningReport:
        self._pending_floor = None  # a rejected trial is no measurement of the floor
        state = self.store.state
        report = LearningReport(trial_index=k, bag_path=bag_path, action=Action.REJECTED,
                                reason=reason, next_trial_index=state.next_trial_index,
                                memory_in_force=state.memory_in_force,
                                certificate=self.certificate(state.narrowings),
                                learning_bandwidth_hz=self.bandwidth_hz(state.narrowings),
                                update_seconds=time.perf_counter() - began)
        # A rejected trial k still ends trial k: the next one plays the memory in force. A bag of
        # an unknown, old or already learned trial changes nothing.
        if dry_run or k < state.next_trial_index or k in state.learned:
            return report
        new_state = dataclasses.replace(state, next_trial_index=k + 1,
                                        memory_for={**state.memory_for,
                                                    k + 1: state.memory_in_force},
                                        learned=state.learned + (k,))
        report = dataclasses.replace(report, next_trial_index=k + 1)
        return self._commit(new_state, report, None, False)

    def _commit(self, state: StoreState, report: LearningReport, memory: Optional[Memory],
                dry_run: bool) -> LearningReport:
        floor, self._pending_floor = self._pending_floor, None
        if not dry_run:
            law = self.scenario.law
            law_state = law.state() if isinstance(law, StatefulLaw) else None
            previous = self.store.state
            self.store.commit(state, report, memory, law_state=law_state,
                              floor_state=None if floor is None else floor.state())
            if floor is not None:
                self.floor = floor
            try:
                apply_retention(self.retention, self.store, previous, self.trial_directory)
            except StoreError:
                # the trial is committed; what was not pruned is pruned with a later one
                pass
        return report

    # ----------------------------------------------------------------- operator actions
    def rollback(self, trial_index: int) -> str:
        """Put the memory that was in force for ``trial_index`` back in force for the next
        trial."""
        state = self.store.state
        if trial_index not in state.memory_for:
            raise ILCInputError(f"no memory was in force for trial {trial_index}; known trials: "
                                f"{sorted(state.memory_for)}")
        memory_id = state.memory_for[trial_index]
        floor = self.floor.restarted()  # another memory: its floor is measured afresh
        self.store.commit(dataclasses.replace(
            state, memory_for={**state.memory_for, state.next_trial_index: memory_id}),
            floor_state=floor.state())
        self.floor = floor
        return f"{self.describe_memory(memory_id)} (in force for trial {trial_index}) " \
               f"is in force for trial {state.next_trial_index}"

    def set_guard(self, guard: GuardSettings) -> None:
        """Another guard for the next update (a user changed guard.* at run time)."""
        # ILCInputError (a list of the wrong length) before anything changes
        envelope = self._envelope(guard)
        if guard.lifted_max_samples != self.guard.lifted_max_samples:
            self._certificates.clear()  # certified with another lifted limit: afresh
        self.guard, self.envelope = guard, envelope

    def _envelope(self, guard: GuardSettings) -> SafetyEnvelope:
        return guard.envelope(self._joints, default_max_abs(self.scenario.parameters,
                                                            len(self._joints),
                                                            self.identity.injection))

    def retune(self, scenario) -> str:
        """Learn on with ``scenario``'s law (a user changed law.* at run time). The scenario must
        be the store's (same joints, sample period, reference, injection, law type); the guard
        starts afresh: no narrowing, not frozen. A law whose certificate says may_diverge is
        refused (LawMayDiverge, nothing changed) unless ``guard.allow_may_diverge``."""
        identity = identity_of(scenario)
        problem = self.identity.mismatch(identity)
        if problem:
            raise ILCInputError(f"cannot learn on with this change: {problem}")
        previous = self.scenario.law
        # the new law's own estimate: the session is still as it was
        if isinstance(scenario.law, StatefulLaw) and isinstance(previous, StatefulLaw):
            scenario.law.load_state(previous.state())
        certificate = self._certificate_of(scenario, scenario.law)  # before anything is committed
        if certificate.verdict == Verdict.MAY_DIVERGE and not self.guard.allow_may_diverge:
            raise LawMayDiverge(f"refused: the law would not be certified, it may diverge "
                                f"({certificate.summary}); "
                                "set guard.allow_may_diverge true to learn with it anyway",
                                certificate)
        self.scenario = scenario
        self._base_bandwidth_hz = (bandwidth.law_bandwidth_hz(scenario.law,
                                                              scenario.plant.sample_period,
                                                              self._joints)
                                   if bandwidth.is_narrowable(scenario.law) else None)
        self._laws, self._certificates = {0: scenario.law}, {0: certificate}
        self.parameters_digest = parameters_digest(scenario.parameters)
        state = self.store.state
        # the floor estimate stays: the memory in force and the arm's noise are what they were
        self.store.commit(dataclasses.replace(state, narrowings=0, rollbacks=0, frozen=False,
                                              growth_streak=0))
        return f"law retuned for the next update: certificate {self.certificate(0).summary}"

    def reset(self) -> str:
        self.store.reset()
        self.floor.reset()
        if isinstance(self.scenario.law, StatefulLaw):
            self.scenario.law.reset()
        return "memory store emptied: the next trial plays the zero memory"
