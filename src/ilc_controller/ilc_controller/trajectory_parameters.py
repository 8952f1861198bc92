"""The trajectory trial runner's parameters (node ``ilc_trajectory_trials``), as one table
(``ilc_formats.parameter_table``), and the settings built from them. No rclpy.

The keys shared with the scenario files and the controller's (joints, sample_period, reference.*,
trial.*, reset.service, learner.*, watchdog.state_timeout) mean the same thing there, so the
scenario's reference is what the runner plays. What is its own: ``trajectory.*`` (the external
joint_trajectory_controller, the points it is sent, the start's lead) and the reset modes of a
position-controlled arm (``reset.mode`` service | trajectory | none). The memory is always a
position-reference offset mu (``controller.injection`` position_reference): the arm's own servo
closes the loop, and only its reference can be learned on.

The table is :data:`PARAMETERS` plus the entries of the configured ``reference.type``
(:func:`configuration_table`), as the controller declares them.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import pathlib
from typing import Any, Mapping, Tuple

from ilc_core import trajectories
from ilc_core.scenario.reference_spec import (COMMON_PARAMETERS, REFERENCES, build_reference,
                                              reference_type)
from ilc_core.trial import INJECTION_POSITION_REFERENCE, ILCInputError
from ilc_core.trial_bag.writer import COMPRESSIONS
from ilc_formats.parameter_files import ParameterError, Parameters
from ilc_formats.parameter_table import REQUIRED, ParameterSpec, ParameterTable, ParameterType
from ilc_ros.node_main import executor_parameters

from .node_parameters import DEFAULT_TRIAL_DIRECTORY, LEARNER_FALLBACKS, STORAGES, LearnerFallback
from .trajectory_points import samples_per_point

NODE_NAME = "ilc_trajectory_trials"
INJECTION = INJECTION_POSITION_REFERENCE
# s, points every 10 ms: see trajectory_points.py (JTC's cubic between points, 5 Hz within 1e-4)
DEFAULT_POINT_PERIOD = 0.01


class TrajectoryResetMode(enum.StrEnum):
    """``reset.mode``: compares equal to its value."""

    SERVICE = "service"        # sim_bridge's ~/reset (ilc_msgs/srv/ResetJoints)
    TRAJECTORY = "trajectory"  # a move sent to the JTC, then held until settled
    NONE = "none"


RESET_MODES = tuple(mode.value for mode in TrajectoryResetMode)
P = ParameterSpec
_T = ParameterType

PARAMETERS = ParameterTable(NODE_NAME, [
    P("joints", REQUIRED, "tracked joints: the learning's joint space and the JTC's joints "
      "(elastic arm: the links)", type=_T.STRING_ARRAY),
    P("sample_period", REQUIRED, "s, the reference's and the memory's sample period (the grid "
      "the recorded joint_states are resampled onto)", type=_T.DOUBLE, minimum=1e-6,
      maximum=10.0),
    P("reference.type", REQUIRED, "the reference of every trial "
      "(ilc_core.scenario.reference_spec): " + " | ".join(REFERENCES), type=_T.STRING),
    *COMMON_PARAMETERS,
    P("trajectory.controller", "joint_trajectory_controller", "the joint_trajectory_controller's "
      "name: the trajectory goes to <this>/joint_trajectory (relative: it follows the node's "
      "namespace)"),
    P("trajectory.point_period", DEFAULT_POINT_PERIOD, "s between two trajectory points, a whole "
      "number of sample periods (10 ms: JTC's cubic interpolation between points is within 1e-4 "
      "of the spline of q_d + mu below 5 Hz, and a 1.5 s trial is 151 points)", minimum=1e-6),
    P("trajectory.start_lead", 0.5, "s of robot time between the last joint_states stamp and the "
      "trajectory's header.stamp: the trial starts at an exact time on the robot's clock (the "
      "message must reach the JTC before it; a realtime factor > 1 shortens it in wall time)",
      minimum=0.0),
    P("trajectory.settle_time", 0.5, "s from the trajectory's start to its first point, the "
      "trial's sample 0 = q_d(0) + mu(0): JTC moves the setpoint there from where it holds the "
      "arm, and the arm settles under the learned offset before the trial (a servo without a "
      "gravity model sags while it holds; the sag at the trial's start is no error mu can take "
      "out once the trial runs). 0: the first point at the start", minimum=0.0),
    P("trial.count", 0, "trials to run one after the other from start-up (0: wait for "
      "~/run_trial)", minimum=0),
    P("trial.first_index", 1, "index of the first trial (1-based, as the learner counts)",
      minimum=1),
    P("trial.start_delay", 1.0, "s of wall time before the first automatic trial (discovery)",
      minimum=0.0),
    P("trial.directory", DEFAULT_TRIAL_DIRECTORY, "where the trial bags go (a relative path is "
      "resolved against the working directory at start-up)"),
    P("trial.storage", "mcap", "bag storage", choices=STORAGES),
    P("trial.compression", "none", "none | zstd (rosbag2's file compression)",
      choices=COMPRESSIONS),
    P("reset.mode", "service", "service: call reset.service (the simulator) | trajectory: a move "
      "to the reference's start sent to the JTC, then wait until settled (a real arm) | none",
      choices=RESET_MODES),
    P("reset.service", "sim_bridge/reset", "ilc_msgs/srv/ResetJoints service (reset.mode "
      "service)"),
    P("reset.timeout", 5.0, "s of wall time for the reset service; s of robot time beyond "
      "move_duration + settle_time for the move to settle (reset.mode trajectory)",
      minimum=1e-3),
    P("reset.move_duration", 2.0, "s of the repositioning move (reset.mode trajectory)",
      minimum=1e-3),
    P("reset.settle_time", 0.5, "s of robot time the arm must stay within reset.tolerance of the "
      "start (reset.mode trajectory)", minimum=0.0),
    P("reset.tolerance", 0.002, "rad, the settled arm's largest distance from the start",
      minimum=0.0),
    P("learner.service", "ilc_learner/get_next_memory", "ilc_msgs/srv/GetNextMemory service "
      "asked before each trial"),
    P("learner.timeout", 10.0, "s of wall time the learner has to answer", minimum=0.0),
    P("learner.fallback", "wait", "when the learner does not answer: wait (abort the trial) | "
      "hold (replay the last memory played) | zero (no offset)", choices=LEARNER_FALLBACKS),
    P("watchdog.state_timeout", 0.5, "s of wall time without joint_states while the trial is "
      "under way (the reset's move, the wait for the start, the trial) before it is aborted",
      minimum=1e-3),
    *executor_parameters(),
])


def configuration_table(values: Mapping[str, Any], source: str = "parameters") -> ParameterTable:
    """The entries of ``values``' reference.type (its own keys and defaults)."""
    kind = reference_type(values["reference.type"], source)
    return ParameterTable(NODE_NAME, kind.parameters)


