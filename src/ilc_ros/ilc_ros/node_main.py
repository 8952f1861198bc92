"""The one ``main()`` of every executable: build the node(s), spin, stop cleanly.

What it guarantees, for one node or several composed in one process (one executor):

* ``--help`` prints what the executable runs and every parameter of its table, then exits 0;
* a node that cannot start (a bad or missing parameter) logs one FATAL line naming the
  problem and the process exits 1; a ``--params-file`` with no section for a node is warned
  about, naming the file and its sections (``ilc_ros.parameters``);
* SIGINT and SIGTERM stop it, however many arrive and whenever (a terminal's Ctrl-C reaches
  the whole process group and ``ros2 launch`` forwards another): the handlers only ask for
  the stop; the loop then calls each node's ``on_shutdown()`` (flush what must not be lost,
  with the ROS context still up), destroys the nodes and shuts rclpy down. Exit status 0, no
  traceback. rclpy's own handlers are not installed: they would shut the context down under a
  callback, and Python's KeyboardInterrupt could land anywhere, even inside ``destroy_node``.
  Once the nodes are closed a console script ignores both signals (``run_nodes(exiting=True)``),
  so that one arriving while the interpreter and the middleware finalize cannot kill it either;
* the executor is chosen by the first node's ``executor`` parameter (``single``: rclpy's
  SingleThreadedExecutor; ``events``: the experimental EventsExecutor, the fastest here, which
  only works as a ``spin_once`` loop in the main thread), its ``busy_wait`` parameter polls
  instead of sleeping. rclpy 7.1.6's MultiThreadedExecutor collapses at kHz rates: never used.
  A program may default to another executor (``NodeProgram.default_executor``): its nodes
  declare their ``executor`` parameter with that default (``parameters.set_program_defaults``),
  so that any file or ``-p`` of the user's wins and the parameter shows the executor in force.
"""

from __future__ import annotations

import dataclasses
import signal
import sys
from typing import Callable, Dict, List, Optional, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ilc_formats.errors import ILCInputError
from ilc_formats.parameter_table import ParameterSpec, ParameterTable

from .parameters import remember_parameter_files, set_program_defaults, warn_about_parameter_files

EXECUTORS = ("single", "events")
SPIN_TIMEOUT_SEC = 0.1  # how late a stop request may be noticed while nothing else happens


def executor_parameters() -> List[ParameterSpec]:
    """The two entries every node's table carries, read by ``run_nodes``."""
    return [
        ParameterSpec("executor", "single",
                      "single: rclpy's SingleThreadedExecutor | events: the experimental "
                      "EventsExecutor (faster; spun with spin_once in the main thread)",
                      choices=EXECUTORS),
        ParameterSpec("busy_wait", False,
                      "poll for work (spin_once with a zero timeout) instead of sleeping "
                      "until it arrives: saves a thread wake-up per message in lockstep "
                      "for a whole CPU core"),
    ]


@dataclasses.dataclass(frozen=True)
class NodeProgram:
    """An executable: its nodes (built in this order, on one executor) and its --help."""

    name: str
    description: str
    factories: Sequence[Callable[[], Node]]
    tables: Sequence[ParameterTable] = ()
    default_executor: Optional[str] = None   # None: the tables' default (single)

    def __post_init__(self):
        if self.default_executor is not None and self.default_executor not in EXECUTORS:
            raise ValueError(f"default_executor must be one of {EXECUTORS}, "
                             f"got {self.default_executor!r}")


class StopRequest:
    """Set by SIGINT/SIGTERM; the spin loop checks it. Never raises in the interrupted code."""

    def __init__(self):
        self.signal_name: Optional[str] = None

    def __bool__(self) -> bool:
        return self.signal_name is not None

    def __call__(self, signum, frame) -> None:
        if self.signal_name is None:
            self.signal_name = signal.Signals(signum).name

    def install(self) -> dict:
        """Handle SIGINT and SIGTERM; returns the handlers it replaced."""
        return {signum: signal.signal(signum, self) for signum in (signal.SIGINT, signal.SIGTERM)}


