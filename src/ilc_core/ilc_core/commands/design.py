"""`ilc design --params PARAMS --identified ID.yaml --out DESIGN.yaml`: learning filters from an
identified loop, with a certified margin.

The scenario's file gives the robot, its reference and its law's form; the identified file (``ilc
identify --out``) the loop and its uncertainty. The design (``ilc_core.design``) chooses, per
joint, the learning filter's form (a gain with a time lead, or the model's inverse), its gain and
lead and the memory filter's cut-off that learn most in five trials while the
contraction stays within the margin over the whole uncertainty window. The output is the
scenario's file with the designed law and the identified loop in it: the learner, ``ilc
simulate`` and ``ilc analyze`` take it as it is, and its leading comment holds the certificate.
"""

from __future__ import annotations

import dataclasses
import pathlib
import sys

from ilc_core.commands.common import check_plot_argument, fmt, print_json
from ilc_core.design.filter_pair import LearningForm, design_curves, design_filter_pairs
from ilc_core.scenario import merge_parameters, scenario_from_parameters
from ilc_core.scenario.analysis import analyze
from ilc_core.scenario.identified_spec import identified_from_parameters
from ilc_core.trial import ILCInputError
from ilc_formats.parameter_files import Parameters, flatten, parameter_file_text

# the law's keys for the learning filter L and the memory filter B
# After the lifted test fails an inverse design: its gain is capped at INVERSE_GAIN_STEP of the
# failed one, down to MIN_INVERSE_GAIN, at most INVERSE_RETRIES times; then the lead is tried.
INVERSE_RETRIES = 3
INVERSE_GAIN_STEP = 0.8
MIN_INVERSE_GAIN = 0.5
FILTER_PAIR_KEYS = {"de_luca_paesano_ulivi": ("alpha", "beta"),
                    "reference_learning": ("alpha", "beta"),
                    "kavli": ("learning_filter", "memory_filter")}


