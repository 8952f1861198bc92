"""`ilc run [PARAMS...]`: the learning run over ROS. The PyBullet simulator, the controller with
its trial runner and the learner, as installed executables, run K trials of a scenario; one line
per trial, then the table, the ratios and the plots; everything of the run in one directory.

Layouts: ``composed`` (default) runs the simulator and the controller in one process, on one
EventsExecutor (lib/ilc_bringup/sim_and_controller), and the learner in its own; ``separate``
runs the three nodes' own executables. Ctrl-C or SIGTERM stops every process it started and says
how many trials completed; ``--resume DIR`` goes on from the run's store. A learner that dies is
started again (``--learner-restarts``, each restart said on stderr): it goes on from its store
while the controller waits for its answer; a simulator or controller that dies stops the run
(exit 1), and ``--resume`` goes on. ``--excite K,...`` makes
trials K identification trials: the controller adds the scenario's excitation (excitation.*; by
default a multisine at 2 % of the effort limit) to the memory they play, and records it in the bag.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import signal
import sys

from ilc_core.commands.common import print_json, trial_count

from .config_files import params_search_path
from .processes import ChildDied, Children
from .run_monitor import RunMonitor, RunStopped
from .run_plots import RunPlotter
from .run_plan import LAYOUTS, LEARNER_RESTARTS, RunPlan, plan_new_run, plan_run

HELP = ("run the learning over ROS: simulator, controller and learner nodes, K trials, table and "
        "plots")
DEFAULT_SCENARIO = "deluca_paesano_ulivi_1989.yaml"


def trial_list(text: str) -> tuple:
    """``--excite``: trial indices, comma-separated, each at least 1."""
    try:
        indices = tuple(int(item) for item in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be trial indices separated by commas (2 or 2,5), "
                                         f"got {text!r}") \
            from None
    if any(k < 1 for k in indices):
        raise argparse.ArgumentTypeError(f"trial indices count from 1, got {text!r}")
    return indices


def restart_count(text: str) -> int:
    """``--learner-restarts``: a count, 0 or more."""
    try:
        count = int(text)
    except ValueError:
        count = -1
    if count < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number, 0 or more, got {text!r}")
    return count


def add_arguments(parser) -> None:
    parser.add_argument("params", nargs="*", metavar="PARAMS",
                        help=f"scenario parameter file(s), merged in order (default: "
                             f"params/{DEFAULT_SCENARIO})")
    parser.add_argument("--trials", type=trial_count, metavar="K",
                        help="trials to run (default: scenario.trials)")
    parser.add_argument("--out", metavar="DIR",
                        help="run directory (default: runs/<scenario>-<time>/)")
    parser.add_argument("--processes", choices=LAYOUTS, default="composed",
                        help="composed: simulator + controller in one process (default) | "
                             "separate: three processes")
    parser.add_argument("--resume", metavar="DIR", help="go on with a stopped run from its store")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="NAME=VALUE",
                        help="override one of the learner's scenario parameters (repeatable)")
    parser.add_argument("--excite", type=trial_list, default=(), metavar="K[,K...]",
                        help="identification trials: the controller adds the scenario's "
                             "excitation (excitation.*: a seeded multisine, by default 0.5-20 Hz "
                             "at 2 %% of the effort limit) to the memory on trials K and records "
                             "it in their bags, for ilc identify; the same as --set "
                             "excitation.kind=multisine --set excitation.trials=[K,...]")
    parser.add_argument("--sim-params", action="append", default=[], metavar="FILE",
                        help="another simulator parameter file, after the robot's "
                             "sim_<robot>.yaml (repeatable): what the simulated robot really is, "
                             "e.g. params/sim_deluca_1989_perturbed.yaml; the learner "
                             "and the controller never see it")
    parser.add_argument("--learner-restarts", type=restart_count, default=LEARNER_RESTARTS,
                        metavar="N",
                        help="start a learner that died again, at most N times in all (default "
                             f"{LEARNER_RESTARTS}; 0: its death stops the run): it goes on from "
                             "its crash-safe store, and the controller waits for its answer "
                             "meanwhile")
    parser.add_argument("--json", action="store_true",
                        help="print the result as JSON on stdout (progress on stderr)")


def plan_from_arguments(args) -> tuple:
    """(RunPlan, scenario) of `ilc run ARGS`: a new run, or the run --resume goes on with."""
    if args.resume:
        directory = pathlib.Path(args.resume).absolute()
        recorded = RunPlan.read(directory)
        params = directory / "params"
        return plan_run(directory, [params / name for name in recorded["scenario_files"]],
                        recorded["overrides"], args.trials or recorded["trials"],
                        args.processes if args.processes != "composed" else recorded["layout"],
                        [params], resumed=int(recorded.get("resumed", 0)) + 1,
                        excite=(*recorded.get("excite", ()), *args.excite),
                        simulator_extra=[params / name
                                         for name in recorded.get("simulator_extra", [])])
    # the working directory's params/ (a user's own files), the checkout's, the installed share's
    paths = [pathlib.Path(p) for p in args.params] or [
        next((d / DEFAULT_SCENARIO for d in params_search_path()
              if (d / DEFAULT_SCENARIO).is_file()),
             pathlib.Path("params") / DEFAULT_SCENARIO)]
    return plan_new_run(paths, args.overrides, args.trials, args.processes, directory=args.out,
                        excite=args.excite, simulator_extra=args.sim_params)


def run(args) -> int:
    plan, scenario = plan_from_arguments(args)
    out = sys.stderr if args.json else sys.stdout
    stop = {"signal": None}

    def request_stop(signum, frame):
        stop["signal"] = signal.Signals(signum).name
    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    plotter = RunPlotter(plan, scenario)
    try:
        monitor = RunMonitor(plan, scenario, out, lambda: stop["signal"])
        plan.first_trial = monitor.next_trial()
        if plan.first_trial > plan.trials:
            print(f"{plan.directory}: all {plan.trials} trials are done", file=out)
            return _finish(monitor, plotter, args, out)
        plan.write()
        print(f"{scenario.name}: {plan.trials} trials ({plan.layout} processes) in "
              f"{plan.directory}"
              + (f", resuming at trial {plan.first_trial}" if plan.first_trial > 1 else ""),
              file=out)
        with Children(plan.log_directory, restarts=args.learner_restarts,
                      say=lambda line: print(line, file=sys.stderr, flush=True)) as children:
            for spec in plan.processes():
                children.start(spec)
            try:
                # the certificate's plot is drawn, and the bags the plots show are read,
                # while the trials run (run_plots.RunPlotter, at the lowest priority)
                monitor.follow(children,
                               on_report=lambda report: plotter.learned(report.trial_index))
            except RunStopped as stopped:
                children.stop_all()
                done = monitor.completed()
                print(f"ilc run: stopped by {stopped}: {done} of {plan.trials} trials completed; "
                      f"go on with `ilc run --resume {plan.directory}`", file=sys.stderr)
                return 130 if stopped.signal_name == "SIGINT" else 143
            except ChildDied as died:
                children.stop_all()
                print(f"ilc run: error: {died}", file=sys.stderr)
                print(f"ilc run: {monitor.completed()} of {plan.trials} trials completed; go on "
                      f"with `ilc run --resume {plan.directory}`", file=sys.stderr)
                return 1
            # every trial is learned: the processes stop (SIGINT) while the table and the plots
            # are made, and leaving the block waits for them
            children.interrupt_all()
            return _finish(monitor, plotter, args, out)
    finally:
        plotter.join()
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _finish(monitor, plotter, args, out) -> int:
    plan, reports = monitor.plan, monitor.reports()
    monitor.print_table(reports)
    for path in plotter.finish(reports):
        print(f"plot: {path}", file=out)
    summary = monitor.summary(reports)
    (plan.directory / "summary.json").write_text(json.dumps(summary, indent=1))
    if args.json:
        print_json(summary)
    return 0
