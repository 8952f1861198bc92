"""Arguments and output shared by the scenario subcommands."""

from __future__ import annotations

import argparse
import json
import math
import sys


def add_scenario_arguments(parser) -> None:
    parser.add_argument("params", nargs="+", metavar="PARAMS",
                        help="ROS 2 parameter file(s) of the scenario, merged in order (later ones override)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                        help="override one parameter, e.g. --set law.alpha.value=0.5 (repeatable)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    parser.add_argument("--plot", metavar="FILE.png", help="write the plot to this file")


def trial_count(text: str) -> int:
    """``--trials``: a whole number of trials, at least 1 (argparse names the argument)."""
    try:
        count = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number of trials, got {text!r}") from None
    if count < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {count}")
    return count


def check_plot_argument(path) -> None:
    """Refuse a ``--plot`` file that cannot be written before the run, not after it."""
    if path is None:
        return
    from ilc_core.scenario.plots import check_plot_file  # matplotlib only when a plot is asked for
    check_plot_file(path, what="--plot")


def _finite(value):
    """JSON has no NaN or infinity: write them as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    return value


def print_json(data) -> None:
    json.dump(_finite(data), sys.stdout, indent=2)
    sys.stdout.write("\n")


def fmt(value, digits: int = 4) -> str:
    if value is None:
        return "-"
    return f"{value:.{digits}g}"
