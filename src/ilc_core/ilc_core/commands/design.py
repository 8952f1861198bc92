"""`ilc design --params PARAMS --identified ID.yaml --out DESIGN.yaml`: learning filters from an
identified loop, with a certified margin.

The scenario's file gives the robot, its reference and its law's form; the identified file (``ilc
identify --out``) the loop and its uncertainty. The design (``ilc_core.design``) chooses, per
joint, the gain, time lead and memory-filter cut-off that learn most in five trials while the
contraction stays within the margin over the whole uncertainty window. The output is the
scenario's file with the designed law and the identified loop in it: the learner, ``ilc
simulate`` and ``ilc analyze`` take it as it is, and its leading comment holds the certificate.
"""

from __future__ import annotations

import pathlib
import sys

from ilc_core.commands.common import fmt, print_json
from ilc_core.design import design_filter_pairs
from ilc_core.scenario import merge_parameters, scenario_from_parameters
from ilc_core.scenario.analysis import analyze
from ilc_core.scenario.identified_spec import identified_from_parameters
from ilc_core.trial import ILCInputError
from ilc_formats.parameter_files import Parameters, parameter_file_text

# the law's keys for the learning filter L and the memory filter B
FILTER_PAIR_KEYS = {"de_luca_paesano_ulivi": ("alpha", "beta"), "reference_learning": ("alpha", "beta"),
                    "kavli": ("learning_filter", "memory_filter")}


def add_arguments(parser) -> None:
    parser.add_argument("--params", action="append", required=True, metavar="PARAMS",
                        help="scenario parameter file(s), merged in order (repeatable)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                        help="override one parameter (repeatable)")
    parser.add_argument("--identified", required=True, metavar="ID.yaml", help="the loop ilc identify --out wrote")
    parser.add_argument("--out", required=True, metavar="DESIGN.yaml", help="the parameter file to write")
    parser.add_argument("--law", choices=sorted(FILTER_PAIR_KEYS),
                        help="the law to design (default: the scenario's law.type)")
    parser.add_argument("--margin", type=float, help="the contraction bound (default: certificate.margin)")
    parser.add_argument("--order", type=int, default=2, help="Butterworth order of the memory filter (default 2)")
    parser.add_argument("--no-lead", action="store_true", help="design without a time lead")
    parser.add_argument("--json", action="store_true", help="print the design and its certificate as JSON")


def _filter(gain: float, den: list, lead: float) -> dict:
    section = {"type": "transfer_function", "num": [float(gain)], "den": den, "application": "zero_phase"}
    if lead:
        section["lead"] = float(lead)
    return section


def designed_parameters(flat: dict, law_type: str, designs: dict) -> dict:
    """``flat`` with its law replaced by the designed filter pairs, one sub-section per joint."""
    learning, memory = FILTER_PAIR_KEYS[law_type]
    result = {key: value for key, value in flat.items() if not key.startswith("law.")}
    result["law.type"] = law_type
    for joint, design in designs.items():
        den = design.butterworth_den()
        for key, value in _filter(design.gain, den, design.lead).items():
            result[f"law.{learning}.{joint}.{key}"] = value
        for key, value in _filter(1.0, den, 0.0).items():
            result[f"law.{memory}.{joint}.{key}"] = value
    return result


def run(args) -> int:
    flat = merge_parameters(args.params + [args.identified], args.overrides)
    law_type = args.law or flat.get("law.type", "")
    if law_type not in FILTER_PAIR_KEYS:
        raise ILCInputError(f"ilc design designs the filter-pair laws {sorted(FILTER_PAIR_KEYS)}; the scenario's "
                            f"law is {law_type!r} (give --law)")
    joints = flat.get("joints")
    period = flat.get("sample_period")
    probe = dict(flat, **{"law.type": law_type})
    identified = identified_from_parameters(Parameters(probe, source=args.identified), joints, period) \
        if joints and period else None
    if identified is None:
        raise ILCInputError(f"{args.identified}: no plant.identified section (write it with ilc identify --out), "
                            "or the scenario gives no joints and sample_period")
    margin = flat.get("certificate.margin", 2 ** -0.5) if args.margin is None else args.margin
    designs = design_filter_pairs(identified, float(margin), args.order, lead=not args.no_lead)
    designed = designed_parameters(flat, law_type, designs)
    designed["certificate.margin"] = float(margin)
    name = str(flat.get("scenario.name", pathlib.Path(args.params[0]).stem))
    designed["scenario.name"] = f"{name}_designed"
    designed["scenario.description"] = f"{name}: filters designed by ilc design on the loop identified from " \
                                       f"{identified.source or args.identified}"
    scenario = scenario_from_parameters(designed, args.out, sources=(args.out,))
    analysis = analyze(scenario)
    out = sys.stderr if args.json else sys.stdout
    lines = [f"{scenario.name}: {law_type}, L = gain x lead x B, B = zero-phase Butterworth (order {args.order}); "
             f"margin {float(margin):.4g} over the identified window"]
    for joint, design in designs.items():
        lines.append(f"  {joint}: gain {fmt(design.gain)}, lead {fmt(design.lead * 1e3)} ms, B cut-off "
                     f"{fmt(design.cutoff_hz)} Hz; worst |B - L w| {fmt(design.worst_contraction)}; predicted RMS "
                     f"ratio after 5 trials {fmt(design.predicted_ratio)}; error below 1 % up to "
                     f"{fmt(design.bandwidth_hz)} Hz")
    lines.append(f"certificate: {analysis.verdict}")
    lines += [f"  {entry.summary}" for entry in analysis.entries if entry.verdict != "converges_monotonically"][:6]
    if analysis.lifted_note:
        lines.append(f"  lifted: {analysis.lifted_note}")
    print("\n".join(lines), file=out, flush=True)
    header = "Written by ilc design: " + " ".join(f"--params {path}" for path in args.params) + \
             f" --identified {args.identified}\n" + "\n".join(lines) + \
             f"\n\nUse it as the scenario's file: ilc simulate {args.out}; ilc analyze {args.out}; the learner's " \
             "params_file."
    target = pathlib.Path(args.out)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(parameter_file_text(designed, header))
    print(f"design written to {target}", file=sys.stderr)
    if args.json:
        print_json({"scenario": scenario.name, "law": law_type, "margin": float(margin), "verdict": analysis.verdict,
                    "joints": {joint: {"gain": d.gain, "lead_s": d.lead, "cutoff_hz": d.cutoff_hz, "order": d.order,
                                       "worst_contraction": d.worst_contraction,
                                       "predicted_ratio_after_5": d.predicted_ratio, "bandwidth_hz": d.bandwidth_hz}
                               for joint, d in designs.items()},
                    "certificate": analysis.to_dict()})
    return 0
