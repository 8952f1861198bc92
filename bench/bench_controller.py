"""Trial wall time of the controller in lockstep with the simulator, against the trial's simulated
length.

Run (after `bash scripts/setup.sh; source install/setup.bash`), from the workspace root:
    python bench/bench_controller.py                       # every robot and set-up, a few minutes
    python bench/bench_controller.py --robots oh_1988 --setups in-process

For each paper robot it plays one trial of its params/controller_<robot>.yaml (the 1989 arm: the
9 s trial at 400 us = 22,501 steps) and prints the wall time of the control loop (first command to
last sample; the bag is written after and timed apart) for
  direct      the controller's TrialLoop on the ArmSimulator, no ROS (the ceiling);
  in-process  simulator node + controller node in one process, one executor, exchanging
              joint_states and effort_commands over DDS (hardware.port topics);
  in-process-direct  the same two nodes, the controller's loop driving the simulator's physics
              through its direct port (hardware.port direct, what sim_and_controller runs by
              default), joint_states published for observers at --joint-states-rates Hz;
  2-process   the installed `simulator` and `controller` executables (what a user runs);
with the SingleThreadedExecutor and the EventsExecutor (spin_once loop), and with the per-step
signal topics published or not (trial.publish_signals). "x real time" is simulated seconds per wall
second: above 1 the lockstep loop could run the robot at its control period. "x direct" is the
row's loop wall time over the no-ROS direct trial's of the same run (the machine's speed varies
from day to day; the ratio much less); "bag x direct" the time the row's trial bag took to write
over the same (the direct row writes its recording as the controller does, ilc_controller.bags,
twice: the figure is the second, a running controller's; the first bag of a process also pays
rosbags' type store imports, about 0.5 s once, printed under the row; the goal is at most 0.1).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import signal
import subprocess
import sys
import tempfile
import time

import rclpy
from ament_index_python.packages import get_package_prefix
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter

from ilc_controller.controller_node import ControllerNode
from ilc_controller.bags import write_bag
from ilc_controller.direct import play_trial
from ilc_controller.feedforward import zero_memory
from ilc_controller.settings import build_controller
from ilc_controller.trial_loop import TrialLoop
from ilc_formats.parameter_files import load_parameter_file
from ilc_ros.ros_domain import claim_domain_id
from sim_bridge.parameters import simulator_from_parameters
from sim_bridge.simulator_node import SimulatorNode

ROOT = pathlib.Path(__file__).resolve().parents[1]
PARAMS = ROOT / "params"
ROBOTS = ("deluca_1989", "oh_1988", "deluca_ulivi_1992_elastic", "kuka_iiwa")
SETUPS = ("direct", "in-process", "in-process-direct", "2-process", "2-process-tuned")
DEFAULT_SETUPS = ("direct", "in-process", "in-process-direct", "2-process")
TIMING = re.compile(r"([0-9.]+) s simulated in ([0-9.]+) s wall, bag written in ([0-9.]+) s")


def file_parameters(path, node):
    return load_parameter_file(path, node)


def direct(robot, directory=None):
    """The no-ROS trial; with ``directory``, its bag written there as the controller writes it
    (timed apart, as the nodes time theirs)."""
    built = build_controller(file_parameters(PARAMS / f"controller_{robot}.yaml",
                                             "ilc_controller"))
    settings, reference = built.settings, built.reference
    loop = TrialLoop(built.law, reference, zero_memory(
        settings.joints, settings.sample_period, reference.n_samples, settings.injection, 1,
        "none", ""), 1)
    simulator, _ = simulator_from_parameters(file_parameters(PARAMS / f"sim_{robot}.yaml",
                                                             "sim_bridge"))
    try:
        start = time.perf_counter()
        recording = play_trial(simulator, loop)
        wall = time.perf_counter() - start
    finally:
        simulator.close()
    assert recording.outcome == "complete", recording.abort_reason
    bag_seconds = [float("nan")]
    if directory is not None:
        bag_seconds = []
        for attempt in ("first", "second"):  # the first of a process pays one-time imports
            start = time.perf_counter()
            write_bag(pathlib.Path(directory) / attempt, recording, settings.storage,
                      compression=settings.compression)
            bag_seconds.append(time.perf_counter() - start)
    return {"samples": recording.n_recorded,
            "simulated_s": recording.n_recorded * settings.sample_period,
            "loop_wall_s": wall, "bag_write_s": bag_seconds[-1],
            "first_bag_write_s": bag_seconds[0]}


def in_process(robot, executor_kind, signals, directory, port="topics", joint_states_rate=None):
    """``port``: the controller's hardware.port; ``joint_states_rate``: the simulator's
    joint_states.publish_rate (direct port only)."""
    with claim_domain_id() as domain:
        context = rclpy.context.Context()
        rclpy.init(context=context, domain_id=domain)
        nodes = []
        try:
            sim_parameters = file_parameters(PARAMS / f"sim_{robot}.yaml", "sim_bridge")
            if joint_states_rate is not None:
                sim_parameters["joint_states.publish_rate"] = float(joint_states_rate)
            sim = SimulatorNode(context=context, parameter_overrides=[
                Parameter(k, value=v) for k, v in sim_parameters.items()])
            nodes.append(sim)
            overrides = file_parameters(PARAMS / f"controller_{robot}.yaml", "ilc_controller")
            overrides.update({"trial.directory": str(directory), "trial.count": 1,
                              "trial.start_delay": 0.5, "learner.timeout": 0.2,
                              "learner.fallback": "zero", "trial.publish_signals": signals,
                              "hardware.port": port})
            controller = ControllerNode(
                context=context, hardware=sim.direct_port,
                parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
            nodes.append(controller)
            executor = (EventsExecutor if executor_kind == "events"
                        else SingleThreadedExecutor)(context=context)
            for node in nodes:
                executor.add_node(node)
            deadline = time.monotonic() + 300
            while not controller.finished and time.monotonic() < deadline:
                # main thread: the EventsExecutor works only like this
                executor.spin_once(timeout_sec=0.05)
            executor.shutdown()
            assert controller.finished and controller.finished[-1].outcome == 0, (
                "trial did not complete")
            return dict(controller.last_timing)
        finally:
            for node in nodes:
                if isinstance(node, SimulatorNode):
                    node.close()
                node.destroy_node()
            context.try_shutdown()


TUNED = {"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS"}


def two_processes(robot, executor_kind, signals, directory, tuned=False):
    """tuned: Fast DDS synchronous publication, /clock every 10 ms, the controller busy-waiting."""
    def executable(package, name):
        return str(pathlib.Path(get_package_prefix(package)) / "lib" / package / name)

    with claim_domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   PYTHONUNBUFFERED="1", **(TUNED if tuned else {}))
        sim_extra = ["-p", "clock_publish_period:=0.01"] if tuned else []
        controller_extra = ["-p", "busy_wait:=true"] if tuned else []
        sim = subprocess.Popen([executable("sim_bridge", "simulator"), "--ros-args",
                                "--params-file", str(PARAMS / f"sim_{robot}.yaml"),
                                "-p", f"executor:={executor_kind}", *sim_extra],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        controller = subprocess.Popen(
            [executable("ilc_controller", "controller"), "--ros-args", "--params-file",
             str(PARAMS / f"controller_{robot}.yaml"), "-p", f"executor:={executor_kind}",
             "-p", f"trial.directory:={directory}", "-p", "trial.count:=1",
             "-p", "trial.start_delay:=2.0",
             "-p", "learner.timeout:=0.2", "-p", "learner.fallback:=zero",
             "-p", f"trial.publish_signals:={str(signals).lower()}",
             *controller_extra],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines = []
        try:
            deadline = time.monotonic() + 300
            for line in controller.stdout:
                lines.append(line)
                match = TIMING.search(line)
                if match or time.monotonic() > deadline:
                    break
        finally:
            for process in (controller, sim):
                process.send_signal(signal.SIGINT)
            for process in (controller, sim):
                try:
                    process.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    process.kill()
        if not match:
            raise RuntimeError("the controller reported no finished trial:\n"
                               + "".join(lines[-20:]))
        simulated, wall, bag = (float(value) for value in match.groups())
        return {"samples": None, "simulated_s": simulated, "loop_wall_s": wall, "bag_write_s": bag}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=ROBOTS)
    parser.add_argument("--setups", nargs="+", default=list(DEFAULT_SETUPS), choices=SETUPS,
                        help="2-process-tuned: Fast DDS synchronous publication, /clock every "
                             "10 ms, a busy-waiting controller (slower on two shared cores)")
    parser.add_argument("--executors", nargs="+", default=["single", "events"],
                        choices=["single", "events"])
    parser.add_argument("--signals", nargs="+", default=["on", "off"], choices=["on", "off"],
                        help="trial.publish_signals variants")
    parser.add_argument("--joint-states-rates", nargs="+", type=float, default=[100.0],
                        metavar="HZ", help="in-process-direct: the simulator's "
                        "joint_states.publish_rate variants (0: every step)")
    options = parser.parse_args()
    print(f"{'robot':27s} {'set-up':24s} {'executor':8s} {'signals':7s} {'steps':>6s} "
          f"{'simulated':>10s} {'loop wall':>10s} "
          f"{'x real time':>11s} {'steps/s':>8s} {'bag':>7s} {'x direct':>8s} "
          f"{'bag x direct':>12s}")
    with tempfile.TemporaryDirectory() as scratch:
        for robot in options.robots:
            runs = []
            if "direct" in options.setups:
                runs.append(("direct", "-", "-",
                             lambda: direct(robot, pathlib.Path(scratch) / f"{robot}_direct")))

            def tuned(*args):
                return two_processes(*args, tuned=True)

            def direct_port(robot, executor_kind, signals, directory, rate):
                return in_process(robot, executor_kind, signals, directory, "direct", rate)

            for rate in options.joint_states_rates if "in-process-direct" in options.setups \
                    else ():
                for executor_kind in options.executors:
                    for signals in options.signals:
                        directory = (pathlib.Path(scratch)
                                     / f"{robot}_direct_port_{rate:g}_{executor_kind}_{signals}")
                        runs.append((f"in-process-direct {rate:g}Hz", executor_kind, signals,
                                     lambda e=executor_kind, s=signals == "on", d=directory,
                                     r=rate: direct_port(robot, e, s, d, r)))
            for setup, function in (("in-process", in_process), ("2-process", two_processes),
                                    ("2-process-tuned", tuned)):
                if setup not in options.setups:
                    continue
                for executor_kind in options.executors:
                    for signals in options.signals:
                        directory = (pathlib.Path(scratch)
                                     / f"{robot}_{setup}_{executor_kind}_{signals}")
                        runs.append((setup, executor_kind, signals,
                                     lambda f=function, e=executor_kind, s=signals == "on",
                                     d=directory: f(robot, e, s, d)))
            ceiling = None  # the no-ROS direct trial's loop wall time
            for setup, executor_kind, signals, run in runs:
                try:
                    timing = run()
                except Exception as error:  # one failed row must not hide the others
                    print(f"{robot:27s} {setup:24s} {executor_kind:8s} {signals:7s} "
                          f"failed: {error}")
                    continue
                if setup == "direct":
                    ceiling = timing["loop_wall_s"]
                ratio = "-" if ceiling is None else f"{timing['loop_wall_s'] / ceiling:.2f}"

                period = {"deluca_1989": 4e-4, "kuka_iiwa": 1e-2}.get(robot, 2.5e-3)
                steps = round(timing["simulated_s"] / period)
                bag = ("-" if timing["bag_write_s"] != timing["bag_write_s"]
                       else f"{timing['bag_write_s']:.2f}s")
                bag_ratio = ("-" if ceiling is None or bag == "-"
                             else f"{timing['bag_write_s'] / ceiling:.3f}")
                print(f"{robot:27s} {setup:24s} {executor_kind:8s} {signals:7s} {steps:6d} "
                      f"{timing['simulated_s']:9.3f}s {timing['loop_wall_s']:9.3f}s "
                      f"{timing['simulated_s'] / timing['loop_wall_s']:10.2f}x "
                      f"{steps / timing['loop_wall_s']:8.0f} {bag:>7s} {ratio:>8s} "
                      f"{bag_ratio:>12s}", flush=True)
                if "first_bag_write_s" in timing and bag != "-":
                    print(f"{'':27s} (the process's first bag took "
                          f"{timing['first_bag_write_s']:.2f} s, "
                          f"{timing['first_bag_write_s'] / ceiling:.3f} x direct: rosbags' type "
                          "store imported once)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
