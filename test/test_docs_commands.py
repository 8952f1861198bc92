"""Every shell command the README and docs/*.md show names things that exist: `ilc` subcommands
and their options, the executables `ros2 run` and the launch files `ros2 launch` would start, the
scripts `bash` and `python` run, and the params/, docs/, ... files given to them; and every
relative link of those pages points to a file.

Commands are read from fenced code blocks only. In a ```bash / ```sh / ```shell block every line
is a command, except comments, blank lines and heredoc bodies. In a ```console or plain ``` block,
which may show output, only a line after a `$ ` prompt or one starting with a known command word
is. A line ending in `\\`, or an indented line right after a command (a usage synopsis wrapped
by hand), continues it."""

from __future__ import annotations

import dataclasses
import functools
import os
import pathlib
import re
import shlex
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
INSTALL = ROOT / "install"
PAGES = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))

COMMAND_LANGUAGES = {"bash", "sh", "shell"}       # blocks that hold only commands
MIXED_LANGUAGES = {"console", ""}                 # blocks that may hold output too
PYTHONS = {"python", "python3", ".venv/bin/python", ".venv/bin/python3"}
COMMAND_WORDS = {"ilc", "ros2", "bash", "sh", "source", "colcon", "pip", "sudo", "export",
                 "cd"} | PYTHONS
# relative paths into the repository that a command may name and that must therefore exist
CHECKED_PREFIXES = ("params/", "docs/", "scripts/", "bench/", "test/", "src/", "install/")
SEPARATORS = {"|", "||", "&&", ";", "&"}
REDIRECTIONS = {">", ">>", "<", "2>", "2>>", "&>"}
FENCE = re.compile(r"^\s*```\s*([\w+-]*)")
HEREDOC = re.compile(r"<<-?\s*['\"]?(\w+)['\"]?")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


@dataclasses.dataclass(frozen=True)
class ShellCommand:
    """One simple command (no pipes or lists) of a fenced block, where it was written."""

    where: str
    words: tuple

    def __str__(self):
        return f"{self.where}: {' '.join(self.words)}"


def _is_command_start(line: str) -> bool:
    word = line.split(maxsplit=1)[0] if line.strip() else ""
    return word in COMMAND_WORDS or word.startswith(("install/", "./"))


def _logical_lines(block: list, language: str):
    """(line number in the block, command text) for every command of one fenced block."""
    current, start, heredoc_end = None, 0, None
    for number, raw in enumerate(block):
        if heredoc_end is not None:
            if raw.strip() == heredoc_end:
                heredoc_end = None
            continue
        line = raw.rstrip()
        if current is not None and (current.endswith("\\") or line[:1].isspace()):
            current = current.rstrip("\\") + " " + line.strip()
        else:
            if current is not None:
                yield start, current
            current = None
            stripped = line.strip()
            prompted = stripped.startswith("$ ")
            if prompted:
                stripped = stripped[2:]
            if (stripped and not stripped.startswith("#") and not line[:1].isspace()
                    and (prompted or language in COMMAND_LANGUAGES
                         or _is_command_start(stripped))):
                current, start = stripped, number
        heredoc = HEREDOC.search(line)
        if heredoc and current is not None:
            heredoc_end = heredoc.group(1)
    if current is not None:
        yield start, current


def _simple_commands(text: str, where: str):
    """The command text split into simple commands, redirections and their targets dropped."""
    lexer = shlex.shlex(text, posix=True)
    lexer.whitespace_split, lexer.commenters = True, "#"
    words, skip_next = [], False
    for word in lexer:
        if skip_next:
            skip_next = False
        elif word in SEPARATORS:
            if words:
                yield ShellCommand(where, tuple(words))
            words = []
        elif word in REDIRECTIONS:
            skip_next = True
        elif not word.startswith(("<", ">", "2>", "&>")):
            words.append(word)
    if words:
        yield ShellCommand(where, tuple(words))


def commands_in(text: str, name: str) -> list:
    """Every simple command of the fenced shell blocks of one page."""
    found, block, language, block_start = [], None, "", 0
    for number, line in enumerate(text.splitlines(), start=1):
        fence = FENCE.match(line)
        if fence and block is None:
            block, language, block_start = [], fence.group(1).lower(), number
        elif fence or (block is not None and line.strip() == "```"):
            if language in COMMAND_LANGUAGES | MIXED_LANGUAGES:
                for offset, command in _logical_lines(block, language):
                    found.extend(_simple_commands(command, f"{name}:{block_start + 1 + offset}"))
            block = None
        elif block is not None:
            block.append(line)
    return found


@functools.cache
def all_commands() -> tuple:
    return tuple(command for page in PAGES
                 for command in commands_in(page.read_text(), page.relative_to(ROOT).as_posix()))


def _help(*arguments) -> str:
    """`ilc ... --help` as a user's shell runs it (the installed command, entry points and all)."""
    executable = shutil.which("ilc") or str(INSTALL / "ilc_core" / "lib" / "ilc_core" / "ilc")
    run = subprocess.run([executable, *arguments, "--help"], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "COLUMNS": "100"})
    assert run.returncode == 0, f"ilc {' '.join(arguments)} --help failed: {run.stderr}"
    return run.stdout


@functools.cache
def ilc_subcommands() -> frozenset:
    # argparse lists each subcommand under COMMAND indented by exactly four spaces
    return frozenset(re.findall(r"^ {4}([a-z][\w-]*)(?:\s|$)", _help(), flags=re.MULTILINE))


