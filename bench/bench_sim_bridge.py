"""Lockstep throughput of the sim_bridge node: a PD loop closed over ROS topics.

Run (after `bash scripts/setup.sh; source install/setup.bash`; about three minutes on two cores):
    python bench/bench_sim_bridge.py
    python bench/bench_sim_bridge.py --arms oh_1988 --steps 3000 --repeats 1     # quicker

For each two-joint arm, the same PD law (plain Python floats) closes the loop
  (c) around ArmSimulator alone, no ROS: the ceiling;
  (b) over topics, the simulator node and a PD controller node composed in ONE process, one
      executor;
  (a) over topics, the installed `simulator` executable and the PD controller in TWO processes;
  (d) the transport floor: the same JointState bytes bounced back unchanged (no simulation, no PD),
      in one process and across two, with the EventsExecutor;
and every ROS run must end in exactly (bit for bit) the state of the plain run. The controller runs
on simulation time (use_sim_time), as it would in a simulated graph, so /clock costs what it costs
there. Each figure is the best of --repeats runs (the machine is shared; the median is printed
too). A per-step breakdown of the CPU time of each callback follows the table. Goals of the issue:
2,500 steps/s across two processes (the 400 us period of the 1989 arm in real time), 15,000
composed.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import pathlib
import statistics
import subprocess
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from ilc_formats.joint_state_cdr import JointStateReader
from sim_bridge.physics import ArmSimulator
from ilc_ros.qos import COMMAND_QOS, STATE_QOS
from sim_bridge.simulator_node import SimulatorNode
from ilc_ros.joint_states import EffortCommandEncoder
from ilc_ros.ros_domain import claim_domain_id

ARMS = {  # robot: (what it is, kp, kd, target offset from the initial configuration in rad)
    "deluca_1989": ("De Luca 1989 (400 us; armature + damping solved in software each step)",
                    (4000.0, 2000.0), (400.0, 200.0), 0.1),
    "oh_1988": ("Oh 1988 (2.5 ms; plain rigid two-link arm)", (200.0, 100.0), (20.0, 10.0), 0.1),
}
GOAL_TWO_PROCESSES, GOAL_ONE_PROCESS = 2500.0, 15000.0
FAST_DDS = {  # environment of both processes
    "default": {},
    "sync": {"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS"},
    "shm": {"FASTDDS_BUILTIN_TRANSPORTS": "SHM"},
    "udp": {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"},
}
CLOCK_EVERY_STEP, CLOCK_10_MS = 0.0, 0.01


@contextlib.contextmanager
def environment(extra):
    saved = {key: os.environ.get(key) for key in extra}
    os.environ.update(extra)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@contextlib.contextmanager
def ros_context(domain_id, fast_dds="default"):
    with environment(FAST_DDS[fast_dds]):  # Fast DDS reads these when the participant is created
        context = rclpy.context.Context()
        rclpy.init(context=context, domain_id=domain_id)
        try:
            yield context
        finally:
            context.try_shutdown()


class PdLaw:
    """u = kp (q* - q) - kd qd, q* = initial configuration + offset; floats, no numpy
    (2 joints)."""

    def __init__(self, robot: str):
        _, self.kp, self.kd, offset = ARMS[robot]
        with ArmSimulator(robot) as sim:
            self.names = list(sim.actuated_joint_names)
            self.target = [q + offset for q in sim.state().positions.tolist()]

    def __call__(self, positions, velocities):
        return [kp * (target - q) - kd * qd for kp, kd, target, q, qd
                in zip(self.kp, self.kd, self.target, positions, velocities)]


class PdController(Node):
    """Answers every new joint_states stamp with a PD effort command stamped with it, `steps`
    times; raw bytes both ways, the simulator node's own fast path (sim_bridge.joint_state_cdr)."""

    def __init__(self, robot: str, steps: int, context):
        super().__init__("bench_pd_controller", context=context,
                         parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.law, self.steps = PdLaw(robot), steps
        self.answered, self.last_stamp, self.started, self.finished, self.final = (
            0, None, None, None, None)
        self._command, self._reader = EffortCommandEncoder(self.law.names), JointStateReader()
        self._publisher = self.create_publisher(JointState, "effort_commands", COMMAND_QOS)
        self.callback_seconds = 0.0  # time spent in on_state: the per-step breakdown
        # the simulator's, from /diagnostics
        self.simulator_callback_micros, self._busiest_window = None, 0.0
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.create_subscription(JointState, "joint_states", self.on_state_timed, STATE_QOS,
                                 raw=True)

    def on_state(self, data: bytes) -> None:
        stamp, _, (positions, velocities, _) = self._reader.read(data, fields=(0, 1))
        if stamp == self.last_stamp:
            return  # the waiting state published twice (at start and on our match)
        self.last_stamp = stamp
        if self.answered == self.steps:
            self.final, self.finished = np.asarray(positions), time.perf_counter()
            return
        if self.started is None:
            self.started = time.perf_counter()
        self._publisher.publish(self._command.encode(stamp, self.law(positions, velocities)))
        self.answered += 1

    def _on_diagnostics(self, message: DiagnosticArray) -> None:
        for status in message.status:
            values = {item.key: item.value for item in status.values}
            if ("callback_us_per_step" in values
                    and float(values["steps_per_wall_second"]) > self._busiest_window):
                self._busiest_window = float(values["steps_per_wall_second"])
                self.simulator_callback_micros = float(values["callback_us_per_step"])

    def on_state_timed(self, data: bytes) -> None:
        begin = time.perf_counter()
        self.on_state(data)
        self.callback_seconds += time.perf_counter() - begin

    def callback_micros(self) -> float:
        return self.callback_seconds / self.answered * 1e6

    def rate(self) -> float:
        return self.steps / (self.finished - self.started)


def spin_until(executor, done, timeout=60.0, busy_wait=False):
    """A spin_once loop in the main thread: the one way the EventsExecutor works (fine for the
    other)."""
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.0 if busy_wait else 0.1)


