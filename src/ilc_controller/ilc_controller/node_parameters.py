"""The controller node's parameters, as one table (``ilc_formats.parameter_table``). No rclpy.

The keys are those of params/controller_<robot>.yaml, and the ones shared with the scenario
files (joints, sample_period, controller.*, reference.*, plant.a / plant.stiffness for the
elastic arm's gravity) mean the same thing there, so a scenario file and a controller file can
be given together (--params-file twice). ``settings.py`` turns the checked values into the
settings, the feedback law and the reference.

Nothing of a robot or a paper is a default here: a controller started without its joints, its
control period, its reference or its gains stops and names what is missing (the papers' values
live in params/controller_*.yaml). Every entry always holds a concrete value, so
``ros2 param get`` answers for each and a ``ros2 param dump`` fed back with ``--params-file``
starts the same node:

* FROM_NODE entries are shown with the value in force once the node has built its law and
  reference: ``actuated_joints`` and ``controller.fed_back_joints`` resolved, ``controller.kp``
  / ``kd`` in N m/rad (computed from kp_amp x torque_constant when those are given), the
  absolute ``trial.directory``, and the ``reference.*`` numbers the reference type uses (their
  defaults resolved) -- 0.0 for the ones it does not use;
* ``.inf`` means "no limit" (``controller.effort_limit``, ``watchdog.max_position_error``), 0.0
  is the placeholder of keys a configuration does not use (kp_amp, kd_amp, torque_constant when
  kp/kd are given; plant.* without motor_pd; the gravity model without two_link_1988).

Settable at run time (``ros2 param set``, checked, applied at the next trial start, a bad value
refused with the reason): the gains ``controller.kp`` / ``controller.kd``,
``controller.effort_limit`` and ``watchdog.max_position_error``, which one tunes between trials,
and the identification trial's ``excitation.*`` (``ros2 param set /ilc_controller excitation.kind
multisine`` excites the next trial).
The rest is read-only: the joint set, the sample period and the reference fix the size and the
meaning of every memory and bag, and the topics, services and timers are made once.
"""

from __future__ import annotations

import math

from ilc_core.trial import INJECTIONS
from ilc_core.trial_bag.writer import COMPRESSIONS
from ilc_formats.parameter_table import FROM_NODE, REQUIRED, ParameterSpec, ParameterTable, ParameterType
from ilc_ros.node_main import executor_parameters

from .between_trials import BETWEEN_TRIALS_MODES
from .feedback_law import CONTROLLER_TYPES

NODE_NAME = "ilc_controller"
RESET_MODES = ("service", "move", "none")
GRAVITY_MODELS = ("none", "two_link_1988")
STORAGES = ("mcap", "sqlite3")
LEARNER_FALLBACKS = ("wait", "hold", "zero")
REFERENCE_TYPES = ("deluca_1989_fig5", "back_and_forth_trapezoid", "quintic", "kavli_1992", "oh_1988_eq28",
                   "oh_1988_eq20", "csv", "bag")
DEFAULT_TRIAL_DIRECTORY = "ilc_trials"
# Settable at run time, applied at the next trial start.
EXCITATION_KINDS = ("none", "multisine")
RUNTIME_SETTABLE = ("controller.kp", "controller.kd", "controller.effort_limit", "watchdog.max_position_error",
                    "excitation.kind", "excitation.trials", "excitation.amplitude", "excitation.band_hz",
                    "excitation.period", "excitation.seed", "excitation.ramp")

_T = ParameterType
P = ParameterSpec


def _per_joint(name: str, description: str, default=FROM_NODE, **constraints) -> ParameterSpec:
    return P(name, default, f"{description} (one value for all joints, or one per joint)", type=_T.NUMBER_OR_LIST,
             **constraints)


def _reference_number(name: str, description: str) -> ParameterSpec:
    return P(f"reference.{name}", FROM_NODE, f"{description}; 0.0 when the reference type does not use it",
             type=_T.DOUBLE, minimum=0.0)


def _reference_per_joint(name: str, description: str) -> ParameterSpec:
    return _per_joint(f"reference.{name}", f"{description}; 0.0 when the reference type does not use it")


