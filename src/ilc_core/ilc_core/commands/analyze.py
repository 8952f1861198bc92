"""`ilc analyze PARAMS`: will the scenario's learning law converge on its plant models?"""

from __future__ import annotations

import sys

from ilc_core.commands.common import add_scenario_arguments, check_plot_argument, fmt, print_json
from ilc_core.scenario import load_scenario
from ilc_core.scenario.analysis import analyze


def add_arguments(parser) -> None:
    add_scenario_arguments(parser)


def _bands(bands) -> str:
    return ", ".join(f"{low:.3g}-{high:.3g}" for low, high in bands) or "-"


def run(args) -> int:
    check_plot_argument(args.plot)
    scenario = load_scenario(args.params, args.overrides)
    analysis = analyze(scenario)
    if args.plot:
        from ilc_core.scenario.plots import plot_analysis
        written = plot_analysis(analysis, args.plot)
        print(f"plot written to {written}", file=sys.stderr)
    if args.json:
        print_json(analysis.to_dict())
        return 0
    print(f"{scenario.name}: {scenario.law.name} on {len(scenario.plant.joint_names)} joint(s), "
          f"{scenario.plant.reference.n_samples} samples at {scenario.plant.sample_period:g} s")
    header = ("joint", "model", "max |b-aw|", "at Hz", "above 1 (Hz)", f"above {scenario.margin:.3g} (Hz)",
              "lifted rho", "lifted sigma", "verdict")
    rows = [(entry["name"], entry["model"], fmt(entry["max_contraction"]), fmt(entry["max_contraction_hz"]),
             _bands(entry["bands_above_1"]), _bands(entry["bands_above_margin"]),
             fmt(entry["lifted_spectral_radius"]), fmt(entry["lifted_max_singular_value"]), entry["verdict"])
            for entry in analysis.to_dict()["joints"]]
    widths = [max(len(str(row[column])) for row in rows + [header]) for column in range(len(header))]
    for row in [header] + rows:
        print("  ".join(str(cell).ljust(width) for cell, width in zip(row, widths)))
    if analysis.lifted_note:
        print(f"note: {analysis.lifted_note}")
    print(f"verdict: {analysis.verdict.replace('_', ' ')}")
    print(f"  {analysis.summary}")
    return 0