def add_arguments(parser) -> None:
    parser.add_argument("--params", action="append", required=True, metavar="PARAMS",
                        help="scenario parameter file(s), merged in order (repeatable)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="NAME=VALUE", help="override one parameter (repeatable)")
    parser.add_argument("--identified", required=True, metavar="ID.yaml",
                        help="the loop ilc identify --out wrote")
    parser.add_argument("--out", required=True, metavar="DESIGN.yaml",
                        help="the parameter file to write")
    parser.add_argument("--law", choices=sorted(FILTER_PAIR_KEYS),
                        help="the law to design (default: the scenario's law.type)")
    parser.add_argument("--margin", type=float,
                        help="the contraction bound (default: certificate.margin)")
    parser.add_argument("--order", type=int, default=2,
                        help="Butterworth order of the memory filter (default 2)")
    parser.add_argument("--form", choices=("any", "lead", "inverse"), default="any",
                        help="the learning filter: lead (gain x time lead x B), inverse (gain x B "
                             "x the identified model's stable inverse, Kavli's L = B P^-1) or any "
                             "(default: whichever learns more)")
    parser.add_argument("--plot", metavar="FILE.png",
                        help="write each joint's designed contraction in the circle, against "
                             "frequency with its worst case over the window, and the error "
                             "predicted trial by trial")
    parser.add_argument("--json", action="store_true",
                        help="print the design and its certificate as JSON")


def _filter(gain: float, den: list, lead: float) -> dict:
    section = {"type": "transfer_function", "num": [float(gain)], "den": den,
               "application": "zero_phase"}
    if lead:
        section["lead"] = float(lead)
    return section


def _learning_filter(design) -> dict:
    den = design.butterworth_den()
    if design.form is LearningForm.LEAD:
        return _filter(design.gain, den, design.lead)
    a, b, delay = design.inverse
    return {"type": "cascade", "stages": ["band", "inverse"],
            "band": _filter(design.gain, den, 0.0),
            "inverse": {"type": "arx_inverse", "a": [float(v) for v in a],
                        "b": [float(v) for v in b], "delay": int(delay)}}


def designed_parameters(flat: dict, law_type: str, designs: dict) -> dict:
    """``flat`` with its law replaced by the designed filter pairs, one sub-section per joint."""
    learning, memory = FILTER_PAIR_KEYS[law_type]
    result = {key: value for key, value in flat.items() if not key.startswith("law.")}
    result["law.type"] = law_type
    for joint, design in designs.items():
        result.update(flatten({f"law.{learning}.{joint}": _learning_filter(design),
                               f"law.{memory}.{joint}":
                                   _filter(1.0, design.butterworth_den(), 0.0)}))
    return result


def _describe(design) -> str:
    if design.form is LearningForm.LEAD:
        learning = f"L = {fmt(design.gain)} x lead {fmt(design.lead * 1e3)} ms x B"
    else:
        learning = f"L = {fmt(design.gain)} x B x P^-1 (the ARX model's stable inverse)"
    return (f"{learning}, B cut-off {fmt(design.cutoff_hz)} Hz; worst |B - L w| "
            f"{fmt(design.worst_contraction)}; predicted RMS ratio after 5 trials "
            f"{fmt(design.predicted_ratio)}; error below 1 % up to {fmt(design.bandwidth_hz)} Hz")


def _only(identified, joints):
    return dataclasses.replace(identified,
                               joints={joint: identified.joints[joint] for joint in joints})


def _certified(flat, law_type, designs, margin, name, identified, args):
    """The designed parameters, their scenario and its certificate."""
    designed = designed_parameters(flat, law_type, designs)
    designed["certificate.margin"] = margin
    designed["scenario.name"] = f"{name}_designed"
    designed["scenario.description"] = f"{name}: filters designed by ilc design on the loop " \
                                       f"identified from {identified.source or args.identified}"
    scenario = scenario_from_parameters(designed, args.out, sources=(args.out,))
    return designed, scenario, analyze(scenario)


def run(args) -> int:
    flat = merge_parameters(args.params + [args.identified], args.overrides)
    law_type = args.law or flat.get("law.type", "")
    if law_type not in FILTER_PAIR_KEYS:
        raise ILCInputError(f"ilc design designs the filter-pair laws {sorted(FILTER_PAIR_KEYS)}; "
                            f"the scenario's law is {law_type!r} (give --law)")
    joints = flat.get("joints")
    period = flat.get("sample_period")
    probe = dict(flat, **{"law.type": law_type})
    identified = identified_from_parameters(Parameters(probe, source=args.identified), joints,
                                            period) \
        if joints and period else None
    if identified is None:
        raise ILCInputError(f"{args.identified}: no plant.identified section (write it with ilc "
                            "identify --out), or the scenario gives no joints and sample_period")
    margin = flat.get("certificate.margin", 2 ** -0.5) if args.margin is None else args.margin
    check_plot_argument(args.plot)
    forms = tuple(LearningForm) if args.form == "any" else (LearningForm(args.form),)
    designs = design_filter_pairs(identified, float(margin), args.order, forms)
    name = str(flat.get("scenario.name", pathlib.Path(args.params[0]).stem))
    out = sys.stderr if args.json else sys.stdout
    designed, scenario, analysis = _certified(flat, law_type, designs, float(margin), name,
                                              identified, args)
    # The frequency test holds by construction; the lifted map of the whole trial can still fail at
    # the trial's edges (an inverse's end transient). Such joints are designed again without the
    # inverse, and a design no form certifies is not written.
    caps = {}
    for _ in range(INVERSE_RETRIES + 1):
        failing = {entry.name for entry in analysis.entries if entry.verdict == "may_diverge"}
        redo = sorted(joint for joint in failing if designs[joint].form is LearningForm.INVERSE)
        if not redo:
            break
        caps.update({joint: INVERSE_GAIN_STEP * designs[joint].gain for joint in redo})
        if all(caps[joint] >= MIN_INVERSE_GAIN for joint in redo):
            retry, how = forms, ("again with the inverse's gain at most "
                                 + ", ".join(f"{caps[j]:.3g}" for j in redo))
            how += " (or the lead)" if LearningForm.LEAD in forms else ""
        elif LearningForm.LEAD in forms:
            retry, how = (LearningForm.LEAD,), "with the time lead"
        else:
            break
        print(f"the lifted test fails for {redo} with the model inverse ({analysis.summary}); "
              f"designing them {how}",
              file=out, flush=True)
        designs.update(design_filter_pairs(_only(identified, redo), float(margin), args.order,
                                           retry, caps))
        designed, scenario, analysis = _certified(flat, law_type, designs, float(margin), name,
                                                  identified, args)
    if analysis.verdict == "may_diverge":
        raise ILCInputError(f"no design passes the certificate: {analysis.summary}; nothing "
                            "written")
    lines = [f"{scenario.name}: {law_type}, B = zero-phase Butterworth (order {args.order}); "
             f"margin {float(margin):.4g} over the identified window"]
    lines += [f"  {joint}: {_describe(design)}" for joint, design in designs.items()]
    lines.append(f"certificate: {analysis.verdict}")
    lines += [f"  {entry.summary}" for entry in analysis.entries
              if entry.verdict != "converges_monotonically"][:6]
    if analysis.lifted_note:
        lines.append(f"  lifted: {analysis.lifted_note}")
    print("\n".join(lines), file=out, flush=True)
    header = "Written by ilc design: " + " ".join(f"--params {path}" for path in args.params) + \
             f" --identified {args.identified}\n" + "\n".join(lines) + \
             f"\n\nUse it as the scenario's file: ilc simulate {args.out}; " \
             f"ilc analyze {args.out}; the learner's params_file."
    target = pathlib.Path(args.out)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(parameter_file_text(designed, header))
    print(f"design written to {target}", file=sys.stderr)
    if args.plot:
        from ilc_core.design.plots import plot_design
        curves = {joint: design_curves(identified.joints[joint], design,
                                       identified.unknown_gain_factor)
                  for joint, design in designs.items()}
        print("plot written to "
              f"{plot_design(curves, designs, float(margin), scenario.name, args.plot)}",
              file=sys.stderr)
    if args.json:
        print_json({"scenario": scenario.name, "law": law_type, "margin": float(margin),
                    "verdict": analysis.verdict,
                    "joints": {joint: {"form": d.form.value, "gain": d.gain, "lead_s": d.lead,
                                       "cutoff_hz": d.cutoff_hz, "order": d.order,
                                       "worst_contraction": d.worst_contraction,
                                       "predicted_ratio_after_5": d.predicted_ratio,
                                       "bandwidth_hz": d.bandwidth_hz}
                               for joint, d in designs.items()},
                    "certificate": analysis.to_dict()})
    return 0
