"""`ilc learn BAG... --params PARAMS --store DIR`: the learner's learning, guard and store,
offline.

Record trials on a robot, learn between them on a laptop: each bag (a trial bag of the
controller, or a directory of them) is learned from in trial order, exactly as the learner node
learns from announced bags, into the same store: the next memory it writes is the one the node
serves, unchanged (``--store`` may be the node's own store directory).

The exit status says whether every bag was learned from, some were, or none were
(:class:`LearnStatus`), and the last line says how many, so that a script can tell a run that
learned nothing from one that learned everything.

A user's ros2_control recording (``ros2 bag record /joint_states /<jtc>/controller_state``) is
learned as the trial the store expects next, against the memory in force
(``learn_controller_state``; ``--controller-state TOPIC`` when the bag has several).

A store that cannot be written (a full disk) stops the command with one line and status 2; every
trial learned before it stays committed, and learning the remaining bags later goes on from there.

Each trial's line is followed by the noise floor the learner has measured so far, once it has one
(``ilc_core.learning.floor_tracking``), and ``--json`` carries it per trial (``trials[].floor``,
``trials[].at_floor``) and as it stands after the last bag (``floor``), per joint in the error's
unit.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import enum
import pathlib
import sys
from typing import Dict, Optional, Sequence

from ilc_core.cli import INPUT_ERROR_STATUS
from ilc_core.commands.common import check_plot_argument, fmt, print_json
from ilc_core.commands import learn_controller_state
from ilc_core.learning import (Action, GuardSettings, LearningSession, RetentionPolicy,
                               StoreError)
from ilc_core.scenario import load_scenario
from ilc_core.trial import ILCInputError
from ilc_core.trial_bag import trial_index_of


class LearnStatus(enum.IntEnum):
    """``ilc learn``'s exit status. A bag is learned from when the learner took it into its history
    (updated, held or rolled back: its trial counts for the guard); it is rejected when it could
    not be used at all (damaged, aborted, another scenario's, a trial learned already). 1 is left
    to Python (an uncaught exception: a bug), 2 is every refused input of the ``ilc`` command."""

    ALL_LEARNED = 0                       # every bag given was learned from
    INPUT_ERROR = INPUT_ERROR_STATUS      # bad arguments, parameters, bag paths; a full store
    SOME_REJECTED = 3                     # some bags learned from, the others rejected
    NONE_LEARNED = 4                      # every bag given was rejected: nothing learned


EPILOG = f"""\
exit status:
  {LearnStatus.ALL_LEARNED:d}  every bag was learned from (updated, held or rolled back)
  {LearnStatus.INPUT_ERROR:d}  bad input: an argument, a parameter, a bag path, the store (a full
     disk stops at the bag that did not fit; the bags before it stay learned)
  {LearnStatus.SOME_REJECTED:d}  some bags were learned from, the others rejected (damaged,
     aborted, another scenario's, or a trial learned already)
  {LearnStatus.NONE_LEARNED:d}  every bag was rejected: nothing was learned
The last line says how many bags were learned from and how many rejected;
--json carries the same verdict as "outcome". --dry-run writes nothing to the
store; its status says whether each bag would be learned from, each judged
against the store as it stands."""


@dataclasses.dataclass(frozen=True)
class LearnOutcome:
    """What became of the bags of one ``ilc learn``: the counts behind its exit status."""

    learned: int                          # bags learned from (any action but rejected)
    rejected: int
    by_action: Dict[str, int]             # {Action value: how many bags}, in Action's order
    dry_run: bool

    @classmethod
    def of(cls, reports: Sequence, dry_run: bool) -> "LearnOutcome":
        counts = collections.Counter(report.action for report in reports)
        rejected = counts[Action.REJECTED]
        return cls(learned=len(reports) - rejected, rejected=rejected,
                   by_action={action.value: counts[action] for action in Action
                              if counts[action]},
                   dry_run=dry_run)

    @property
    def status(self) -> LearnStatus:
        if not self.rejected:
            return LearnStatus.ALL_LEARNED
        return LearnStatus.SOME_REJECTED if self.learned else LearnStatus.NONE_LEARNED

    def summary(self) -> str:
        """One line: how many bags were (or, dry, would be) learned from and rejected."""
        total = self.learned + self.rejected
        actions = ", ".join(f"{count} {action.replace('_', ' ')}"
                            for action, count in self.by_action.items()
                            if action != Action.REJECTED.value)
        verb = "would be learned from" if self.dry_run else "learned from"
        return (("dry run, nothing written: " if self.dry_run else "")
                + f"{self.learned} of {total} bag(s) {verb}"
                + (f" ({actions})" if actions else "")
                + f", {self.rejected} rejected: exit status {self.status:d} "
                  f"({self.status.name.lower().replace('_', ' ')})")

    def to_dict(self) -> dict:
        return {"status": self.status.name.lower(), "exit_status": int(self.status),
                "learned": self.learned, "rejected": self.rejected,
                "by_action": dict(self.by_action), "dry_run": self.dry_run}


def add_arguments(parser) -> None:
    # the status table keeps its lines (argparse would run the epilog into one paragraph)
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = EPILOG
    parser.add_argument("bags", nargs="+", metavar="BAG",
                        help="trial bag directories, or directories holding them (learned in "
                             "trial order)")
    parser.add_argument("--params", action="append", required=True, metavar="PARAMS",
                        help="scenario parameter file(s), merged in order (repeatable)")
    parser.add_argument("--store", required=True, metavar="DIR",
                        help="the memory store (created when missing; refused if made for another "
                             "scenario)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="NAME=VALUE",
                        help="override one parameter, e.g. --set guard.growth_tolerance=1.5 "
                             "(repeatable)")
    learn_controller_state.add_argument(parser)
    parser.add_argument("--dry-run", action="store_true",
                        help="report what would be learned, change nothing (the exit status says "
                             "whether each bag would be learned from)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    parser.add_argument("--plot", metavar="FILE.png",
                        help="write the error per trial to this file")


def expand_bags(paths) -> list:
    """The bags named: a bag directory itself, or the bags inside a directory, by trial index."""
    bags = []
    for text in paths:
        path = pathlib.Path(text)
        if not path.exists():
            raise ILCInputError(f"bag {text!r} does not exist")
        if (path / "metadata.yaml").is_file() or not path.is_dir():
            bags.append(path)
            continue
        inside = sorted((child for child in path.iterdir() if (child / "metadata.yaml").is_file()),
                        key=lambda child: (trial_index_of(child), child.name))
        if not inside:
            raise ILCInputError(f"{text!r} is neither a bag nor a directory of bags (no "
                                "metadata.yaml in it)")
        bags.extend(inside)
    return sorted(bags, key=lambda bag: (trial_index_of(bag), str(bag)))


def run(args) -> int:
    check_plot_argument(args.plot)
    scenario = load_scenario(args.params, args.overrides)
    session = LearningSession(scenario, args.store,
                              GuardSettings.from_parameters(scenario.parameters),
                              learner="ilc learn",
                              require_digest=scenario.parameters.boolean(
                                  "trial.require_digest", False),
                              retention=RetentionPolicy.from_parameters(scenario.parameters))
    names = scenario.plant.joint_names
    out = sys.stderr if args.json else sys.stdout
    print(f"{scenario.name}: {scenario.law.name}; store {session.store.directory} (next trial "
          f"{session.store.state.next_trial_index}); tracking error in {scenario.plant.unit}",
          file=out)
    print("trial  " + "  ".join(f"{name + ' rms':>14} {name + ' max':>14}" for name in names)
          + "  action       certificate", file=out)
    reports = []
    for bag in expand_bags(args.bags):
        try:
            report = learn_controller_state.learn_one(session, bag, args.controller_state,
                                                      args.dry_run)
        except StoreError as error:  # a full disk: the trials above are committed, this one is not
            raise StoreError(f"{bag}: not learned: {error}") from None
        reports.append(report)
        rms, peak = report.rms(), report.max_abs()
        cells = "  ".join(f"{fmt(rms.get(name)):>14} {fmt(peak.get(name)):>14}" for name in names)
        verdict = report.certificate.verdict if report.certificate is not None else "-"
        print(f"{report.trial_index:5d}  {cells}  {report.action.value:<12} {verdict}", file=out,
              flush=True)
        if report.floor is not None:
            print(f"       floor: {floor_line(report, names)}", file=out)
        if report.action.value != "updated":
            print(f"       {report.action.value}: {report.reason}", file=out)
        for note in report.notes:
            print(f"       note: {note}", file=out)
    served = session.memory_for(0)
    print(f"next: trial {session.store.state.next_trial_index} plays "
          f"{session.describe_memory(served.memory_id)}"
          + (f" ({served.message})" if served.message else ""), file=out)
    outcome = LearnOutcome.of(reports, bool(args.dry_run))
    print(outcome.summary(), file=out, flush=True)
    if args.plot:
        from ilc_core.learning.plots import plot_reports
        print(f"plot written to {plot_reports(reports, names, args.plot, scenario.plant.unit)}",
              file=sys.stderr)
    if args.json:
        print_json({"scenario": scenario.name, "description": scenario.description,
                    "sources": list(scenario.sources), "law": scenario.law.name,
                    "joints": list(names), "unit": scenario.plant.unit,
                    "sample_period": scenario.plant.sample_period,
                    "n_samples": scenario.plant.reference.n_samples,
                    "store": str(session.store.directory), "dry_run": bool(args.dry_run),
                    "next_trial_index": session.store.state.next_trial_index,
                    "memory_in_force": served.memory_id,
                    "outcome": outcome.to_dict(),
                    # the learner's measured noise floor now (None: not enough settled trials)
                    "floor": floor_json(session.floor.record, names),
                    "trials": [_trial_json(report) for report in reports]})
    return outcome.status


def _trial_json(report) -> dict:
    return {"trial": report.trial_index, "bag": report.bag_path, "rms": report.rms(),
            "max_abs": report.max_abs(), "action": report.action.value, "reason": report.reason,
            "verdict": report.certificate.verdict if report.certificate is not None else None,
            "next_trial_index": report.next_trial_index, "memory_in_force": report.memory_in_force,
            "learning_bandwidth_hz": report.learning_bandwidth_hz,
            "update_seconds": report.update_seconds, "notes": list(report.notes),
            "floor": floor_json(report.floor, report.joint_names),
            "at_floor": (dict(zip(report.joint_names, report.at_floor)) if report.at_floor
                         else None)}


def floor_json(record, names) -> Optional[dict]:
    """A measured floor (``FloorRecord``) per joint name, in the error's unit; None: none."""
    if record is None:
        return None
    names = list(names)
    return {"trials_used": record.trials_used,
            "floor_rms": dict(zip(names, record.floor_rms)),
            "repeating_rms": dict(zip(names, record.repeating_rms)),
            "nonrepeating_rms": dict(zip(names, record.nonrepeating_rms)),
            "nonrepeating_rms_interval": {name: [low, high] for name, low, high in zip(
                names, record.nonrepeating_rms_low, record.nonrepeating_rms_high)},
            "at_floor_rms": dict(zip(names, record.at_floor_rms)),
            "below_floor_rms": dict(zip(names, record.below_floor_rms)),
            "settled": dict(zip(names, record.settled)),
            "bands_hz": [list(band) for band in record.bands_hz],
            "nonrepeating_band_rms": {name: [row[j] for row in record.nonrepeating_band_rms]
                                      for j, name in enumerate(names)},
            "floor_norm": record.floor_norm, "error_norm_spread": record.error_norm_spread}


def floor_line(report, names) -> str:
    """The measured floor of a report in one line (``ilc learn``, ``ilc run``)."""
    floor = report.floor
    parts = [f"{name} {fmt(floor.floor_rms[j])} (non-repeating {fmt(floor.nonrepeating_rms[j])}, "
             f"90 % {fmt(floor.nonrepeating_rms_low[j])}..{fmt(floor.nonrepeating_rms_high[j])})"
             + (" at floor" if report.at_floor and report.at_floor[j] else "")
             for j, name in enumerate(names)]
    return "; ".join(parts) + f" from {floor.trials_used} trials"