def _print_help(program: NodeProgram) -> None:
    print(f"usage: {program.name} [--help] [--ros-args ...]\n")
    print(program.description.strip())
    if program.default_executor is not None:
        print(f"\nexecutor defaults to {program.default_executor!r} in this program")
    for parameters in program.tables:
        print(f"\nparameters of {parameters.node_name} "
              "(--ros-args -p NAME:=VALUE or --params-file FILE):")
        print(parameters.help_text())


def _wants_help(args: Sequence[str]) -> bool:
    own = list(args[1:])
    if "--ros-args" in own:
        own = own[:own.index("--ros-args")]
    return "--help" in own or "-h" in own


def _make_executor(nodes: Sequence[Node]):
    first = nodes[0]
    kind = first.get_parameter("executor").value if first.has_parameter("executor") else "single"
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=first.context)
    return SingleThreadedExecutor(context=first.context)


def _spin_timeout(nodes: Sequence[Node]) -> float:
    first = nodes[0]
    busy = first.has_parameter("busy_wait") and first.get_parameter("busy_wait").value
    return 0.0 if busy else SPIN_TIMEOUT_SEC


def run_nodes(program: NodeProgram, args: Optional[Sequence[str]] = None,
              exiting: bool = False) -> int:
    """Run ``program`` until SIGINT/SIGTERM; the exit status (0, or 1 when a node cannot start).

    ``exiting``: the process ends when this returns (a console script). SIGINT and SIGTERM are then
    ignored for good once the nodes are closed: Python restores the default handlers while the
    interpreter finalizes, and a second Ctrl-C (``ros2 launch`` forwards one after the terminal's)
    arriving while the middleware tears down would otherwise kill the process (exit -2). Without
    it the handlers in place before are restored (a program embedding the nodes).
    """
    args = list(sys.argv if args is None else args)
    if _wants_help(args):
        _print_help(program)
        return 0
    stop = StopRequest()
    previous = stop.install()
    try:
        return _run(program, args, stop)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_IGN if exiting
                          else handler if handler is not None else signal.SIG_DFL)


def _run(program: NodeProgram, args: List[str], stop: StopRequest) -> int:
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    context = rclpy.get_default_context()
    remember_parameter_files(context, args)
    set_program_defaults(context, _program_defaults(program))
    try:
        return _build_and_spin(program, context, stop)
    finally:
        set_program_defaults(context, {})  # the default context outlives this program's nodes


def _build_and_spin(program: NodeProgram, context, stop: StopRequest) -> int:
    logger = rclpy.logging.get_logger(program.name)
    nodes: List[Node] = []
    try:
        for factory in program.factories:
            if stop:
                break
            nodes.append(factory())
    except (ILCInputError, ParameterException, ValueError) as error:
        warn_about_parameter_files(context, logger)
        logger.fatal(f"cannot start: {error}")
        _close(nodes, None)
        return 1
    warn_about_parameter_files(context, logger)
    if stop or not nodes:
        if stop:
            logger.info(f"{stop.signal_name}: stopping")
        _close(nodes, None)
        return 0
    executor = _make_executor(nodes)
    for node in nodes:
        executor.add_node(node)
    timeout = _spin_timeout(nodes)
    try:
        while not stop and rclpy.ok(context=nodes[0].context):
            executor.spin_once(timeout_sec=timeout)
    except ExternalShutdownException:
        pass
    finally:
        if stop:
            logger.info(f"{stop.signal_name}: stopping")
        _close(nodes, executor)
    return 0


def _program_defaults(program: NodeProgram) -> Dict[str, str]:
    """The program's own defaults for the entries of every node it builds (none, or executor)."""
    return {} if program.default_executor is None else {"executor": program.default_executor}


def _close(nodes: Sequence[Node], executor) -> None:
    """on_shutdown of each node (newest first), then the executor, the nodes and rclpy."""
    for node in reversed(nodes):
        on_shutdown = getattr(node, "on_shutdown", None)
        if on_shutdown is not None:
            try:
                on_shutdown()
            except Exception as error:  # one node's failure must not leave the others unflushed
                node.get_logger().error(f"on shutdown: {type(error).__name__}: {error}")
    if executor is not None:
        executor.shutdown()
    for node in reversed(nodes):
        node.destroy_node()
    rclpy.try_shutdown()


def main_for(program: NodeProgram) -> Callable[[], int]:
    """A console-script entry point running ``program``."""
    def main(args=None) -> int:
        return run_nodes(program, args, exiting=True)
    return main
