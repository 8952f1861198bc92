"""`ilc simulate PARAMS --trials K`: run the learning iteration on the scenario's numpy model."""

from __future__ import annotations

import sys

import numpy as np

from ilc_core.commands.common import (add_scenario_arguments, check_plot_argument, fmt, print_json,
                                      trial_count)
from ilc_core.scenario import load_scenario
from ilc_core.scenario.learning_run import run_learning


def add_arguments(parser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument("--trials", type=trial_count, metavar="K",
                        help="number of trials, at least 1 (default: scenario.trials)")
    parser.add_argument("--record", metavar="DIR",
                        help="write each trial's bag into DIR (trial_0001, ...), as the "
                             "controller records it, for ilc identify / ilc learn")


def run(args) -> int:
    check_plot_argument(args.plot)
    scenario = load_scenario(args.params, args.overrides)
    names = scenario.plant.joint_names
    # progress goes to stderr when stdout carries the JSON
    out = sys.stderr if args.json else sys.stdout
    print(f"{scenario.name}: {scenario.law.name}, {scenario.plant.reference.n_samples} samples at "
          f"{scenario.plant.sample_period:g} s; tracking error in {scenario.plant.unit}", file=out)
    schedule = scenario.excitation
    if schedule is not None:
        excitation = schedule.excitation
        print(f"excitation: {excitation.kind.value}, peak {list(excitation.amplitude)}, "
              f"{excitation.band_hz[0]:g}-{excitation.band_hz[1]:g} Hz every "
              f"{1 / excitation.period:g} Hz, seed {excitation.seed}, on trial(s) "
              f"{list(schedule.trials) or 'all'}", file=out)
    print("trial  " + "  ".join(f"{name + ' rms':>14} {name + ' max':>14}" for name in names),
          file=out)

    def progress(summary):
        cells = "  ".join(f"{fmt(summary.rms[name]):>14} {fmt(summary.max_abs[name]):>14}"
                          for name in names)
        flag = ("" if summary.within_tolerance is None
                else ("  within tolerance" if summary.within_tolerance else ""))
        print(f"{summary.trial:5d}  {cells}{flag}", file=out, flush=True)

    result = run_learning(scenario, args.trials, on_trial=progress, record=args.record)
    if args.record:
        print(f"bags written to {args.record}", file=sys.stderr)
    for name in names:
        print(f"{name}: rms error trial {result.summaries[-1].trial} / trial 1 = "
              f"{fmt(result.error_ratio(name))}", file=out)
    if result.floor is not None:
        unit = scenario.plant.unit
        first = result.first_at_floor
        for entry in result.floor.joints:
            reached = first[entry.joint]
            if not np.isfinite(entry.predicted):
                print(f"{entry.joint}: no predicted floor: the noise the law learns does not "
                      f"settle in the memory (non-repeating part alone "
                      f"{fmt(entry.nonrepeating_alone)} {unit} RMS)", file=out)
                continue
            print(f"{entry.joint}: predicted floor {fmt(entry.predicted)} {unit} RMS "
                  f"(non-repeating part alone {fmt(entry.nonrepeating_alone)} {unit}, the law "
                  f"amplifies it {entry.amplification:.3g}x); "
                  + (f"first at it on trial {reached}" if reached else "not reached"), file=out)
    if scenario.tolerance:
        reached = result.trials_to_tolerance
        print(f"tolerance {scenario.tolerance:g} ({scenario.tolerance_on}): "
              + (f"first met on trial {reached}" if reached else "not met"), file=out)
    if args.plot:
        from ilc_core.scenario.plots import plot_learning
        print(f"plot written to {plot_learning(result, args.plot)}", file=sys.stderr)
    if args.json:
        print_json(result.to_dict())
    return 0
