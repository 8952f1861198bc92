"""The child processes of a run: installed executables, each with its log file, each in a process
group of its own, stopped with SIGINT (then SIGKILL after a bound), and watched for dying. A
process whose spec is ``restartable`` (the learner: all it knows is in its crash-safe store) is
started again when it dies, a bounded number of times, each restart said in one line."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import pathlib
import signal
import subprocess
import time
from typing import Callable, Dict, List, Optional, Sequence, Set

from ilc_core.trial import ILCInputError

STOP_TIMEOUT_SEC = 20.0  # after SIGINT; then SIGKILL
LOG_TAIL_LINES = 12


def executable(package: str, name: str) -> pathlib.Path:
    """``lib/<package>/<name>`` of the installed package: what ``ros2 run`` starts."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        path = pathlib.Path(get_package_prefix(package)) / "lib" / package / name
    except PackageNotFoundError:
        raise ILCInputError(f"package {package} is not installed (source install/setup.bash)") \
            from None
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise ILCInputError(f"{path} is not an executable: is {package} built?")
    return path


PARAMS_FILE = "--params-file"


@dataclasses.dataclass(frozen=True)
class ProcessSpec:
    """One process of the graph: a name for the logs, the executable, its --ros-args, and the
    namespace of its nodes ("": the root; relative, so that a launch file's pushed namespace
    still applies above it)."""

    name: str
    package: str
    executable: str
    ros_arguments: Sequence[str]
    restartable: bool = False   # may be started again when it dies (Children's ``restarts``)
    namespace: str = ""

    def command(self) -> List[str]:
        remap = ["-r", f"__ns:=/{self.namespace}"] if self.namespace else []
        return [str(executable(self.package, self.executable)), "--ros-args",
                *self.ros_arguments, *remap]

    def in_namespace(self, namespace: str) -> "ProcessSpec":
        """The same process with every node of it in ``namespace`` (one robot of several: its
        topics, services and parameter files, keyed /**/<node>, all apply there); named after the
        namespace."""
        name = namespace.strip("/")
        return dataclasses.replace(self, name=f"{name.replace('/', '_')}_{self.name}",
                                   namespace=name)

    def parameter_files(self) -> List[str]:
        """The --params-file arguments in order: all a launch file needs to give a Node the same
        parameters (ValueError for any other ROS argument, which a Node would not get)."""
        arguments, files = list(self.ros_arguments), []
        while arguments:
            flag = arguments.pop(0)
            if flag != PARAMS_FILE or not arguments:
                raise ValueError(f"process {self.name}: {flag!r} in its ROS arguments "
                                 f"{list(self.ros_arguments)} is not a {PARAMS_FILE} FILE")
            files.append(arguments.pop(0))
        return files


class ChildDied(RuntimeError):
    """A process of the run exited while the run needed it; the message names it and its log."""


def exit_status(code: int) -> str:
    """A Popen returncode in words: ``-9 (SIGKILL)`` for a signal, else the number."""
    if code < 0:
        with contextlib.suppress(ValueError):
            return f"{code} ({signal.Signals(-code).name})"
    return str(code)


class Children:
    """The running processes of one run (a context manager: leaves none behind). ``restarts``: how
    often, in all, a restartable process that died is started again; ``say`` gets the line of
    each."""

    def __init__(self, log_directory: pathlib.Path, environment: Optional[Dict[str, str]] = None,
                 restarts: int = 0, say: Callable[[str], None] = print):
        self.log_directory = pathlib.Path(log_directory)
        self.log_directory.mkdir(parents=True, exist_ok=True)
        self.environment = dict(os.environ if environment is None else environment)
        self.environment.setdefault("PYTHONUNBUFFERED", "1")
        self.running: Dict[str, subprocess.Popen] = {}
        self.logs: Dict[str, pathlib.Path] = {}
        self.specs: Dict[str, ProcessSpec] = {}
        self.restarts_allowed, self.restarted, self.say = int(restarts), 0, say
        self._stopping = False
        self._interrupted: Set[str] = set()  # sent SIGINT (interrupt_all)

    def __enter__(self) -> "Children":
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()

    def start(self, spec: ProcessSpec) -> subprocess.Popen:
        log = self.log_directory / f"{spec.name}.log"
        handle = open(log, "ab")
        handle.write(f"$ {' '.join(spec.command())}\n".encode())
        handle.flush()
        # A process group of its own: a terminal's Ctrl-C reaches ilc run, which stops the children
        # itself, in order, instead of every child getting it at once.
        process = subprocess.Popen(spec.command(), stdout=handle, stderr=subprocess.STDOUT,
                                   env=self.environment,
                                   start_new_session=True)
        handle.close()
        self.running[spec.name] = process
        self.logs[spec.name] = log
        self.specs[spec.name] = spec
        return process

    def tail(self, name: str, lines: int = LOG_TAIL_LINES) -> str:
        try:
            text = self.logs[name].read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])

    def check(self) -> None:
        """A restartable process that exited on its own is started again while restarts are left;
        ChildDied if any other exited (or restarts are used up)."""
        if self._stopping:
            return
        for name, process in list(self.running.items()):
            code = process.poll()
            if code is None:
                continue
            restartable = self.specs[name].restartable
            if restartable and self.restarted < self.restarts_allowed:
                self.restarted += 1
                self.say(f"ilc run: process {name} exited with status {exit_status(code)}; "
                         f"starting it again (restart {self.restarted} of "
                         f"{self.restarts_allowed}), it goes on from its store "
                         f"(log: {self.logs[name]})")
                self.start(self.specs[name])
                continue
            used_up = (f" after {self.restarted} restart(s) (at most {self.restarts_allowed})"
                       if restartable else "")
            raise ChildDied(f"process {name} exited with status {exit_status(code)}{used_up}; "
                            f"the last lines of "
                            f"{self.logs[name]}:\n{self.tail(name)}")

    def interrupt_all(self) -> None:
        """SIGINT to every process still running (newest first), once, without waiting: they stop
        while the caller goes on (the run's plots); ``stop_all`` then waits for them."""
        self._stopping = True
        for name, process in reversed(list(self.running.items())):
            if name not in self._interrupted and process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGINT)
                self._interrupted.add(name)

    def stop_all(self, timeout: float = STOP_TIMEOUT_SEC) -> Dict[str, int]:
        """SIGINT to every process not sent one yet (newest first), SIGKILL to what is left after
        ``timeout``."""
        self.interrupt_all()
        codes: Dict[str, int] = {}
        deadline = time.monotonic() + timeout
        for name, process in self.running.items():
            try:
                codes[name] = process.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGKILL)
                codes[name] = process.wait()
        return codes
