"""Following a run: each trial's report as the learner commits it to the store, one line per trial,
progress with the time left, and a bound on every wait that says what it waited for."""

from __future__ import annotations

import json
import math
import sys
import time
from typing import Callable, List, Optional

from ilc_core.commands.common import fmt
from ilc_core.commands.learn import floor_json, floor_line
from ilc_core.learning import Action, LearningReport

from .processes import ChildDied

POLL_SEC = 0.2
STARTUP_ALLOWANCE_SEC = 120.0   # processes starting, discovery, the first certificate
TRIAL_ALLOWANCE_SEC = 60.0      # per trial, on top of 20 x its simulated duration
# after a rejected trial: whether a process is exiting (it aborted the trial)
DYING_CHILD_SEC = 5.0


class RunStopped(Exception):
    def __init__(self, signal_name: str):
        super().__init__(signal_name)
        self.signal_name = signal_name


class RunTimeout(ChildDied):
    """A wait ran out; the message says what was waited for (the run stops like on a dead
    child)."""


class RunMonitor:
    def __init__(self, plan, scenario, out, stop_requested: Callable[[], Optional[str]]):
        self.plan, self.scenario, self.out = plan, scenario, out
        self.stop_requested = stop_requested
        self.joints = tuple(scenario.plant.joint_names)
        self.trial_seconds = scenario.plant.reference.n_samples * scenario.plant.sample_period
        self._printed = set()

    # ------------------------------------------------------------------ the store
    def _learned(self) -> List[int]:
        try:
            manifest = json.loads((self.plan.store_directory / "store.json").read_text())
        except (OSError, ValueError):
            return []
        return [int(k) for k in manifest["state"]["learned"]]

    def _report(self, k: int) -> LearningReport:
        path = self.plan.store_directory / "reports" / f"trial_{k:04d}.json"
        return LearningReport.from_dict(json.loads(path.read_text()))

    def reports(self) -> List[LearningReport]:
        return [self._report(k) for k in self._learned() if k <= self.plan.trials]

    def completed(self) -> int:
        return len([k for k in self._learned() if k <= self.plan.trials])

    def next_trial(self) -> int:
        learned = self._learned()
        return max(learned) + 1 if learned else 1

    # ------------------------------------------------------------------ following
    def follow(self, children, on_report: Optional[Callable[[LearningReport], None]] = None
               ) -> None:
        """Print every trial's line and progress until the last trial is learned; ``on_report``
        is called with each new report after its line."""
        started, first = time.monotonic(), self.plan.first_trial
        self._header()
        for report in self.reports():  # a resumed run shows what was done before
            self._line(report)
        deadline = time.monotonic() + STARTUP_ALLOWANCE_SEC + self._trial_bound()
        while True:
            signal_name = self.stop_requested()
            if signal_name:
                raise RunStopped(signal_name)
            children.check()
            # Read before the reports: a trial committed in between is then printed on this pass,
            # not skipped by a completion seen after it.
            finished = self.completed() >= self.plan.trials
            for k in self._learned():
                if k in self._printed or k > self.plan.trials:
                    continue
                report = self._report(k)
                self._line(report)
                self._progress(k, first, started)
                if on_report is not None:
                    on_report(report)
                deadline = time.monotonic() + self._trial_bound()
                if report.action == Action.REJECTED:  # it would be rejected again on every trial
                    self._name_a_dying_child(children)
                    raise ChildDied(f"the learner rejected trial {k}: {report.reason}; "
                                    f"see {self.plan.log_directory}")
            if finished:
                return
            if time.monotonic() > deadline:
                waiting = self.next_trial()
                raise RunTimeout(f"no report of trial {waiting} within the bound of "
                                 f"{self._trial_bound():.0f} s "
                                 f"(waiting for the controller to play trial {waiting} and the "
                                 f"learner to learn it); "
                                 f"see the logs in {self.plan.log_directory}")
            time.sleep(POLL_SEC)

    @staticmethod
    def _name_a_dying_child(children) -> None:
        """A trial is rejected, too, when its controller was stopped in the middle (SIGTERM: it
        aborts the trial and exits): then ChildDied names that process and its log, the cause."""
        deadline = time.monotonic() + DYING_CHILD_SEC
        while time.monotonic() < deadline:
            children.check()
            time.sleep(POLL_SEC)

    def _trial_bound(self) -> float:
        return TRIAL_ALLOWANCE_SEC + 20.0 * self.trial_seconds

    # ------------------------------------------------------------------ printing
    def _header(self) -> None:
        print("trial  " + "  ".join(f"{j + ' rms':>14} {j + ' max':>14}" for j in self.joints)
              + "  action       certificate", file=self.out, flush=True)

    def _line(self, report: LearningReport) -> None:
        self._printed.add(report.trial_index)
        rms, peak = report.rms(), report.max_abs()
        cells = "  ".join(f"{fmt(rms.get(j)):>14} {fmt(peak.get(j)):>14}" for j in self.joints)
        verdict = report.certificate.verdict if report.certificate is not None else "-"
        print(f"{report.trial_index:5d}  {cells}  {report.action.value:<12} {verdict}",
              file=self.out, flush=True)
        if report.action != Action.UPDATED:
            print(f"       {report.action.value}: {report.reason}", file=self.out, flush=True)
        if report.floor is not None:  # the learner's measured noise floor, once it has one
            print(f"       floor: {floor_line(report, self.joints)}", file=self.out, flush=True)

    def _progress(self, k: int, first: int, started: float) -> None:
        done = k - first + 1
        elapsed = time.monotonic() - started
        left = (self.plan.trials - k) * elapsed / done if done > 0 else math.nan
        print(f"[trial {k} of {self.plan.trials}] {elapsed:.0f} s elapsed, "
              f"about {left:.0f} s left",
              file=sys.stderr, flush=True)

    def print_table(self, reports: List[LearningReport]) -> None:
        reports = [report for report in reports if report.action != Action.REJECTED]
        if not reports:
            print("no trial completed", file=self.out)
            return
        first, last = reports[0], reports[-1]
        for joint in self.joints:
            ratio = last.rms()[joint] / first.rms()[joint] if first.rms()[joint] else math.nan
            print(f"{joint}: rms error trial {last.trial_index} / trial {first.trial_index} = "
                  f"{fmt(ratio)}", file=self.out)
        tolerance = self.scenario.tolerance
        if tolerance:
            reached = next((r.trial_index for r in reports
                            if max(r.max_abs().values()) <= tolerance), None)
            print(f"tolerance {tolerance:g}: "
                  + (f"first met on trial {reached}" if reached else "not met"),
                  file=self.out)

    def summary(self, reports: List[LearningReport]) -> dict:
        tolerance = self.scenario.tolerance
        trials = []
        for report in reports:
            entry = {"trial": report.trial_index, "rms": report.rms(), "max_abs": report.max_abs(),
                     "action": report.action.value,
                     "verdict": (report.certificate.verdict if report.certificate is not None
                                 else None)}
            # a rejected trial (aborted) has no errors
            if tolerance and report.action != Action.REJECTED:
                entry["within_tolerance"] = max(report.max_abs().values()) <= tolerance
            if report.floor is not None:  # as ilc learn --json: the learner's measured floor
                entry["floor"] = floor_json(report.floor, self.joints)
                entry["at_floor"] = dict(zip(self.joints, report.at_floor))
            trials.append(entry)
        reached = next((t["trial"] for t in trials if t.get("within_tolerance")), None)
        return {"scenario": self.scenario.name, "description": self.scenario.description,
                "sources": list(self.scenario.sources), "law": self.scenario.law.name,
                "joints": list(self.joints), "unit": self.scenario.plant.unit,
                "sample_period": self.scenario.plant.sample_period,
                "n_samples": self.scenario.plant.reference.n_samples,
                "tolerance": tolerance or None,
                "tolerance_on": self.scenario.tolerance_on, "trials_to_tolerance": reached,
                "layout": self.plan.layout, "run_directory": str(self.plan.directory),
                # the floor the learner measured after the last trial (None: no noise measured)
                "floor": next((floor_json(report.floor, self.joints)
                               for report in reversed(reports) if report.floor is not None),
                              None),
                "trials": trials}
