"""`ilc learn BAG... --params PARAMS --store DIR`: the learner's learning, guard and store,
offline.

Record trials on a robot, learn between them on a laptop: each bag (a trial bag of the
controller, or a directory of them) is learned from in trial order, exactly as the learner node
learns from announced bags, into the same store: the next memory it writes is the one the node
serves, unchanged (``--store`` may be the node's own store directory).

A store that cannot be written (a full disk) stops the command with one line and status 2; every
trial learned before it stays committed, and learning the remaining bags later goes on from there.
"""

from __future__ import annotations

import pathlib
import sys

from ilc_core.commands.common import check_plot_argument, fmt, print_json
from ilc_core.learning import GuardSettings, LearningSession, RetentionPolicy, StoreError
from ilc_core.scenario import load_scenario
from ilc_core.trial import ILCInputError
from ilc_core.trial_bag import trial_index_of


def add_arguments(parser) -> None:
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
    parser.add_argument("--dry-run", action="store_true",
                        help="report what would be learned, change nothing")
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
            report = session.learn_bag(bag, dry_run=args.dry_run)
        except StoreError as error:  # a full disk: the trials above are committed, this one is not
            raise StoreError(f"{bag}: not learned: {error}") from None
        reports.append(report)
        rms, peak = report.rms(), report.max_abs()
        cells = "  ".join(f"{fmt(rms.get(name)):>14} {fmt(peak.get(name)):>14}" for name in names)
        verdict = report.certificate.verdict if report.certificate is not None else "-"
        print(f"{report.trial_index:5d}  {cells}  {report.action.value:<12} {verdict}", file=out,
              flush=True)
        if report.action.value != "updated":
            print(f"       {report.action.value}: {report.reason}", file=out)
        for note in report.notes:
            print(f"       note: {note}", file=out)
    served = session.memory_for(0)
    print(f"next: trial {session.store.state.next_trial_index} plays "
          f"{session.describe_memory(served.memory_id)}"
          + (f" ({served.message})" if served.message else ""), file=out)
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
                    "trials": [_trial_json(report) for report in reports]})
    return 0


def _trial_json(report) -> dict:
    return {"trial": report.trial_index, "bag": report.bag_path, "rms": report.rms(),
            "max_abs": report.max_abs(), "action": report.action.value, "reason": report.reason,
            "verdict": report.certificate.verdict if report.certificate is not None else None,
            "next_trial_index": report.next_trial_index, "memory_in_force": report.memory_in_force,
            "learning_bandwidth_hz": report.learning_bandwidth_hz,
            "update_seconds": report.update_seconds, "notes": list(report.notes)}
