"""`ilc identify BAG... --params PARAMS`: the loop the scenario's law learns through, from trial
bags.

The bags are trials of the scenario's reference that played different memories (consecutive
learning trials, or trials with an excitation added); their differences give, per joint, the H1
estimate of the loop with its coherence and random error, the bands the data inform, and an ARX
model chosen by Akaike's criterion. The scenario says which signal the law learns from and is the
check that every bag belongs to it.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

from ilc_core.commands.common import check_plot_argument, fmt, print_json
from ilc_core.commands.learn import expand_bags
from ilc_core.identification.from_trials import LearnedSignal, identify_trials
from ilc_core.identification.identified_loop import UNKNOWN_GAIN_FACTOR, identified_loop
from ilc_core.learning.admission import identity_of, mismatch, reordered
from ilc_core.scenario import load_scenario
from ilc_core.trial import ILCInputError
from ilc_core.trial_bag import read_trial_bag
from ilc_formats.parameter_files import flatten, parameter_file_text


def add_arguments(parser) -> None:
    parser.add_argument("bags", nargs="+", metavar="BAG",
                        help="trial bag directories, or directories holding them")
    parser.add_argument("--params", action="append", required=True, metavar="PARAMS",
                        help="scenario parameter file(s), merged in order (repeatable)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="NAME=VALUE", help="override one parameter (repeatable)")
    parser.add_argument("--segment", type=float, default=2.0, metavar="SECONDS",
                        help="Welch segment length: the frequency resolution is 1 / SECONDS "
                             "(default 2 s)")
    parser.add_argument("--min-coherence", type=float, default=0.9, metavar="GAMMA2",
                        help="the coherence from which the data inform the loop (default 0.9)")
    parser.add_argument("--out", metavar="ID.yaml",
                        help="write the identified loop with its uncertainty as the "
                             "plant.identified parameter section (for ilc design, or ilc analyze "
                             "PARAMS ID.yaml)")
    parser.add_argument("--unknown-gain", type=float, default=UNKNOWN_GAIN_FACTOR,
                        metavar="FACTOR",
                        help="where the data do not inform the loop, assume any phase and a gain "
                             f"up to FACTOR times the model's (default {UNKNOWN_GAIN_FACTOR:g})")
    parser.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    parser.add_argument("--plot", metavar="FILE.png",
                        help="write the estimate, its error band and the fit here")


def read_trials(bags, scenario) -> list:
    """Each bag's trial in the scenario's joint order, refused with the bag's name if it is not the
    scenario's."""
    identity, reference = identity_of(scenario), scenario.plant.reference.position
    trials = []
    for bag in expand_bags(bags):
        trial = read_trial_bag(bag).trial
        if set(trial.joint_names) == set(identity.joint_names):
            trial = reordered(trial, identity.joint_names)
        problem = mismatch(trial, identity, reference)
        if problem:
            raise ILCInputError(f"{bag}: {problem}")
        trials.append(trial)
    return trials


def write_identified(loop, path, scenario_name: str) -> pathlib.Path:
    flat = flatten({"plant": {"identified": loop.to_parameters()}})
    bands = "; ".join(f"{joint} "
                      f"{', '.join(f'{low:g}-{high:g} Hz' for low, high in each.informed_bands())}"
                      for joint, each in loop.joints.items())
    header = (f"The loop of {scenario_name} identified by ilc identify from {loop.source}.\n"
              f"Informed: {bands}; elsewhere unknown (any phase, gain up to "
              f"{loop.unknown_gain_factor:g}x the model).\nGive it after the scenario's file: ilc "
              "design --params PARAMS --identified THIS, or ilc analyze PARAMS THIS.")
    target = pathlib.Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(parameter_file_text(flat, header))
    return target


def run(args) -> int:
    check_plot_argument(args.plot)
    if not args.unknown_gain >= 1.0:
        raise ILCInputError(f"--unknown-gain must be at least 1, got {args.unknown_gain}")
    if not 0.0 < args.min_coherence < 1.0:
        raise ILCInputError("--min-coherence must lie strictly between 0 and 1, got "
                            f"{args.min_coherence}")
    scenario = load_scenario(args.params, args.overrides)
    period = scenario.plant.sample_period
    segment = int(round(args.segment / period))
    signal = LearnedSignal.of_law(scenario.law.name)
    trials = read_trials(args.bags, scenario)
    shortest = min(trial.n_samples for trial in trials)
    if segment > shortest:
        raise ILCInputError(f"the trials are {shortest * period:g} s long, shorter than --segment "
                            f"{args.segment:g} s: give a shorter --segment (the frequency "
                            "resolution is 1 / segment)")
    result = identify_trials(trials, signal, segment, args.min_coherence)
    out = sys.stderr if args.json else sys.stdout
    what = ("-u' (feedback effort) per effort memory" if signal is LearnedSignal.FEEDBACK_EFFORT
            else "q per memory")
    print(f"{scenario.name}: {what}, from {len(result.pairs)} trial pair(s) {result.pairs}; "
          f"{fmt(1.0 / (segment * period))} Hz resolution, informed where coherence >= "
          f"{args.min_coherence:g}",
          file=out)
    for joint, found in result.joints.items():
        informed = ", ".join(f"{fmt(low)}-{fmt(high)} Hz"
                             for low, high in found.informed_bands) or "nowhere"
        model = (f"ARX{found.model.orders[:2]} (AIC), "
                 f"{fmt(100 * found.model_median_deviation, 2)} % from H1 there (median; at most "
                 f"{fmt(100 * found.model_deviation, 2)} %)"
                 if found.model is not None else "no ARX model (the data determine none)")
        print(f"  {joint}: informed {informed}; {model}", file=out, flush=True)
    if args.out:
        loop = identified_loop(result, args.unknown_gain,
                               source=" ".join(str(bag) for bag in args.bags))
        print(f"identified loop written to {write_identified(loop, args.out, scenario.name)}",
              file=sys.stderr)
    if args.plot:
        from ilc_core.identification.plots import plot_identification
        path = plot_identification(result, scenario.name, args.plot, trials[0].injection,
                                   scenario.plant.unit)
        print(f"plot written to {path}", file=sys.stderr)
    if args.json:
        print_json({"scenario": scenario.name, "law": scenario.law.name, "signal": signal.value,
                    "pairs": [list(pair) for pair in result.pairs],
                    "minimum_coherence": args.min_coherence,
                    "joints": {joint: _joint_json(found)
                               for joint, found in result.joints.items()}})
    return 0


def _joint_json(found) -> dict:
    estimate = found.estimate
    return {"informed_bands_hz": [list(band) for band in found.informed_bands],
            "n_averages": estimate.n_averages,
            "frequencies_hz": estimate.frequencies.tolist(),
            "magnitude": np.abs(estimate.response).tolist(),
            "phase_deg": np.degrees(np.angle(estimate.response)).tolist(),
            "coherence": estimate.coherence.tolist(),
            "relative_error": estimate.relative_error().tolist(),
            "arx": None if found.model is None else {
                "a": found.model.a.tolist(), "b": found.model.b.tolist(),
                "delay": found.model.delay, "sample_period": found.model.sample_period,
                "aic": found.model.aic, "max_relative_deviation_from_h1": found.model_deviation,
                "median_relative_deviation_from_h1": found.model_median_deviation}}
