"""One trial, sample by sample: the control step, the recording buffers and the safety checks.

The node hands every joint state it receives to :meth:`TrialLoop.step`, which answers with the
command to send (or None for a state that is not the trial's next sample). Sample n is the state
stamped t0 + n T (t0 the stamp of the first state after the reset); as in
``ilc_core.simulation`` the row n of the record holds that state and what was computed
from it. The loop ends after the reference's last sample; an error above the bound, a joint
missing from the states or a skipped sample raises TrialAborted. On an identification trial the
feedforward applied is the memory plus the excitation; the bag records the memory alone as
memory_played and the excitation's numbers as custom data ``ilc.excitation``, which regenerate it
exactly. A state without velocities (a joint_state_broadcaster of joints without a velocity
interface) has them derived from the positions (joint_state_input.py), and the bag's custom data
``ilc.velocity_source`` says which the PD used. No rclpy here.
"""

from __future__ import annotations

import enum
import time
from typing import List, Optional, Sequence

import numpy as np

from ilc_core.identification.excitation import CUSTOM_DATA_KEY, Excitation
from ilc_core.trajectories import Reference, quintic_point_to_point
from ilc_core.trial_bag import OUTCOME_ABORTED, OUTCOME_COMPLETE, TrialRecording

from .feedback_law import FeedbackLaw
from .feedforward import MemoryChoice, zero_memory
from .joint_state_input import (DERIVATION, DERIVATION_KEY, VELOCITY_SOURCE_KEY,
                                BackwardDifference, VelocitySource, velocity_source)


class Phase(enum.Enum):
    """Where the node's trial sequence is (trial_runner.py): fetch the memory, wait for the
    hand-over from the between-trials hold, reset (or reposition), run, write the bag (on the
    writer's thread; the next trial waits for its announcement), idle."""

    IDLE = "idle"
    FETCHING = "fetching memory"
    HANDING_OVER = "waiting for the hand-over"
    RESETTING = "resetting"
    MOVING = "repositioning"
    RUNNING = "running"
    WRITING = "writing its bag"


class TrialAborted(Exception):
    """The trial cannot go on; ``str()`` is the reason recorded and announced. ``release``: the
    feedback itself cannot be trusted (a tracking error beyond the bound, a state that is not
    finite or lacks a joint), so the arm is let go rather than held (between_trials.py)."""

    def __init__(self, reason: str, release: bool = False):
        super().__init__(reason)
        self.release = release


def joint_indices(law: FeedbackLaw, names: Sequence[str]):
    """(index of each tracked joint, of each fed-back joint) in a joint state naming ``names``;
    TrialAborted (release) naming the joints it lacks."""
    missing = [name for name in law.tracked + law.fed_back if name not in names]
    if missing:
        raise TrialAborted(f"joint_states has no joint(s) {sorted(set(missing))}; it names "
                           f"{list(names)}",
                           release=True)
    return (np.array([names.index(name) for name in law.tracked]),
            np.array([names.index(name) for name in law.fed_back]))


class SilenceWatchdog:
    """Trips when no joint state came for ``timeout`` s of wall time (steady clock)."""

    def __init__(self, timeout: float, clock=time.monotonic):
        self.timeout, self._clock = float(timeout), clock
        self.last = clock()

    def feed(self) -> None:
        self.last = self._clock()

    def expired(self) -> Optional[str]:
        silence = self._clock() - self.last
        if silence > self.timeout:
            return f"watchdog: no joint_states for {silence:.3f} s (limit {self.timeout:g} s)"
        return None


