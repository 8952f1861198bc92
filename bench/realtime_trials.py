"""The separate layout in real time, its parts (bench_realtime.py runs them): the robots at their
rates, the simulator and controller processes, the benchmark's own node (the simulator's
/diagnostics, trial_finished, ~/run_trial), one trial's late and missed samples read from the
simulator's counters and checked against the trial's bag."""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import re
import sys
import time
from typing import Dict, List, Optional, Tuple

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from ilc_msgs.msg import TrialFinished
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Trigger

from ilc_bringup.processes import Children, ProcessSpec
from ilc_formats.joint_state_cdr import read_stamp
from ilc_formats.parameter_files import load_parameter_file
from ilc_ros.qos import ANNOUNCE_QOS
from ilc_ros.ros_domain import claim_domain_id

ROOT = pathlib.Path(__file__).resolve().parents[1]
PARAMS = ROOT / "params"
DIAGNOSTICS_SETTLE_SEC = 0.5  # after trial_finished: the last commands have landed


@dataclasses.dataclass(frozen=True)
class Case:
    """A robot at its rate: the parameter files and what is changed in them."""

    name: str
    robot: str
    sim_overrides: Dict[str, object]
    controller_overrides: Dict[str, object]

    def sim_parameters(self) -> Dict[str, object]:
        values = load_parameter_file(PARAMS / f"sim_{self.robot}.yaml", "sim_bridge")
        values.update(self.sim_overrides)
        return values

    def controller_parameters(self) -> Dict[str, object]:
        values = load_parameter_file(PARAMS / f"controller_{self.robot}.yaml", "ilc_controller")
        values.update(self.controller_overrides)
        return values

    @property
    def period(self) -> float:
        return float(self.sim_parameters()["control_period"])


CASES = {case.name: case for case in (
    Case("deluca_1989", "deluca_1989", {}, {}),
    Case("kuka_iiwa", "kuka_iiwa", {"control_period": 0.001, "substeps": 1},
         {"sample_period": 0.001}),
    # the files' own 100 Hz: slack enough on a loaded machine (test/test_realtime_separate.py)
    Case("kuka_iiwa_100hz", "kuka_iiwa", {}, {}),
)}
DEFAULT_CASES = ("deluca_1989", "kuka_iiwa")
SIMULATOR_ALONE_SEC = 3.0  # the simulator stepping before the controller starts


@dataclasses.dataclass
class TrialResult:
    robot: str
    executor: str
    signals: bool
    trial: int
    outcome: str                # complete | aborted: <reason>
    samples: int                # the bag's
    on_time: int
    late: int
    missed: int
    epoch: Dict[str, int]       # the simulator's epoch_* values
    overruns: int
    missed_ticks: int
    resets: int                 # ~/reset calls the simulator served for this trial (1 expected)
    bag_answers_every_state: bool  # each recorded state answered once, in order, in the bag
    simulated_s: float          # the trial's simulated time and the wall time of its loop, as
    loop_wall_s: float          # the controller logs them (nan if not found)

    @property
    def consistent(self) -> bool:
        return (self.on_time + self.late + self.missed == self.samples
                and self.epoch.get("samples") == self.samples and self.bag_answers_every_state)


def ros_arguments(params_file: pathlib.Path, overrides: Dict[str, object]) -> List[str]:
    arguments = ["--params-file", str(params_file)]
    for name, value in overrides.items():
        text = str(value).lower() if isinstance(value, bool) else (
            repr(value) if isinstance(value, float) else str(value))
        arguments += ["-p", f"{name}:={text}"]
    return arguments


@dataclasses.dataclass(frozen=True)
class ProfiledSpec(ProcessSpec):
    """A process run under cProfile, its statistics written to ``profile`` at exit."""

    profile: str = ""

    def command(self) -> List[str]:
        return [sys.executable, "-m", "cProfile", "-o", self.profile, *super().command()]