def configuration_tables() -> Tuple[ParameterTable, ...]:
    """One table per reference type with entries, for ``trajectory_trials --help``."""
    return tuple(ParameterTable(f"{NODE_NAME} with reference.type {kind.name}", kind.parameters)
                 for kind in REFERENCES.values() if kind.parameters)


@dataclasses.dataclass(frozen=True)
class TrajectorySettings:
    joints: Tuple[str, ...]
    sample_period: float
    controller: str                      # the JTC's name (topic prefix)
    point_period: float
    start_lead: float
    settle_before: float                 # trajectory.settle_time
    trial_count: int
    first_index: int
    start_delay: float
    directory: str                       # absolute
    storage: str
    compression: str
    reset_mode: TrajectoryResetMode
    reset_service: str
    reset_timeout: float
    move_duration: float
    settle_time: float
    reset_tolerance: float
    learner_service: str
    learner_timeout: float
    learner_fallback: LearnerFallback
    state_timeout: float
    injection: str = INJECTION

    @property
    def trajectory_topic(self) -> str:
        return f"{self.controller}/joint_trajectory"


@dataclasses.dataclass(frozen=True)
class TrajectoryRunnerConfig:
    settings: TrajectorySettings
    reference: trajectories.Reference
    values: Mapping[str, Any]


def checked_values(given: Mapping[str, Any], source: str = "parameters") -> dict:
    values = PARAMETERS.values(given, source)
    values.update(configuration_table(values, source).values(given, source))
    return values


def build_runner_config(given: Mapping[str, Any], source: str = "parameters",
                        checked: bool = False) -> TrajectoryRunnerConfig:
    """Settings and reference from the parameters ``given`` (flat dotted names; checked against
    the table unless ``checked``); ParameterError naming what does not fit."""
    values = dict(given) if checked else checked_values(given, source)
    p = Parameters(values, source)
    joints = tuple(p.strings("joints"))
    if not joints or len(set(joints)) != len(joints):
        raise ParameterError(f"{source}: parameter 'joints' must be distinct joint names, got "
                             f"{list(joints)}")
    period = p.number("sample_period", strictly_positive=True)
    point_period = p.number("trajectory.point_period", strictly_positive=True)
    try:
        samples_per_point(point_period, period)
        reference = build_reference(p.section("reference"), joints, period)
    except ParameterError:
        raise
    except ILCInputError as error:
        raise ParameterError(f"{source}: {error}") from None
    if not math.isclose(reference.sample_period, period, rel_tol=1e-12):
        raise ParameterError(f"{source}: reference sampled at {reference.sample_period} s, "
                             f"sample_period {period} s")
    controller = p.string("trajectory.controller").strip("/")
    if not controller:
        raise ParameterError(f"{source}: parameter 'trajectory.controller' is empty")
    directory = pathlib.Path(p.string("trial.directory") or DEFAULT_TRIAL_DIRECTORY)
    settings = TrajectorySettings(
        joints=joints, sample_period=period, controller=controller, point_period=point_period,
        start_lead=p.number("trajectory.start_lead", minimum=0.0),
        settle_before=p.number("trajectory.settle_time", minimum=0.0),
        trial_count=p.integer("trial.count", minimum=0),
        first_index=p.integer("trial.first_index", minimum=1),
        start_delay=p.number("trial.start_delay", minimum=0.0),
        directory=str(directory.expanduser().resolve()), storage=p.string("trial.storage"),
        compression=p.string("trial.compression"),
        reset_mode=TrajectoryResetMode(p.string("reset.mode")),
        reset_service=p.string("reset.service"),
        reset_timeout=p.number("reset.timeout", strictly_positive=True),
        move_duration=p.number("reset.move_duration", strictly_positive=True),
        settle_time=p.number("reset.settle_time", minimum=0.0),
        reset_tolerance=p.number("reset.tolerance", minimum=0.0),
        learner_service=p.string("learner.service"),
        learner_timeout=p.number("learner.timeout", minimum=0.0),
        learner_fallback=LearnerFallback(p.string("learner.fallback")),
        state_timeout=p.number("watchdog.state_timeout", strictly_positive=True))
    return TrajectoryRunnerConfig(settings, reference, values)
