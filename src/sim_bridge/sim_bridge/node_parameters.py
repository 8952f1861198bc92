"""The simulator node's parameters, as one table (``ilc_formats.parameter_table``).

The keys are those of params/sim_<robot>.yaml, so ``--ros-args --params-file
params/sim_oh_1988.yaml`` configures the node; ``parameters.simulator_from_parameters`` turns
the values into the physics core's options. What depends on the robot (its joints, control
period, effort limits, start pose) is FROM_NODE: left out of a file it is the robot's own, and
the node declares the value in force once the robot is loaded, so ``ros2 param dump`` shows
every value and a dump fed back starts the same simulator. Everything that shapes the
simulator is read-only: the PyBullet world is built once at start-up.
"""

from __future__ import annotations

from ilc_formats.parameter_table import FROM_NODE, ParameterSpec, ParameterTable, ParameterType
from ilc_formats.trial_noise import NoiseSpec
from ilc_ros.node_main import executor_parameters

from .command_interface import COMMAND_INTERFACES, DEFAULT_CONTROLLER
from .disturbances import FRICTION_MODELS, JointFriction, MeasurementNoise, Quantisation, per_joint
from .parameters import STEPPING_MODES
from .perturbation import DAMPING_SCALE, INERTIA_SCALE

NODE_NAME = "sim_bridge"
# Kept as the default so that `ros2 run sim_bridge simulator` shows something at once; said so
# in --help and in the start-up log.
DEFAULT_ROBOT = "deluca_1989"

_T = ParameterType
P = ParameterSpec


def _per_joint(name: str, description: str, minimum=None) -> ParameterSpec:
    return P(name, 0.0, f"{description} (one value for all joints, or one per joint)",
             type=_T.NUMBER_OR_LIST, minimum=minimum)