class Observer:
    """The benchmark's node: the simulator's /diagnostics, trial_finished, ~/run_trial."""

    def __init__(self, context):
        self.node = Node("bench_realtime", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.stepping: Optional[Dict[str, str]] = None
        self.stepping_at = 0.0
        self.finished: List[TrialFinished] = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.node.create_subscription(TrialFinished, "trial_finished", self.finished.append,
                                      ANNOUNCE_QOS)
        self.run_trial = self.node.create_client(Trigger, "ilc_controller/run_trial")

    def _on_diagnostics(self, message: DiagnosticArray) -> None:
        for status in message.status:
            if status.name.endswith(": stepping"):
                self.stepping = {value.key: value.value for value in status.values}
                self.stepping_at = time.monotonic()

    def wait(self, predicate, timeout: float, what: str, children: Children) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            children.check()
            if time.monotonic() > deadline:
                raise RuntimeError(f"timed out after {timeout:g} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.02)

    def request_trial(self, trial: int, children: Children) -> None:
        """~/run_trial, asked again when unanswered (a response can be lost right after
        discovery; an earlier request may then have started the trial already)."""
        for _ in range(3):
            future = self.run_trial.call_async(Trigger.Request())
            try:
                self.wait(future.done, 5.0, "~/run_trial", children)
            except RuntimeError:
                continue
            answer = future.result()
            if answer.success or answer.message.startswith(f"trial {trial} is"):
                return
            raise RuntimeError(f"~/run_trial refused trial {trial}: {answer.message}")
        raise RuntimeError("~/run_trial never answered")

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def bag_stamps(bag_path: str) -> Dict[str, List[tuple]]:
    """The header stamps of the bag's joint_states and effort_commands, in the bag's order."""
    from mcap.reader import make_reader
    stamps: Dict[str, List[tuple]] = {"/joint_states": [], "/effort_commands": []}
    files = sorted(pathlib.Path(bag_path).glob("*.mcap"))
    if not files:
        raise RuntimeError(f"no MCAP file in the trial bag {bag_path}")
    with open(files[0], "rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages(topics=list(stamps)):
            stamps[channel.topic].append(read_stamp(message.data))
    return stamps


def value(values: Optional[Dict[str, str]], key: str) -> int:
    return int(values[key]) if values and key in values else 0


@dataclasses.dataclass(frozen=True)
class SimulatorAlone:
    """The realtime simulator before the controller starts (nobody commanding), from its
    /diagnostics over SIMULATOR_ALONE_SEC."""

    robot: str
    executor: str
    steps_per_second: float
    real_time_factor: float
    overruns_per_second: float
    callback_us_per_step: float


def simulator_alone(case: Case, executor: str, observer: Observer,
                    children: Children) -> SimulatorAlone:
    observer.wait(lambda: observer.stepping is not None, 60, "the simulator's /diagnostics",
                  children)
    first, first_at = observer.stepping, observer.stepping_at
    observer.wait(lambda: observer.stepping_at > first_at + SIMULATOR_ALONE_SEC, 30,
                  "the simulator's /diagnostics", children)
    last, wall = observer.stepping, observer.stepping_at - first_at
    steps = value(last, "steps") - value(first, "steps")
    return SimulatorAlone(case.name, executor, steps / wall, steps / wall * case.period,
                          (value(last, "overruns") - value(first, "overruns")) / wall,
                          float(last.get("callback_us_per_step", "nan")))


def run_trials(case: Case, executor: str, trials: int, signals: bool, work: pathlib.Path,
               profile: str = "") -> Tuple[SimulatorAlone, List[TrialResult]]:
    """One simulator and one controller process; the simulator alone first, then ``trials``
    trials asked one by one."""
    sim_overrides = {"stepping_mode": "realtime", "executor": executor, **case.sim_overrides}
    directory = work / f"{case.name}_{executor}_{'signals' if signals else 'quiet'}"
    controller_overrides = {
        **case.controller_overrides, "executor": executor, "trial.count": 0,
        "trial.directory": str(directory / "trials"), "learner.timeout": 0.2,
        "learner.fallback": "zero", "between_trials.mode": "none",
        "trial.publish_signals": signals}
    controller_spec = (ProfiledSpec if profile else ProcessSpec)(
        "controller", "ilc_controller", "controller",
        ros_arguments(PARAMS / f"controller_{case.robot}.yaml", controller_overrides),
        **({"profile": profile} if profile else {}))
    results = []
    with claim_domain_id() as domain:
        environment = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                           ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        context = rclpy.context.Context()
        rclpy.init(context=context, domain_id=domain)
        observer = Observer(context)
        try:
            with Children(directory / "logs", environment) as children:
                children.start(ProcessSpec("simulator", "sim_bridge", "simulator", ros_arguments(
                    PARAMS / f"sim_{case.robot}.yaml", sim_overrides)))
                alone = simulator_alone(case, executor, observer, children)
                children.start(controller_spec)
                observer.wait(lambda: observer.run_trial.service_is_ready()
                              and observer.stepping is not None, 60,
                              "the controller's ~/run_trial and the simulator's /diagnostics",
                              children)
                for trial in range(1, trials + 1):
                    results.append(one_trial(case, executor, signals, trial, observer, children))
                codes = children.stop_all()
            bad = {name: code for name, code in codes.items() if code != 0}
            if bad:
                raise RuntimeError(f"processes exited with {bad}; logs in {directory / 'logs'}")
        finally:
            observer.close()
            context.try_shutdown()
    return alone, results


def loop_timing(children: Children, trial: int) -> Tuple[float, float]:
    """(simulated s, wall s) of ``trial``'s loop from the controller's log line."""
    text = children.logs["controller"].read_text(errors="replace")
    found = re.findall(rf"trial {trial} (?:complete|aborted)[^\n]*?([0-9.]+) s simulated in "
                       r"([0-9.]+) s wall", text)
    return (float(found[-1][0]), float(found[-1][1])) if found else (math.nan, math.nan)


def one_trial(case: Case, executor: str, signals: bool, trial: int, observer: Observer,
              children: Children) -> TrialResult:
    before = observer.stepping
    count = len(observer.finished)
    observer.request_trial(trial, children)
    observer.wait(lambda: len(observer.finished) > count, 600, f"trial {trial} to finish",
                  children)
    finished = observer.finished[-1]
    settled = time.monotonic() + DIAGNOSTICS_SETTLE_SEC
    observer.wait(lambda: observer.stepping_at > settled, 10, "the simulator's /diagnostics",
                  children)
    after = observer.stepping
    epoch = {key[len("epoch_"):]: int(text) for key, text in after.items()
             if key.startswith("epoch_")}
    complete = finished.outcome == TrialFinished.OUTCOME_COMPLETE
    stamps = bag_stamps(finished.bag_path)
    samples = len(stamps["/joint_states"])
    on_time, late = epoch.get("on_time", 0), epoch.get("late", 0)
    simulated, wall = loop_timing(children, trial)
    return TrialResult(
        robot=case.name, executor=executor, signals=signals, trial=trial,
        outcome="complete" if complete else f"aborted: {finished.abort_reason}",
        samples=samples, on_time=on_time, late=late, missed=samples - on_time - late,
        epoch=epoch, overruns=value(after, "overruns") - value(before, "overruns"),
        missed_ticks=value(after, "missed_ticks") - value(before, "missed_ticks"),
        resets=value(after, "resets") - value(before, "resets"),
        # the controller answered each recorded state once, in order
        bag_answers_every_state=stamps["/joint_states"] == stamps["/effort_commands"],
        simulated_s=simulated, loop_wall_s=wall)
