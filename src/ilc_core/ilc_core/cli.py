"""The `ilc` command: the ILC engine from a shell, no ROS graph needed.

Each subcommand lives in its own module and registers itself through
``SUBCOMMANDS``: (name, module, one-line help). A module provides
``add_arguments(parser)`` and ``run(args) -> int``. Packages above the core add
subcommands through the entry point group ``ilc.commands`` (name = module, the
module's ``HELP`` its one line): ``ilc run``, the learning run over ROS, comes
from ilc_bringup that way, so the core itself never needs ROS.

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
    ("learn", "ilc_core.commands.learn",
     "learn from recorded trial bags offline, with the learner's guard and memory store"),
    ("identify", "ilc_core.commands.identify",
     "identify the loop the law learns through from trial bags that played different memories"),
    ("design", "ilc_core.commands.design",
     "design a filter-pair law's filters from an identified loop, with a certified margin"),
)


PLUGIN_GROUP = "ilc.commands"
# The status of every refused input (an argument argparse refuses, an ILCInputError). 1 stays
# Python's own (an uncaught exception), so a script tells a bug from bad input; a subcommand's own
# statuses (ilc learn's LearnStatus) take 3 and up.
INPUT_ERROR_STATUS = 2


def plugin_commands() -> tuple:
    """(name, module, None) of the subcommands installed packages add (entry point group
    ilc.commands)."""
    from importlib.metadata import entry_points
    return tuple(sorted((entry.name, entry.value, None)
                        for entry in entry_points(group=PLUGIN_GROUP)
                        if entry.name not in {name for name, _, _ in SUBCOMMANDS}))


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
                                "learning scenarios, learn from trial bags, run a learning run "
                                "over ROS.")
    parser.add_argument("--version", action="version", version=f"ilc {__version__}")
    # subparsers are made with the parent's class, so they refuse arguments the same way
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module_name, help_text in SUBCOMMANDS + plugin_commands():
        module = importlib.import_module(module_name)
        help_text = help_text or getattr(module, "HELP", "")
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
        return INPUT_ERROR_STATUS
    try:
        return int(args.handler(args) or 0)
    except ILCInputError as error:  # bad parameters or data: say what, no traceback
        print(f"ilc {args.command}: error: {_one_line(error)}", file=sys.stderr)
        return INPUT_ERROR_STATUS


if __name__ == "__main__":
    sys.exit(main())