SIMULATOR_PARAMETERS = ParameterTable(NODE_NAME, [
    P("robot", DEFAULT_ROBOT,
      "registry name (deluca_1989, oh_1988, deluca_ulivi_1992_elastic, kuka_iiwa) or a "
      f"path to a .urdf file; default {DEFAULT_ROBOT}, the 1989 geared arm"),
    P("joint_names", FROM_NODE, "published joint order; checked against the robot",
      type=_T.STRING_ARRAY),
    P("actuated_joint_names", FROM_NODE,
      "joints that take effort commands; checked against the robot", type=_T.STRING_ARRAY),
    P("control_period", FROM_NODE, "s, one step() (the robot's own unless given)", type=_T.DOUBLE,
      minimum=1e-6, maximum=1.0),
    P("substeps", FROM_NODE, "physics steps per control period (the robot's own unless given)",
      type=_T.INTEGER, minimum=1, maximum=1000),
    P("gravity", [0.0, 0.0, -9.81], "m/s^2, world frame"),
    P("base_position", [0.0, 0.0, 0.0], "m"),
    P("base_orientation", [0.0, 0.0, 0.0, 1.0], "quaternion x y z w"),
    P("fixed_base", True, "must be true: only fixed-base arms are supported"),
    P("initial_positions", FROM_NODE,
      "rad, joint_names order (elastic arm: the 2 link angles, or all 4); the "
      "robot's own unless given", type=_T.DOUBLE_ARRAY),
    P("effort_limits", FROM_NODE, "N m per actuated joint (the URDF's effort unless given)",
      type=_T.DOUBLE_ARRAY, minimum=0.0),
    P("command_timeout", 0.05, "s of simulation time after which an effort command drops to 0 N m "
      "(<= 0: never)"),
    P("gravity_compensation_fraction", FROM_NODE,
      "share of gravity carried by springs (the robot's own unless given)", type=_T.DOUBLE,
      minimum=0.0, maximum=1.0),
    P("disturbances.measurement_noise.enabled", MeasurementNoise.enabled,
      "Gaussian noise on published positions and velocities, re-seeded with the same seed at "
      "every reset: the same noise in every trial, a repeating error the learner learns (noise.* "
      "for noise that differs from trial to trial)"),
    _per_joint("disturbances.measurement_noise.position_std", "rad", minimum=0.0),
    _per_joint("disturbances.measurement_noise.velocity_std", "rad/s", minimum=0.0),
    P("disturbances.measurement_noise.seed", MeasurementNoise.seed,
      "noise seed, re-used at every reset (the noise repeats)", minimum=0),
    P("disturbances.quantisation.enabled", Quantisation.enabled,
      "resolver/tachometer quantisation in bits (with clipping at velocity_full_scale); "
      "noise.position_resolution and noise.velocity_resolution give the steps instead, as the "
      "engine's scenarios do"),
    P("disturbances.quantisation.position_bits", Quantisation.position_bits,
      "counts per revolution = 2^bits", minimum=1, maximum=62),
    P("disturbances.quantisation.velocity_bits", Quantisation.velocity_bits,
      "counts per velocity_full_scale = 2^bits", minimum=1, maximum=62),
    P("disturbances.quantisation.velocity_full_scale", Quantisation.velocity_full_scale,
      "rad/s (<= 0: no clipping)"),
    P("disturbances.external_torque.enabled", False,
      "offset + amplitude sin(2 pi frequency t + phase)"),
    _per_joint("disturbances.external_torque.offset", "N m"),
    _per_joint("disturbances.external_torque.amplitude", "N m"),
    _per_joint("disturbances.external_torque.frequency", "Hz"),
    _per_joint("disturbances.external_torque.phase", "rad"),
    P("disturbances.friction.enabled", JointFriction.enabled,
      "joint friction on top of the robot's damping"),
    P("disturbances.friction.model", JointFriction.model, "friction model",
      choices=FRICTION_MODELS),
    _per_joint("disturbances.friction.viscous", "N m s/rad", minimum=0.0),
    _per_joint("disturbances.friction.coulomb", "N m", minimum=0.0),
    P("disturbances.friction.static", FROM_NODE,
      "N m per joint, >= coulomb (= coulomb unless given)", type=_T.NUMBER_OR_LIST, minimum=0.0),
    P("disturbances.friction.smoothing_velocity", JointFriction.smoothing_velocity,
      "rad/s, tanh width"),
    P("disturbances.friction.stribeck_velocity", JointFriction.stribeck_velocity,
      "rad/s, Stribeck decay"),
    P("disturbances.friction.stick_velocity", JointFriction.stick_velocity,
      "rad/s, sticking threshold"),
    # The true arm differs from the nominal one (what the design tools are told); 1.0 = nominal.
    P(INERTIA_SCALE, 1.0,
      "> 0, factor on each joint's true inertia J_i about its axis (robots that state J_i: "
      "deluca_1989), one for all joints or one per joint (joint_names order)",
      type=_T.NUMBER_OR_LIST),
    P(DAMPING_SCALE, 1.0,
      "> 0, factor on each joint's true viscous damping D_i, one for all joints or one per "
      "joint (joint_names order)", type=_T.NUMBER_OR_LIST),
    # noise.*: the non-repeating part, the keys and the realisation of the engine's scenarios
    # (ilc_formats.trial_noise, trial_noise_source.py); every part 0 = off
    P("noise.seed", NoiseSpec.seed, "trial k's noise is drawn from numpy default_rng([seed, k]): "
      "a new realisation every trial (k counts the resets, from trial.first_index), reproducible",
      minimum=0),
    _per_joint("noise.position_std", "rad, white noise on the measured position, a new draw "
               "every sample and every trial", minimum=0.0),
    _per_joint("noise.velocity_std", "rad/s, white noise on the measured velocity", minimum=0.0),
    P("noise.position_resolution", NoiseSpec.position_resolution, "rad, quantisation step of the "
      "measured position, after the noise (0: off; 2 pi / 2^16 for a 16-bit resolver)",
      minimum=0.0),
    P("noise.velocity_resolution", NoiseSpec.velocity_resolution, "rad/s, quantisation step of "
      "the measured velocity, after the noise (0: off; 1 / 2^11 for the 1989 tachometer)",
      minimum=0.0),
    _per_joint("noise.disturbance_std", "N m, std of a band-limited random torque added to the "
               "effort, evaluated at every physics step's time since the reset, a new "
               "realisation every trial", minimum=0.0),
    P("noise.disturbance_band_hz", list(NoiseSpec.disturbance_band_hz),
      "Hz [low, high], the disturbance's flat band", type=_T.DOUBLE_ARRAY, minimum=0.0),
    _per_joint("noise.start_std", "rad, std of a random start-pose error added to the reset's "
               "target, a new one every trial", minimum=0.0),
    P("trial.first_index", 1, "the trial index the first reset starts (the controller's "
      "trial.first_index; ilc run sets it): the n-th reset starts trial first_index + n - 1, "
      "whose noise.* realisation it draws", minimum=1),
])