def make_executor(kind, context):
    return (EventsExecutor(context=context) if kind == "events"
            else SingleThreadedExecutor(context=context))


def installed_simulator():
    from ament_index_python.packages import get_package_prefix
    return pathlib.Path(get_package_prefix("sim_bridge")) / "lib" / "sim_bridge" / "simulator"


def run_plain(robot, steps):
    law = PdLaw(robot)
    with ArmSimulator(robot) as sim:
        state = sim.state()
        start = time.perf_counter()
        for _ in range(steps):
            sim.set_efforts_by_name(law.names, law(state.positions.tolist(),
                                                   state.velocities.tolist()))
            state = sim.step()
        return steps / (time.perf_counter() - start), np.asarray(state.positions), None


def run_one_process(robot, steps, domain_id, kind="events", clock=CLOCK_10_MS, fast_dds="default"):
    with ros_context(domain_id, fast_dds) as context:
        rclpy.logging.set_logger_level("sim_bridge", rclpy.logging.LoggingSeverity.WARN)
        simulator = SimulatorNode(context=context, parameter_overrides=[
            Parameter("robot", value=robot), Parameter("clock_publish_period", value=clock)])
        controller = PdController(robot, steps, context)
        executor = make_executor(kind, context)
        for node in (simulator, controller):
            executor.add_node(node)
        spin_until(executor, lambda: controller.final is not None)
        executor.shutdown()
        simulator.close()
        for node in (simulator, controller):
            node.destroy_node()
    if controller.final is None:
        raise RuntimeError(f"the loop stopped after {controller.answered} of {steps} steps")
    return controller.rate(), controller.final, (simulator.callback_micros_per_step,
                                                 controller.callback_micros())