PARAMETERS = ParameterTable(NODE_NAME, [
    P("joints", REQUIRED, "tracked joints, the learning's joint space (elastic arm: the links)",
      type=_T.STRING_ARRAY),
    P("actuated_joints", FROM_NODE, "joints the commands go to, pairwise with joints (= joints unless given)",
      type=_T.STRING_ARRAY),
    P("sample_period", REQUIRED, "s, the control period = the reference's and the memory's sample period",
      type=_T.DOUBLE, minimum=1e-6, maximum=10.0),
    P("controller.type", "joint_pd", "joint_pd: eq. (14) of De Luca et al. 1989 | motor_pd: eq. (2)/(15) of De "
      "Luca & Ulivi 1992, feeding back the motors (fed_back_joints) only", choices=CONTROLLER_TYPES),
    _per_joint("controller.kp", "N m/rad in force; given, or kp_amp x torque_constant", minimum=0.0,
               read_only=False),
    _per_joint("controller.kd", "N m s/rad in force; given, or kd_amp x torque_constant", minimum=0.0,
               read_only=False),
    _per_joint("controller.kp_amp", "A/rad, used with torque_constant when controller.kp/kd are not given "
               "(0.0: unused)", default=0.0, minimum=0.0),
    _per_joint("controller.kd_amp", "A s/rad, used with torque_constant (0.0: unused)", default=0.0, minimum=0.0),
    _per_joint("controller.torque_constant", "N m/A (0.0: unused)", default=0.0, minimum=0.0),
    _per_joint("controller.effort_limit", "N m the total command is clipped to", default=math.inf,
               minimum=0.0, unbounded=True, read_only=False),
    P("controller.injection", "effort", "where the memory enters: effort (u = u' + v) | position_reference (the "
      "loop tracks q_d + mu)", choices=INJECTIONS),
    P("controller.gravity_compensation", "none", "joint_pd: none | two_link_1988 (G(q) of eq. (27) of Oh et al. "
      "1988 with controller.gravity_model.*)", choices=GRAVITY_MODELS),
    P("controller.gravity_model.mass1", 0.0, "kg (two_link_1988; 0.0: unused)", minimum=0.0),
    P("controller.gravity_model.mass2", 0.0, "kg (two_link_1988; 0.0: unused)", minimum=0.0),
    P("controller.gravity_model.length", 0.0, "m (two_link_1988; 0.0: unused)", minimum=0.0),
    P("controller.gravity_model.gravity", 9.81, "m/s^2 (two_link_1988)", minimum=0.0),
    P("controller.fed_back_joints", FROM_NODE, "measured joints the PD feeds back, pairwise (motor_pd: the motors; "
      "= actuated_joints unless given)", type=_T.STRING_ARRAY),
    P("plant.a", 0.0, "motor_pd: a1..a8 of (16) of De Luca & Ulivi 1992, the link gravity e1 uses a7, a8 "
      "(0.0: unused)", type=_T.NUMBER_OR_LIST),
    P("plant.stiffness", 0.0, "motor_pd: joint stiffness K_E per joint, N m/rad (0.0: unused)",
      type=_T.NUMBER_OR_LIST, minimum=0.0),
    P("plant.gravity_scale", 1.0, "motor_pd: scale of e1(q)", minimum=0.0),
    P("reference.type", REQUIRED, "deluca_1989_fig5 (joints 2-3 +-80 deg, 9 s) | back_and_forth_trapezoid | "
      "quintic | kavli_1992 | oh_1988_eq28 | oh_1988_eq20 | csv | bag (a trajectory_msgs/JointTrajectory in a "
      "rosbag2 bag)", type=_T.STRING, choices=REFERENCE_TYPES),
    P("reference.unit", "rad", "rad | deg, for start, travel, final, max_velocity, max_acceleration",
      choices=("rad", "deg")),
    _reference_per_joint("start", "unit (trapezoid, quintic)"),
    _reference_per_joint("travel", "unit (trapezoid)"),
    _reference_per_joint("max_velocity", "unit/s (trapezoid)"),
    _reference_per_joint("max_acceleration", "unit/s^2 (trapezoid)"),
    _reference_per_joint("final", "unit (quintic)"),
    _reference_number("dwell", "s between the strokes (trapezoid, default 0)"),
    _reference_number("final_hold", "s held at the end (trapezoid, kavli_1992; default 0)"),
    _reference_number("move_time", "s (quintic)"),
    _reference_number("duration", "s (quintic)"),
    _reference_number("delay", "s before the mirrored stroke (kavli_1992, default 0.5)"),
    _per_joint("reference.scale", "position = offset + scale x profile (kavli_1992 is in resolver units); "
               "default 1"),
    _per_joint("reference.offset", "rad, added after scale; default 0"),
    P("reference.path", "", "csv or bag file of the user's trajectory (\"\": unused)"),
    P("reference.topic", "", "bag: the JointTrajectory topic (\"\": the first one)"),
    P("trial.count", 0, "trials to run one after the other from start-up (0: wait for ~/run_trial)", minimum=0),
    P("trial.first_index", 1, "index of the first trial (1-based, as the learner counts)", minimum=1),
    P("trial.start_delay", 1.0, "s of wall time before the first automatic trial (discovery)", minimum=0.0),
    P("trial.directory", FROM_NODE, f"where the trial bags go, one directory per trial (default "
      f"{DEFAULT_TRIAL_DIRECTORY}; a relative path is resolved against the working directory at start-up and "
      "shown absolute)", type=_T.STRING),
    P("trial.storage", "mcap", "bag storage", choices=STORAGES),
    P("trial.compression", "none", "none | zstd: the bag's data file compressed as rosbag2's file compression does "
      "(<name>.mcap.zstd, about 5x smaller; rosbag2, rosbags and the learner read it)", choices=COMPRESSIONS),
    P("trial.publish_signals", True, "publish reference, feedback_effort, applied_feedforward and tracking_error "
      "live every step (for ros2 bag record, plots); the bag has them either way"),
    P("reset.mode", "service", "service: call reset.service | move: a quintic repositioning move with the PD (a "
      "real robot) | none", choices=RESET_MODES),
    P("reset.service", "sim_bridge/reset", "ilc_msgs/srv/ResetJoints service"),
    P("reset.timeout", 5.0, "s of wall time for the reset service", minimum=1e-3),
    P("reset.move_duration", 2.0, "s of the repositioning move (move mode)", minimum=1e-3),
    P("reset.settle_time", 0.5, "s held at the start after the move (move mode)", minimum=0.0),
    P("learner.service", "ilc_learner/get_next_memory", "ilc_msgs/srv/GetNextMemory service asked before each "
      "trial"),
    P("learner.timeout", 10.0, "s of wall time the learner has to answer (long enough to read a 9 s trial's bag); "
      "the request is sent again while it is silent", minimum=0.0),
    P("learner.fallback", "wait", "when the learner does not answer within learner.timeout: wait (abort the trial "
      "with the reason, so that a learning run never silently drops what was learned) | hold (replay the last "
      "memory played) | zero (zero feedforward). An answer without a memory (nothing learned yet) plays zeros",
      choices=LEARNER_FALLBACKS),
    P("between_trials.mode", "hold", "what is commanded between trials (from a trial's end, while its bag is "
      "written and the learner learns, to the next trial's reset), one command per joint state: hold (the "
      "default: the PD with its modelled gravity, no feedforward, within controller.effort_limit, holds the "
      "reference's last sample, or where an aborted trial stopped; a torque-controlled arm left without commands "
      "falls or drifts once its driver's timeout drops the last effort) | zero (zero effort: an arm that holds "
      "itself, with brakes or springs) | none (nothing). Never before the first trial, nor after a watchdog abort "
      "(states lost, the error bound, a state not finite): the feedback cannot be trusted then, so one zero "
      "command and silence leave the arm to the robot's own safety", choices=BETWEEN_TRIALS_MODES),
    P("watchdog.state_timeout", 0.5, "s of wall time without joint_states during a trial before it is aborted",
      minimum=1e-3),
    _per_joint("watchdog.max_position_error", "rad: |q_d - q| above it aborts the trial", default=math.inf,
               minimum=0.0, unbounded=True, read_only=False),
    # The identification trial (excitation_settings.py): the scenario files' excitation.* keys.
    P("excitation.kind", "none", "none | multisine: a seeded random-phase multisine of low crest factor added to "
      "the memory on the trials of excitation.trials (recorded in the bag as ilc.excitation)",
      choices=EXCITATION_KINDS, read_only=False),
    P("excitation.trials", FROM_NODE, "trial indices that carry the excitation while excitation.kind is multisine; "
      "[0] (the default, shown when none are given): every trial", type=_T.INTEGER_ARRAY, minimum=0,
      read_only=False),
    _per_joint("excitation.amplitude", "peak in the memory's unit (N m for effort, rad for position_reference "
               "injection); 0.0: the safe default, 2 % of controller.effort_limit (over controller.kp for "
               "position_reference)", default=0.0, minimum=0.0, read_only=False),
    P("excitation.band_hz", [0.5, 20.0], "[low, high] Hz of the multisine's lines (at most the Nyquist "
      "frequency)", minimum=0.0, read_only=False),
    P("excitation.period", 2.0, "s, a whole number of control periods: the lines lie every 1 / period Hz",
      minimum=1e-6, read_only=False),
    P("excitation.seed", 1, "seed of the random phases (joint j uses seed + j)", minimum=0, read_only=False),
    P("excitation.ramp", 0.25, "s of raised-cosine fade in and out at the trial's ends", minimum=0.0,
      read_only=False),
    *executor_parameters(),
])