# How the simulator is driven and published, not what it simulates.
NODE_SETTINGS = ParameterTable(NODE_NAME, [
    P("stepping_mode", "lockstep",
      "lockstep: one step per effort command message | realtime: one step per "
      "wall-clock tick", choices=STEPPING_MODES),
    P("realtime_factor", 1.0, "realtime mode: simulated seconds per wall-clock second",
      minimum=0.01, maximum=100.0),
    *executor_parameters(),
    P("clock_publish_period", 0.0, "s of simulation time between /clock messages (0: every step)",
      minimum=0.0, maximum=10.0, read_only=False),
    P("restart_clock_on_reset", True,
      "true: ~/reset sets simulation time (joint_states stamps, /clock) back to "
      "0; false: published time keeps running across resets (never jumps back)"),
    P("overrun_warning_period", 1.0,
      "s of wall time between throttled overrun warnings (realtime mode)",
      minimum=0.0, maximum=3600.0),
    # The interfaces of an arm that runs ros2_control (docs/ros2_control.md).
    P("command.interface", "effort_commands", "effort_commands: sensor_msgs/JointState name + "
      "effort on effort_commands, stamped | forward_command_controller: std_msgs/"
      "Float64MultiArray on <command.controller>/commands, one effort per joint of "
      "command.joints in that order, unstamped (a ros2_control effort_controllers/"
      "JointGroupEffortController's); in lockstep every message steps once | "
      "joint_trajectory_controller: trajectory_msgs/JointTrajectory on <command.controller>/"
      "joint_trajectory for command.joints, followed by the arm's own position servo (servo.*); "
      "realtime stepping only", choices=COMMAND_INTERFACES),
    P("command.controller", DEFAULT_CONTROLLER, "the ros2_control controller's name: its topic "
      "is <command.controller>/commands (relative: it follows the namespace)"),
    P("command.joints", FROM_NODE, "the forward controller's joints parameter: the order of its "
      "data; actuated joints, each once (= actuated_joint_names unless given)",
      type=_T.STRING_ARRAY),
    P("joint_states.order", FROM_NODE, "joint order of joint_states, as a joint_state_broadcaster "
      "names them (every joint once; = joint_names unless given)", type=_T.STRING_ARRAY),
    P("joint_states.publish_velocity", True, "false: joint_states' velocity array is left empty, "
      "as a joint_state_broadcaster of joints without a velocity state interface publishes it"),
    P("joint_states.publish_rate", 100.0, "Hz of simulation time of joint_states (and /clock) "
      "while a controller in this process drives the simulator directly (ilc_bringup "
      "sim_and_controller, hardware.port direct), 0: every step, as a joint_state_broadcaster "
      "at its controller manager's rate, which costs that loop a quarter more time at 2.5 kHz "
      "(the trial's bag has every sample either way; observers, rviz and ros2 bag record "
      "rarely need more than 100 Hz). Over the topics joint_states is the lockstep protocol: "
      "every step", minimum=0.0),
    # command.interface joint_trajectory_controller: the arm's own position servo
    # (position_servo.py), a PD per joint of command.joints from the sampled setpoint.
    _per_joint("servo.kp", "N m/rad, the position servo's stiffness (needed, > 0, with "
               "command.interface joint_trajectory_controller)", minimum=0.0),
    _per_joint("servo.kd", "N m s/rad, the position servo's damping on the velocity error",
               minimum=0.0),
    P("servo.fed_back_joints", FROM_NODE, "the measured joint the servo feeds back for each joint "
      "of command.joints, pairwise (an elastic arm: the motors; = command.joints unless given)",
      type=_T.STRING_ARRAY),
])

PARAMETERS = SIMULATOR_PARAMETERS + NODE_SETTINGS
SIMULATOR_KEYS = frozenset(SIMULATOR_PARAMETERS.names)


def values_in_force(simulator) -> dict:
    """The FROM_NODE values of a built simulator, for ``show_values_in_force``."""
    friction = simulator.options.disturbances.friction
    static = per_joint(friction.static if friction.static is not None else friction.coulomb,
                       simulator.joint_names, "disturbances.friction.static")
    return {
        "joint_names": list(simulator.joint_names),
        "actuated_joint_names": list(simulator.actuated_joint_names),
        "control_period": float(simulator.time_step),
        "substeps": int(simulator.substeps),
        "initial_positions": [float(simulator.initial_positions[name])
                              for name in simulator.link_joint_names],
        "effort_limits": [float(simulator.effort_limits[name])
                          for name in simulator.actuated_joint_names],
        "gravity_compensation_fraction": float(simulator.gravity_compensation_fraction),
        "disturbances.friction.static": static.tolist(),
    }
