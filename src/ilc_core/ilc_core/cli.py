"""The `ilc` command: the ILC engine from a shell, no ROS graph needed.

Each subcommand lives in its own module and registers itself through
``SUBCOMMANDS``: (name, module, one-line help). A module provides
``add_arguments(parser)`` and ``run(args) -> int``.

Bad input, whether an argument argparse refuses or a parameter the engine refuses
(ILCInputError), exits with status 2 and one line on stderr naming it: no usage dump,
no traceback.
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


class CommandLineError(ILCInputError):
    """An argument argparse refused; the message starts with the (sub)command's name."""


class _Parser(argparse.ArgumentParser):
    """argparse, but a refused argument is one line (argparse prints the usage too) and an
    exception, so that ``main`` reports it like every other bad input."""

    def error(self, message):
        raise CommandLineError(f"{self.prog}: error: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="ilc", description="Iterative learning control for robot arms: analyse and simulate "
                                "learning scenarios, learn from trial bags.")
    parser.add_argument("--version", action="version", version=f"ilc {__version__}")
    # subparsers are made with the parent's class, so they refuse arguments the same way
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module_name, help_text in SUBCOMMANDS:
        module = importlib.import_module(module_name)
        subparser = commands.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(subparser)
        subparser.set_defaults(handler=module.run)
    return parser


def _one_line(text: str) -> str:
    # some messages quote a multi-line source (a YAML parser's pointer at the bad line)
    return " ".join(line.strip() for line in str(text).splitlines() if line.strip())


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except CommandLineError as error:
        print(_one_line(error), file=sys.stderr)
        return 2
    try:
        return int(args.handler(args) or 0)
    except ILCInputError as error:  # bad parameters or data: say what, no traceback
        print(f"ilc {args.command}: error: {_one_line(error)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