class TrialLoop:
    """Plays ``reference`` with the memory of ``choice`` (plus ``excitation``, if any) through
    ``law``, recording every sample."""

    def __init__(self, law: FeedbackLaw, reference: Reference, choice: MemoryChoice,
                 trial_index: int,
                 max_position_error: Optional[np.ndarray] = None, keep_raw_states: bool = True,
                 excitation: Optional[Excitation] = None):
        if reference.joint_names != law.tracked:
            raise ValueError(f"reference joints {list(reference.joint_names)} are not the law's "
                             f"{list(law.tracked)}")
        self.law, self.reference, self.choice, self.trial_index = (law, reference, choice,
                                                                   int(trial_index))
        self.n_samples, n_joints = reference.n_samples, law.n_joints
        self.max_position_error = max_position_error
        shape = (self.n_samples, n_joints)
        self.stamps_ns = np.zeros(self.n_samples, dtype=np.int64)
        self.position, self.velocity = np.zeros(shape), np.zeros(shape)
        self.feedback, self.command, self.error = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        self.excitation = excitation if excitation is not None and excitation.enabled else None
        # v_k as applied (a copy: the memory stays)
        self.feedforward = np.array(choice.values, dtype=float)
        if self.excitation is not None:
            self.feedforward += self.excitation.signal(self.n_samples, reference.sample_period,
                                                       n_joints)
        self.raw_states: Optional[List[bytes]] = [] if keep_raw_states else None
        self.count = 0                       # samples done
        self._start_ns: Optional[int] = None
        self._period_ns = reference.sample_period * 1e9
        self._names_seen = None
        self._tracked_index = self._fed_back_index = None
        # the velocities of states that have none (joint_state_input.py), and how many were
        self._derivation = BackwardDifference(reference.sample_period)
        self.derived_count = 0

    @property
    def velocity_source(self) -> VelocitySource:
        return velocity_source(self.count, self.derived_count)

    @property
    def finished(self) -> bool:
        return self.count >= self.n_samples

    @property
    def last_position(self) -> Optional[np.ndarray]:
        """The tracked joints' position measured last (None before the first sample)."""
        return self.position[self.count - 1].copy() if self.count else None

    def _index_joints(self, names: Sequence[str]) -> None:
        self._tracked_index, self._fed_back_index = joint_indices(self.law, list(names))
        self._names_seen = names  # the caller's object: the next state's is the same one

    def step(self, stamp_ns: int, names: Sequence[str], positions, velocities,
             raw: Optional[bytes] = None) -> Optional[np.ndarray]:
        """The command row for this state (actuated joints' order), or None if it is not the next
        sample."""
        if self.finished:
            return None
        if self._start_ns is None:
            self._start_ns = int(stamp_ns)
        index = int(round((stamp_ns - self._start_ns) / self._period_ns))
        if index < self.count:
            # a state seen already (lockstep republishes the waiting one)
            return None
        if index > self.count:
            raise TrialAborted(f"missed joint states: expected sample {self.count}, "
                               f"got sample {index} "
                               f"(t = {(stamp_ns - self._start_ns) * 1e-9:.6f} s)")
        if names is not self._names_seen:  # a reader hands out one names object per layout
            self._index_joints(names)
        positions, velocities = (np.asarray(positions, dtype=float),
                                 np.asarray(velocities, dtype=float))
        if velocities.size == 0 and positions.size == len(names):
            velocities = self._derivation.velocities(stamp_ns, names, positions)
            self.derived_count += 1
        elif positions.size != len(names) or velocities.size != len(names):
            raise TrialAborted(f"joint_states at {stamp_ns * 1e-9:.6f} s has {len(names)} names, "
                               f"{positions.size} "
                               f"positions and {velocities.size} velocities", release=True)
        n = index
        q, qd = positions[self._tracked_index], velocities[self._tracked_index]
        reference_position, reference_velocity = (self.reference.position[n],
                                                  self.reference.velocity[n])
        # count_nonzero: np.all/np.any cost microseconds each on arrays this small
        if (np.count_nonzero(np.isfinite(q)) != q.size
                or np.count_nonzero(np.isfinite(qd)) != qd.size):
            raise TrialAborted(f"joint_states at sample {n} has a non-finite position or velocity",
                               release=True)
        self.law.compute(reference_position, reference_velocity, q, qd,
                         positions[self._fed_back_index], velocities[self._fed_back_index],
                         self.feedforward[n], self.feedback[n], self.command[n])
        np.subtract(reference_position, q, out=self.error[n])
        self.stamps_ns[n], self.position[n], self.velocity[n] = stamp_ns, q, qd
        if self.raw_states is not None and raw is not None:
            self.raw_states.append(raw)
        self.count = n + 1
        bound = self.max_position_error
        if bound is not None and np.count_nonzero(np.abs(self.error[n]) > bound):
            joint = int(np.argmax(np.abs(self.error[n]) - bound))
            raise TrialAborted(f"watchdog: tracking error {self.error[n, joint]:+.4f} rad of "
                               f"joint {self.law.tracked[joint]} at t = "
                               f"{n * self.reference.sample_period:.4f} s exceeds "
                               f"the bound {bound[joint]:g} rad", release=True)
        return self.command[n]

    def hand_over(self, outcome: str = OUTCOME_COMPLETE, abort_reason: str = "",
                  extra_custom_data=None) -> TrialRecording:
        """:meth:`recording`, for another thread to write: the loop's buffers become read-only, so
        that nothing the writer reads can change under it (the loop records no more)."""
        recording = self.recording(outcome, abort_reason, extra_custom_data)
        for buffer in (self.stamps_ns, self.position, self.velocity, self.feedback, self.command,
                       self.error, self.feedforward):
            buffer.setflags(write=False)
        self.raw_states = None  # the list is the recording's now
        return recording

    def recording(self, outcome: str = OUTCOME_COMPLETE, abort_reason: str = "",
                  extra_custom_data=None) -> TrialRecording:
        """What was recorded, for the bag (rows beyond ``count`` are not written)."""
        if outcome == OUTCOME_COMPLETE and not self.finished:
            outcome, abort_reason = OUTCOME_ABORTED, (abort_reason or f"ended after {self.count} "
                                                      f"of {self.n_samples} samples")
        raw = (self.raw_states if self.raw_states is not None
               and len(self.raw_states) == self.count else None)
        custom = dict(extra_custom_data or {})
        source = self.velocity_source
        custom[VELOCITY_SOURCE_KEY] = source.value
        if source is not VelocitySource.MEASURED:
            custom[DERIVATION_KEY] = DERIVATION
        if self.excitation is not None:
            custom[CUSTOM_DATA_KEY] = self.excitation.to_json()
        return TrialRecording(
            trial_index=self.trial_index, joint_names=self.law.tracked,
            actuated_joint_names=self.law.actuated,
            sample_period=self.reference.sample_period, n_samples=self.n_samples,
            stamps_ns=self.stamps_ns,
            reference_position=self.reference.position, reference_velocity=self.reference.velocity,
            position=self.position, velocity=self.velocity, feedback_effort=self.feedback,
            feedforward=self.feedforward, command=self.command, memory=self.choice.memory,
            injection=self.law.injection, n_recorded=self.count, joint_states_raw=raw,
            outcome=outcome, abort_reason=abort_reason, memory_status=self.choice.status,
            memory_reason=self.choice.reason,
            extra_custom_data=custom)


def repositioning_loop(law: FeedbackLaw, reference: Reference, names: Sequence[str], positions,
                       move_duration: float, settle_time: float) -> TrialLoop:
    """Move mode: a quintic from where the arm is (``positions`` by ``names``) to the reference's
    start, then held for ``settle_time``; the PD alone, not recorded."""
    joints, period = law.tracked, reference.sample_period
    now = np.asarray(positions, dtype=float)[[list(names).index(name) for name in joints]]
    move = quintic_point_to_point(joints, now, reference.position[0], move_duration,
                                  move_duration + settle_time,
                                  period, description="repositioning")
    zeros = zero_memory(joints, period, move.n_samples, law.injection, 0, "none", "repositioning")
    return TrialLoop(law, move, zeros, 0, None, keep_raw_states=False)