@functools.cache
def ilc_options(*subcommand) -> frozenset:
    """The option strings argparse prints for `ilc [SUB]`: the invocation column of each
    option line (indented by two spaces), not option names quoted in help text."""
    options = set()
    for line in _help(*subcommand).splitlines():
        if re.match(r"^ {2}-", line):
            options.update(re.findall(r"--?[\w-]+", re.split(r"\s{2,}", line.strip())[0]))
    return frozenset(options)


def _option_name(word: str) -> str:
    """`[--trials` → `--trials`, `--set=x` → `--set`: options as a usage synopsis writes them."""
    return word.strip("[]").split("=", 1)[0].rstrip(".,]")


def _ilc_problems(command: ShellCommand, arguments: tuple) -> list:
    if not arguments:
        return []
    if arguments[0].startswith("-"):
        unknown = [word for word in arguments if word.startswith("-")
                   and _option_name(word) not in ilc_options()]
        return [f"{command}: `ilc` has no option {word}" for word in unknown]
    subcommand = arguments[0]
    if subcommand not in ilc_subcommands():
        return [f"{command}: `ilc {subcommand}` is no subcommand (ilc --help lists "
                f"{', '.join(sorted(ilc_subcommands()))})"]
    accepted = ilc_options(subcommand)
    return [f"{command}: `ilc {subcommand}` has no option {_option_name(word)}"
            for word in arguments[1:]
            if word.strip("[").startswith("--") and _option_name(word) not in accepted]


def _ros2_problems(command: ShellCommand) -> list:
    words = command.words
    if len(words) >= 4 and words[1] == "run":
        package, executable = words[2], words[3]
        if not (INSTALL / package / "lib" / package / executable).is_file():
            return [f"{command}: no executable install/{package}/lib/{package}/{executable}"]
        return _ilc_problems(command, words[4:]) if executable == "ilc" else []
    if len(words) >= 4 and words[1] == "launch":
        package, launch_file = words[2], words[3]
        share = INSTALL / package / "share" / package
        if not any(share.rglob(launch_file)):
            return [f"{command}: no launch file {launch_file} under install/{package}/share/"
                    f"{package}/"]
    return []      # ros2 param, bag, topic, ...: the ros2 CLI's own verbs


def _script_problems(command: ShellCommand) -> list:
    program, arguments = command.words[0], command.words[1:]
    if program in PYTHONS:
        if not arguments or arguments[0] in {"-", "-m", "-c"}:
            return []
        script = arguments[0]
    elif program in {"bash", "sh"} and arguments and not arguments[0].startswith("-"):
        script = arguments[0]
    elif program.startswith(("install/", "./")):
        script = program
    else:
        return []
    if not (ROOT / script).is_file():
        return [f"{command}: no file {script}"]
    return []


def _path_problems(command: ShellCommand) -> list:
    problems = []
    for word in command.words:
        for value in re.split(r":?=", word):
            value = value.strip("[]")
            if (value.startswith(CHECKED_PREFIXES) and not re.search(r"[<>*]|\.\.\.", value)
                    and not (ROOT / value).exists()):
                problems.append(f"{command}: no file {value}")
    return problems


def test_the_extraction_keeps_commands_and_leaves_output_out():
    page = "\n".join([
        "```", "ilc run params/a.yaml", "trial      joint2 rms", "    1   0.07998",
        "plot: .../plots/trials.png", "```",
        "```bash", "# a comment", "ilc analyze  PARAMS... [--set NAME=VALUE]...",
        "        [--json]", "python - <<'EOF'", "import pathlib", "EOF",
        "bash scripts/x.sh --a \\", "    --b && ros2 run p e > out.txt", "```",
        "```console", "$ ilc --help", "usage: ilc [-h]", "```",
        "```yaml", "ilc: not a command here", "```"])
    found = [command.words for command in commands_in(page, "page.md")]
    assert found == [("ilc", "run", "params/a.yaml"),
                     ("ilc", "analyze", "PARAMS...", "[--set", "NAME=VALUE]...", "[--json]"),
                     ("python", "-"),
                     ("bash", "scripts/x.sh", "--a", "--b"), ("ros2", "run", "p", "e"),
                     ("ilc", "--help")]


def test_the_pages_show_commands():
    # the quick start's two commands at least, so that the checks below cannot pass on nothing
    shown = {command.words for command in all_commands()}
    assert ("bash", "scripts/demo.sh") in shown and ("bash", "scripts/test.sh") in shown


def test_every_ilc_command_is_a_subcommand_with_options_it_accepts():
    problems = [problem for command in all_commands() if command.words[0] == "ilc"
                for problem in _ilc_problems(command, command.words[1:])]
    assert not problems, "\n".join(problems)


def test_every_ros2_run_and_launch_names_an_installed_executable_or_launch_file():
    if not INSTALL.is_dir():
        pytest.skip("the workspace is not built (bash scripts/setup.sh)")
    problems = [problem for command in all_commands() if command.words[0] == "ros2"
                for problem in _ros2_problems(command)]
    assert not problems, "\n".join(problems)


def test_every_script_and_file_a_command_names_exists():
    problems = [problem for command in all_commands()
                for problem in _script_problems(command) + _path_problems(command)]
    assert not problems, "\n".join(problems)


def test_every_relative_link_points_to_a_file():
    problems = []
    for page in PAGES:
        for target in LINK.findall(page.read_text()):
            path = target.split("#", 1)[0]
            if path and not re.match(r"^[a-z]+:", path) and not (page.parent / path).exists():
                problems.append(f"{page.relative_to(ROOT)}: link to {target}: no such file")
    assert not problems, "\n".join(problems)
