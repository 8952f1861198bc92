"""The `ilc` command: the ILC engine from a shell, no ROS graph needed.

Each subcommand lives in its own module and registers itself through
``SUBCOMMANDS``: (name, module, one-line help). A module provides
``add_arguments(parser)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ilc_core import __version__
from ilc_core.trial import ILCInputError

SUBCOMMANDS = (
    ("analyze", "ilc_core.commands.analyze",
     "convergence certificate of a scenario's learning law on its plant models"),
    ("simulate", "ilc_core.commands.simulate",
     "run the learning iteration on the scenario's numpy plant model, error per trial"),
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ilc", description="Iterative learning control for robot arms: analyse and simulate "
                                "learning scenarios, learn from trial bags.")
    parser.add_argument("--version", action="version", version=f"ilc {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name, help_text in SUBCOMMANDS:
        module = importlib.import_module(module_name)
        subparser = commands.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(subparser)
        subparser.set_defaults(handler=module.run)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "handler", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args.handler(args) or 0)
    except ILCInputError as error:  # bad parameters or data: say what, no traceback
        print(f"ilc {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