def run_two_processes(robot, steps, domain_id, kind="events", clock=CLOCK_10_MS,
                      fast_dds="default", busy_wait=False, busy_wait_simulator=None):
    """busy_wait: the controller polls; busy_wait_simulator (default: the same) the simulator."""
    busy_wait_simulator = busy_wait if busy_wait_simulator is None else busy_wait_simulator
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), **FAST_DDS[fast_dds])
    process = subprocess.Popen(
        [str(installed_simulator()), "--ros-args", "--log-level", "warn", "-p", f"robot:={robot}",
         "-p", f"executor:={kind}", "-p", f"clock_publish_period:={clock}",
         "-p", f"busy_wait:={busy_wait_simulator}"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        with ros_context(domain_id, fast_dds) as context:
            controller = PdController(robot, steps, context)
            executor = make_executor(kind, context)
            executor.add_node(controller)
            spin_until(executor,
                       lambda: controller.final is not None or process.poll() is not None,
                       busy_wait=busy_wait)
            executor.shutdown()
            controller.destroy_node()
    finally:
        process.send_signal(2)
        output, _ = process.communicate(timeout=20)
    if controller.final is None:
        raise RuntimeError(f"the loop stopped after {controller.answered} of {steps} steps: "
                           f"{output}")
    return controller.rate(), controller.final, (controller.simulator_callback_micros,
                                                 controller.callback_micros())


class Bouncer(Node):
    """(d): sends `bounces` JointState byte strings on ping and counts what comes back on pong."""

    def __init__(self, context, payload, bounces, echo=False):
        super().__init__("bench_echo" if echo else "bench_ping", context=context)
        self.payload, self.left, self.started, self.finished = payload, bounces, None, None
        inbox, outbox = ("ping", "pong") if echo else ("pong", "ping")
        self._publisher = self.create_publisher(JointState, outbox, COMMAND_QOS)
        callback = self._publisher.publish if echo else self._on_pong
        self.create_subscription(JointState, inbox, callback, STATE_QOS, raw=True)

    def start(self):
        while self._publisher.get_subscription_count() == 0:
            time.sleep(0.01)
        time.sleep(0.2)  # the return path's discovery too
        self.started = time.perf_counter()
        self._publisher.publish(self.payload)

    def _on_pong(self, data):
        self.left -= 1
        if self.left == 0:
            self.finished = time.perf_counter()
        else:
            self._publisher.publish(data)


def run_bounce(robot, bounces, domain_id, two_processes):
    payload = _state_bytes(robot)
    process = None
    if two_processes:
        process = subprocess.Popen([sys.executable, __file__, "--echo", str(domain_id)],
                                   env=dict(os.environ),
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        with ros_context(domain_id) as context:
            nodes = [Bouncer(context, payload, bounces)]
            if not two_processes:
                nodes.append(Bouncer(context, payload, 0, echo=True))
            executor = EventsExecutor(context=context)
            for node in nodes:
                executor.add_node(node)
            nodes[0].start()
            spin_until(executor, lambda: nodes[0].finished is not None)
            executor.shutdown()
            for node in nodes:
                node.destroy_node()
    finally:
        if process is not None:
            process.terminate()
            process.wait(timeout=20)
    if nodes[0].finished is None:
        raise RuntimeError("the bounce loop stopped")
    return bounces / (nodes[0].finished - nodes[0].started), None, None


def echo_forever(domain_id):
    with ros_context(domain_id) as context:
        node = Bouncer(context, b"", 0, echo=True)
        executor = EventsExecutor(context=context)
        executor.add_node(node)
        with contextlib.suppress(KeyboardInterrupt):
            while context.ok():
                executor.spin_once(timeout_sec=0.1)


def _state_bytes(robot):
    from ilc_ros.joint_states import JointStateEncoder
    with ArmSimulator(robot) as sim:
        return JointStateEncoder(sim.joint_names).encode(0.0, sim.state())


def best_of(repeats, run, *args, **kwargs):
    """(best rate, median rate, end state, callback breakdown of the best run)."""
    results = [run(*args, **kwargs) for _ in range(repeats)]
    best = max(results, key=lambda result: result[0])
    return best[0], statistics.median(result[0] for result in results), best[1], best[2]


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arms", nargs="+", default=list(ARMS), choices=list(ARMS))
    parser.add_argument("--steps", type=int, default=4000, help="lockstep steps per ROS run")
    parser.add_argument("--repeats", type=int, default=3,
                        help="runs per row; the best is reported")
    parser.add_argument("--echo", type=int, help=argparse.SUPPRESS)  # the far end of (d)
    arguments = parser.parse_args()
    # Both processes discover on localhost only, as the tests do (SHM-only discovery needs both
    # alike).
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if arguments.echo is not None:
        return echo_forever(arguments.echo)

    every, tenth = CLOCK_EVERY_STEP, CLOCK_10_MS
    plans = [  # label, function, keyword arguments, /clock, Fast DDS
        ("(b) one process, events", run_one_process, dict(clock=every), every, "default"),
        ("(b) one process, events", run_one_process, dict(clock=tenth), tenth, "default"),
        ("(b) one process, single-threaded", run_one_process, dict(kind="single", clock=tenth),
         tenth, "default"),
        ("(a) two processes, events", run_two_processes, dict(clock=every), every, "default"),
        ("(a) two processes, events", run_two_processes, dict(clock=tenth), tenth, "default"),
        ("(a) two processes, events", run_two_processes, dict(clock=tenth, fast_dds="sync"),
         tenth, "sync"),
        ("(a) two processes, events", run_two_processes, dict(clock=tenth, fast_dds="shm"),
         tenth, "shm"),
        ("(a) two processes, events, simulator polls", run_two_processes,
         dict(clock=tenth, busy_wait_simulator=True), tenth, "default"),
        ("(a) two processes, events, controller polls", run_two_processes,
         dict(clock=tenth, busy_wait=True, busy_wait_simulator=False), tenth, "default"),
        ("(a) two processes, single-threaded", run_two_processes,
         dict(kind="single", clock=tenth), tenth, "default"),
    ]
    rows = []  # (robot, label, clock, Fast DDS, best, median, same end state, callback breakdown)
    with claim_domain_id() as domain_id:
        for robot in arguments.arms:
            reference = run_plain(robot, arguments.steps)[1]
            best, median, _, _ = best_of(arguments.repeats, run_plain, robot,
                                         max(arguments.steps, 20000))
            rows.append((robot, "(c) ArmSimulator alone, same PD, no ROS", "-", "-", best, median,
                         "yes", None))
            for label, run, options, clock, fast_dds in plans:
                best, median, final, parts = best_of(arguments.repeats, run, robot,
                                                     arguments.steps, domain_id, **options)
                clock_text = "every step" if clock == every else f"{clock * 1e3:g} ms"
                rows.append((robot, label, clock_text, fast_dds, best, median,
                             "yes" if np.array_equal(final, reference) else "NO", parts))
                print(f"  {robot} {label} {clock_text} {fast_dds}: {best:.0f}", file=sys.stderr,
                      flush=True)
            for label, two in (("(d) bare bounce, one process, events", False),
                               ("(d) bare bounce, two processes, events", True)):
                best, median, _, _ = best_of(arguments.repeats, run_bounce, robot,
                                             arguments.steps, domain_id, two)
                rows.append((robot, label, "-", "default", best, median, "-", None))

    print(f"\nLockstep PD loop over ROS topics: {arguments.steps} steps per run, best (median) of "
          f"{arguments.repeats}; Python {sys.version.split()[0]}, rmw_fastrtps_cpp, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}\n")
    widths = (12, 44, 11, 8, 17, 12)
    header = ("arm", "run", "/clock", "Fast DDS", "steps/s", "same end state")
    print("  ".join(text.ljust(width) for text, width in zip(header, widths)))
    for robot, label, clock, fast_dds, best, median, same, _ in rows:
        values = (robot, label, clock, fast_dds, f"{best:>7,.0f} ({median:,.0f})", same)
        print("  ".join(str(value).ljust(width) for value, width in zip(values, widths)))
    print("\narms: " + "; ".join(f"{robot} = {ARMS[robot][0]}" for robot in arguments.arms))
    print("(d): round trips/s of the state bytes alone, bounced unchanged: the ceiling of any "
          "loop over these topics")
    print("\nwhere a step's time goes in the best runs (us of wall time; callbacks timed inside "
          "the run itself,\nthe simulator's in (a) from its /diagnostics callback_us_per_step):")
    for robot in arguments.arms:
        mine = [row for row in rows if row[0] == robot]
        one = max((row for row in mine if row[1].startswith("(b)")), key=lambda row: row[4])
        two = max((row for row in mine if row[1].startswith("(a)")), key=lambda row: row[4])
        plain = 1e6 / next(row for row in mine if row[1].startswith("(c)"))[4]
        bounce = {("one" in row[1]): 1e6 / row[4] for row in mine if row[1].startswith("(d)")}
        step, (simulator, controller) = 1e6 / one[4], one[7]
        print(f"  {robot} {one[1]}, /clock {one[2]}: {step:.0f} per step = simulator callback "
              f"{simulator:.0f} (ArmSimulator + PD alone: {plain:.0f}) + controller callback "
              f"{controller:.0f} + executor and transport {step - simulator - controller:.0f} "
              f"(bare round trip {bounce[True]:.0f})")
        step, (simulator, controller) = 1e6 / two[4], two[7]
        simulator = math.nan if simulator is None else simulator
        print(f"  {robot} {two[1]}, /clock {two[2]}, {two[3]}: {step:.0f} per step; simulator "
              f"callback {simulator:.0f}, controller callback {controller:.0f}: slower than in "
              f"(b) (each message wakes a cold vCPU; publish() to another process costs tens of "
              f"us), and overlapping in time, so they do not add up "
              f"(bare round trip {bounce[False]:.0f})")
    for robot in arguments.arms:
        two = max(row[4] for row in rows if row[0] == robot and row[1].startswith("(a)"))
        one = max(row[4] for row in rows if row[0] == robot and row[1].startswith("(b)"))
        print(f"{robot}: two processes {two:,.0f} steps/s (goal {GOAL_TWO_PROCESSES:,.0f}: "
              f"{'met' if two >= GOAL_TWO_PROCESSES else 'not met'}), "
              f"one process {one:,.0f} steps/s "
              f"(goal {GOAL_ONE_PROCESS:,.0f}: {'met' if one >= GOAL_ONE_PROCESS else 'not met'})")


if __name__ == "__main__":
    main()
