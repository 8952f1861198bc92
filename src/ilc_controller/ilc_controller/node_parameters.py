"""The controller node's parameters, as one table (``ilc_formats.parameter_table``). No rclpy.

The keys are those of params/controller_<robot>.yaml, and the ones shared with the scenario
files (joints, sample_period, controller.*, reference.*, plant.a / plant.stiffness of the
elastic arm's model term) mean the same thing there, so a scenario file and a controller file can
be given together (--params-file twice). ``settings.py`` turns the checked values into the
settings, the feedback law and the reference.

Nothing of a robot or a paper is a default here: a controller started without its joints, its
control period, its reference or its gains stops and names what is missing (the papers' values
live in params/controller_*.yaml). Every entry always holds a concrete value, so
``ros2 param get`` answers for each and a ``ros2 param dump`` fed back with ``--params-file``
starts the same node:

* FROM_NODE entries are shown with the value in force once the node has built its law and
  reference: ``actuated_joints``, ``controller.fed_back_joints`` and ``command.joints``
  resolved, ``controller.kp`` / ``kd`` in N m/rad (computed from kp_amp x torque_constant
  when those are given), the absolute ``trial.directory``, and the ``reference.*`` numbers the
  reference type uses (their defaults resolved);
* ``.inf`` means "no limit" (``controller.effort_limit``, ``watchdog.max_position_error``), 0.0
  is the placeholder of kp_amp, kd_amp, torque_constant when kp/kd are given.

The table is :data:`PARAMETERS`, the entries of every configuration, plus the entries of the
configured one (:func:`configuration_table`): the parameters of the model term that
``controller.gravity_compensation`` names (``ilc_core.models.terms``) and the keys of
``reference.type`` (``ilc_core.scenario.reference_spec``). A node declares the first, reads its
configuration, then declares the second, so it holds no parameter its configuration does not
use; a key of another configuration is warned about by name (:func:`ignored_message`).

Settable at run time (``ros2 param set``, checked, applied at the next trial start, a bad value
refused with the reason): the gains ``controller.kp`` / ``controller.kd``,
``controller.effort_limit`` and ``watchdog.max_position_error``, which one tunes between trials,
and the identification trial's ``excitation.*`` (``ros2 param set /ilc_controller excitation.kind
multisine`` excites the next trial).
The rest is read-only: the joint set, the sample period and the reference fix the size and the
meaning of every memory and bag, and the topics, services and timers are made once.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any, Iterable, Mapping, Tuple

from ilc_core.models.terms import MODEL_TERMS, NO_MODEL, model_term
from ilc_core.scenario.reference_spec import (COMMON_PARAMETERS, REFERENCES, ReferenceType,
                                              reference_type)
from ilc_core.trial import INJECTIONS
from ilc_core.trial_bag.writer import COMPRESSIONS
from ilc_formats.parameter_files import ParameterError
from ilc_formats.parameter_table import (FROM_NODE, REQUIRED, ParameterSpec, ParameterTable,
                                         ParameterType)
from ilc_ros.node_main import executor_parameters

from .between_trials import BETWEEN_TRIALS_MODES
from .command_output import COMMAND_INTERFACES, DEFAULT_CONTROLLER
from .feedback_law import CONTROLLER_TYPES, LAWS


class ResetMode(enum.StrEnum):
    """``reset.mode``: compares equal to its value ("service" == ResetMode.SERVICE)."""

    SERVICE = "service"
    MOVE = "move"
    NONE = "none"


class LearnerFallback(enum.StrEnum):
    """``learner.fallback``: what a trial does when the learner is silent."""

    WAIT = "wait"
    HOLD = "hold"
    ZERO = "zero"


NODE_NAME = "ilc_controller"
RESET_MODES = tuple(mode.value for mode in ResetMode)
STORAGES = ("mcap", "sqlite3")
LEARNER_FALLBACKS = tuple(mode.value for mode in LearnerFallback)
DEFAULT_TRIAL_DIRECTORY = "ilc_trials"
# Settable at run time, applied at the next trial start.
EXCITATION_KINDS = ("none", "multisine")
RUNTIME_SETTABLE = ("controller.kp", "controller.kd", "controller.effort_limit",
                    "watchdog.max_position_error", "excitation.kind", "excitation.trials",
                    "excitation.amplitude", "excitation.band_hz", "excitation.period",
                    "excitation.seed", "excitation.ramp")

_T = ParameterType
P = ParameterSpec


def _per_joint(name: str, description: str, default=FROM_NODE, **constraints) -> ParameterSpec:
    return P(name, default, f"{description} (one value for all joints, or one per joint)",
             type=_T.NUMBER_OR_LIST, **constraints)


PARAMETERS = ParameterTable(NODE_NAME, [
    P("joints", REQUIRED, "tracked joints, the learning's joint space (elastic arm: the links)",
      type=_T.STRING_ARRAY),
    P("actuated_joints", FROM_NODE,
      "joints the commands go to, pairwise with joints (= joints unless given)",
      type=_T.STRING_ARRAY),
    P("sample_period", REQUIRED,
      "s, the control period = the reference's and the memory's sample period",
      type=_T.DOUBLE, minimum=1e-6, maximum=10.0),
    P("controller.type", "joint_pd",
      " | ".join(f"{law.name}: {law.description}" for law in LAWS.values()),
      choices=CONTROLLER_TYPES),
    _per_joint("controller.kp", "N m/rad in force; given, or kp_amp x torque_constant",
               minimum=0.0, read_only=False),
    _per_joint("controller.kd", "N m s/rad in force; given, or kd_amp x torque_constant",
               minimum=0.0, read_only=False),
    _per_joint("controller.kp_amp", "A/rad, used with torque_constant when controller.kp/kd are "
               "not given (0.0: unused)", default=0.0, minimum=0.0),
    _per_joint("controller.kd_amp", "A s/rad, used with torque_constant (0.0: unused)",
               default=0.0, minimum=0.0),
    _per_joint("controller.torque_constant", "N m/A (0.0: unused)", default=0.0, minimum=0.0),
    _per_joint("controller.effort_limit", "N m the total command is clipped to", default=math.inf,
               minimum=0.0, unbounded=True, read_only=False),
    P("controller.injection", "effort", "where the memory enters: effort (u = u' + v) | "
      "position_reference (the loop tracks q_d + mu)", choices=INJECTIONS),
    # No choices: any term registered in ilc_core.models.terms (or reference_spec) by the time the
    # node reads its configuration is one (configuration_table names the registered ones).
    P("controller.gravity_compensation", NO_MODEL,
      "the model term the law compensates with (ilc_core.models.terms): none | " + " | ".join(
          f"{term.name} ({term.description}: {', '.join(term.keys)})"
          for term in MODEL_TERMS.values())),
    P("controller.fed_back_joints", FROM_NODE, "measured joints the PD feeds back, pairwise "
      "(motor_pd: the motors; = actuated_joints unless given)", type=_T.STRING_ARRAY),
    P("reference.type", REQUIRED,
      "the reference of every trial (ilc_core.scenario.reference_spec): " + " | ".join(
          f"{kind.name} ({kind.description})" for kind in REFERENCES.values()), type=_T.STRING),
    # scale and offset, every reference type's: shown per joint
    *(dataclasses.replace(spec, default=FROM_NODE) for spec in COMMON_PARAMETERS),
    P("trial.count", 0,
      "trials to run one after the other from start-up (0: wait for ~/run_trial)", minimum=0),
    P("trial.first_index", 1, "index of the first trial (1-based, as the learner counts)",
      minimum=1),
    P("trial.start_delay", 1.0, "s of wall time before the first automatic trial (discovery)",
      minimum=0.0),
    P("trial.directory", FROM_NODE, f"where the trial bags go, one directory per trial (default "
      f"{DEFAULT_TRIAL_DIRECTORY}; a relative path is resolved against the working directory at "
      "start-up and shown absolute)", type=_T.STRING),
    P("trial.storage", "mcap", "bag storage", choices=STORAGES),
    P("trial.compression", "none", "none | zstd: the bag's data file compressed as rosbag2's file "
      "compression does (<name>.mcap.zstd, about 5x smaller; rosbag2, rosbags and the learner "
      "read it)", choices=COMPRESSIONS),
    P("command.interface", "effort_commands", "effort_commands: sensor_msgs/JointState (name + "
      "effort of the actuated joints) on effort_commands, stamped with the joint state it "
      "answers | forward_command_controller: std_msgs/Float64MultiArray on "
      "<command.controller>/commands, one effort per joint of command.joints in that order "
      "(ros2_control's effort_controllers/JointGroupEffortController; no stamp: a command "
      "answers the latest state)", choices=COMMAND_INTERFACES),
    P("command.controller", DEFAULT_CONTROLLER, "forward_command_controller: the ros2_control "
      "controller's name; commands go to <command.controller>/commands (relative: it follows "
      "the namespace)"),
    P("command.joints", FROM_NODE, "forward_command_controller: that controller's joints "
      "parameter, the order of its data; each actuated joint once (= actuated_joints unless "
      "given)", type=_T.STRING_ARRAY),
    P("trial.publish_signals", True, "publish reference, feedback_effort, applied_feedforward and "
      "tracking_error live every step (for ros2 bag record, plots); the bag has them either way"),
    P("hardware.port", FROM_NODE, "topics: joint_states in, commands out over DDS (any robot) | "
      "direct: the simulator composed in this process (ilc_bringup sim_and_controller) driven "
      "by the controller's own loop, read state, command, step, with no message in between, "
      "as a controller manager drives its hardware; refused in a controller alone (default: "
      "direct when composed with the simulator, else topics)", type=_T.STRING),
    P("trial.signals_publish_rate", FROM_NODE, "Hz of trial time of the live per-step signals "
      "(trial.publish_signals), 0: every sample; default every sample over hardware.port "
      "topics, 100 over direct, where four messages a step would cost that loop about half a "
      "no-ROS trial's time at 2.5 kHz (the trial's bag has every sample either way)",
      type=_T.DOUBLE, minimum=0.0),
    P("reset.mode", "service", "service: call reset.service | move: a quintic repositioning move "
      "with the PD (a real robot) | none", choices=RESET_MODES),
    P("reset.service", "sim_bridge/reset", "ilc_msgs/srv/ResetJoints service"),
    P("reset.timeout", 5.0, "s of wall time for the reset service", minimum=1e-3),
    P("reset.move_duration", 2.0, "s of the repositioning move (move mode)", minimum=1e-3),
    P("reset.settle_time", 0.5, "s held at the start after the move (move mode)", minimum=0.0),
    P("learner.service", "ilc_learner/get_next_memory", "ilc_msgs/srv/GetNextMemory service "
      "asked before each trial"),
    P("learner.timeout", 10.0, "s of wall time the learner has to answer (long enough to read a "
      "9 s trial's bag); the request is sent again while it is silent", minimum=0.0),
    P("learner.fallback", "wait", "when the learner does not answer within learner.timeout: wait "
      "(abort the trial with the reason, so that a learning run never silently drops what was "
      "learned) | hold (replay the last memory played) | zero (zero feedforward). An answer "
      "without a memory (nothing learned yet) plays zeros",
      choices=LEARNER_FALLBACKS),
    P("between_trials.mode", "hold", "what is commanded between trials (from a trial's end, while "
      "its bag is written and the learner learns, to the next trial's reset), one command per "
      "joint state: hold (the default: the PD with its modelled gravity, no feedforward, within "
      "controller.effort_limit, holds the reference's last sample, or where an aborted trial "
      "stopped; a torque-controlled arm left without commands falls or drifts once its driver's "
      "timeout drops the last effort) | zero (zero effort: an arm that holds itself, with brakes "
      "or springs) | none (nothing). Never before the first trial, nor after a watchdog abort "
      "(states lost, the error bound, a state not finite): the feedback cannot be trusted then, "
      "so one zero command and silence leave the arm to the robot's own safety",
      choices=BETWEEN_TRIALS_MODES),
    P("watchdog.state_timeout", 0.5,
      "s of wall time without joint_states during a trial before it is aborted", minimum=1e-3),
    _per_joint("watchdog.max_position_error", "rad: |q_d - q| above it aborts the trial",
               default=math.inf, minimum=0.0, unbounded=True, read_only=False),
    # The identification trial (excitation_settings.py): the scenario files' excitation.* keys.
    P("excitation.kind", "none", "none | multisine: a seeded random-phase multisine of low crest "
      "factor added to the memory on the trials of excitation.trials (recorded in the bag as "
      "ilc.excitation)", choices=EXCITATION_KINDS, read_only=False),
    P("excitation.trials", FROM_NODE, "trial indices that carry the excitation while "
      "excitation.kind is multisine; [0] (the default, shown when none are given): every trial",
      type=_T.INTEGER_ARRAY, minimum=0, read_only=False),
    _per_joint("excitation.amplitude", "peak in the memory's unit (N m for effort, rad for "
               "position_reference injection); 0.0: the safe default, 2 % of "
               "controller.effort_limit (over controller.kp for position_reference)",
               default=0.0, minimum=0.0, read_only=False),
    P("excitation.band_hz", [0.5, 20.0], "[low, high] Hz of the multisine's lines (at most the "
      "Nyquist frequency)", minimum=0.0, read_only=False),
    P("excitation.period", 2.0,
      "s, a whole number of control periods: the lines lie every 1 / period Hz",
      minimum=1e-6, read_only=False),
    P("excitation.seed", 1, "seed of the random phases (joint j uses seed + j)", minimum=0,
      read_only=False),
    P("excitation.ramp", 0.25, "s of raised-cosine fade in and out at the trial's ends",
      minimum=0.0, read_only=False),
    *executor_parameters(),
])


# ------------------------------------------------------------------ the configured entries
def _reference_entry(spec: ParameterSpec, kind: ReferenceType) -> ParameterSpec:
    """A reference type's key as the node declares it: a number is shown with its default resolved
    (one per joint for a per-joint one), so it is FROM_NODE; a text keeps its default."""
    described = f"{spec.description} ({kind.name})"
    if spec.type in (_T.DOUBLE, _T.NUMBER_OR_LIST):
        return dataclasses.replace(spec, default=FROM_NODE, description=described)
    return dataclasses.replace(spec, description=described)


def configuration_table(values: Mapping[str, Any], source: str = "parameters") -> ParameterTable:
    """The entries of the configuration ``values`` (:data:`PARAMETERS`' checked values) names: the
    model term of ``controller.gravity_compensation`` and the keys of ``reference.type``."""
    specs = []
    model = values.get("controller.gravity_compensation", NO_MODEL)
    if model != NO_MODEL:
        if model not in MODEL_TERMS:
            raise ParameterError(
                f"{source}: parameter 'controller.gravity_compensation' is {model!r}; expected "
                f"one of {[NO_MODEL, *MODEL_TERMS]}"
            )
        specs.extend(model_term(model, source).parameters)
    kind = reference_type(values["reference.type"], source)
    specs.extend(_reference_entry(spec, kind) for spec in kind.parameters)
    return ParameterTable(NODE_NAME, specs)


def configuration_tables() -> Tuple[ParameterTable, ...]:
    """One table per model term and reference type with entries, for ``controller --help``."""
    models = [
        ParameterTable(
            f"{NODE_NAME} with controller.gravity_compensation {term.name}", term.parameters
        )
        for term in MODEL_TERMS.values()
    ]
    references = [
        ParameterTable(
            f"{NODE_NAME} with reference.type {kind.name}",
            [_reference_entry(spec, kind) for spec in kind.parameters],
        )
        for kind in REFERENCES.values()
        if kind.parameters
    ]
    return (*models, *references)


def _owners(name: str) -> list:
    """The configurations ("controller.gravity_compensation X", "reference.type Y") with the
    entry ``name``."""
    owners = [
        f"controller.gravity_compensation {term.name}"
        for term in MODEL_TERMS.values()
        if name in term.keys
    ]
    return owners + [
        f"reference.type {kind.name}" for kind in REFERENCES.values() if name in kind.keys
    ]


def ignored_message(names: Iterable[str], values: Mapping[str, Any]) -> str:
    """The warning for parameters given but not declared: those of another configuration, named
    with the configuration that would use them, and the ones no configuration has (typos,
    another node's keys)."""
    unused, unknown = [], []
    for name in sorted(names):
        owners = _owners(name)
        (unused if owners else unknown).append(
            f"{name} (of {' or '.join(owners)})" if owners else name
        )
    parts = []
    if unused:
        parts.append(
            f"ignoring parameter(s) this configuration does not use (controller.type "
            f"{values.get('controller.type')}, controller.gravity_compensation "
            f"{values.get('controller.gravity_compensation', NO_MODEL)}, reference.type "
            f"{values.get('reference.type')}): {', '.join(unused)}"
        )
    if unknown:
        parts.append(f"ignoring parameter(s) that are not {NODE_NAME}'s: {unknown}")
    return "; ".join(parts)
