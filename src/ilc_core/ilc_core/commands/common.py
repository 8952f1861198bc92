"""Arguments and output shared by the scenario subcommands."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys

from ilc_core.trial import ILCInputError


def add_scenario_arguments(parser) -> None:
    parser.add_argument("params", nargs="+", metavar="PARAMS",
                        help="ROS 2 parameter file(s) of the scenario, merged in order (later "
                             "ones override)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="NAME=VALUE",
                        help="override one parameter, e.g. --set law.alpha.value=0.5 (repeatable)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    parser.add_argument("--plot", metavar="FILE.png", help="write the plot to this file")


def trial_count(text: str) -> int:
    """``--trials``: a whole number of trials, at least 1 (argparse names the argument)."""
    try:
        count = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError("must be a whole number of trials, got "
                                         f"{text!r}") from None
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
    """``data`` as JSON on stdout; a stdout that cannot be written (a file on a full disk) is an
    ILCInputError saying so, not a traceback."""
    try:
        json.dump(_finite(data), sys.stdout, indent=2)
        sys.stdout.write("\n")
        sys.stdout.flush()
    except OSError as error:
        # What is left in the buffer would fail again at exit, with a warning: to /dev/null instead
        # (the Python documentation's idiom for a broken pipe).
        # ValueError: no descriptor (a captured stdout)
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise ILCInputError("cannot write the JSON result to stdout: "
                            f"{error.strerror or error}") from None


def fmt(value, digits: int = 4) -> str:
    if value is None:
        return "-"
    return f"{value:.{digits}g}"
