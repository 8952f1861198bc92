"""`ilc analyze PARAMS`: will the scenario's learning law converge on its plant models?"""

from __future__ import annotations

import math
import sys

from ilc_core.commands.common import add_scenario_arguments, check_plot_argument, fmt, print_json
from ilc_core.scenario import load_scenario
from ilc_core.scenario.analysis import analyze


def add_arguments(parser) -> None:
    add_scenario_arguments(parser)


def _bands(bands) -> str:
    return ", ".join(f"{low:.4g}-{high:.4g}" for low, high in bands) or "-"


def format_frequency(hz, tolerance_hz) -> str:
    """A refined frequency with the significant digits its tolerance supports (a grid point,
    tolerance 0 or unknown, with 4)."""
    if hz is None:
        return "-"
    if not tolerance_hz or hz == 0.0:
        return fmt(hz)
    digits = int(math.floor(math.log10(abs(hz) / tolerance_hz)))
    return f"{hz:.{min(max(digits, 4), 9)}g}"


def _lifted_cases(joints) -> str:
    """Which lifted structure applied and how rho and sigma were computed, once per case."""
    cases = {}
    for entry in joints:
        methods = entry.get("lifted_methods")
        if methods:
            case = (f"{entry['lifted_structure'].replace('_', ' ')} map: rho by "
                    f"{methods['spectral_radius']}, sigma_max by {methods['max_singular_value']}")
            cases.setdefault(case, []).append(methods.get("lanczos_steps"))
    described = []
    for case, steps in cases.items():
        steps = [count for count in steps if count]
        if steps:
            case += (f" ({min(steps)} steps)" if min(steps) == max(steps)
                     else f" ({min(steps)}-{max(steps)} steps)")
        described.append(case)
    return "; ".join(described)


def run(args) -> int:
    check_plot_argument(args.plot)
    scenario = load_scenario(args.params, args.overrides)
    analysis = analyze(scenario)
    if args.plot:
        from ilc_core.scenario.plots import plot_analysis
        written = plot_analysis(analysis, args.plot)
        print(f"plot written to {written}", file=sys.stderr)
    data = analysis.to_dict()
    if args.json:
        print_json(data)
        return 0
    print(f"{scenario.name}: {scenario.law.name} on {len(scenario.plant.joint_names)} joint(s), "
          f"{scenario.plant.reference.n_samples} samples at {scenario.plant.sample_period:g} s")
    header = ("joint", "model", "max |b-aw|", "at Hz", "above 1 (Hz)",
              f"above {scenario.margin:.3g} (Hz)", "lifted rho", "lifted sigma", "verdict")
    rows = [(entry["name"], entry["model"], fmt(entry["max_contraction"], 6),
             format_frequency(entry["max_contraction_hz"],
                              entry.get("max_contraction_tolerance_hz")),
             _bands(entry["bands_above_1"]), _bands(entry["bands_above_margin"]),
             fmt(entry["lifted_spectral_radius"]), fmt(entry["lifted_max_singular_value"]),
             entry["verdict"])
            for entry in data["joints"]]
    widths = [max(len(str(row[column])) for row in rows + [header])
              for column in range(len(header))]
    for row in [header] + rows:
        print("  ".join(str(cell).ljust(width) for cell, width in zip(row, widths)))
    grid = data.get("grid")
    if grid:
        kinds = ", ".join(f"{count} {kind.replace('_', '-')}"
                          for kind, count in grid["kinds"].items() if count)
        print(f"grid: {grid['n_points']} frequencies ({kinds}), {grid['resonances']} poles/zeros "
              "resolved; every local maximum refined")
    cases = _lifted_cases(data["joints"])
    if cases:
        print(f"lifted: {cases}")
    if analysis.lifted_note:
        print(f"note: {analysis.lifted_note}")
    print(f"verdict: {analysis.verdict.replace('_', ' ')}")
    print(f"  {analysis.summary}")
    return 0
