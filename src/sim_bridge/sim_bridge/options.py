"""What an ``ArmSimulator`` is built from, and what it returns each step."""

from __future__ import annotations

import dataclasses
from typing import Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from ilc_formats.trial_noise import NoiseSpec

from .disturbances import Disturbances
from .perturbation import Perturbation

Vector3 = Tuple[float, float, float]
JointValues = Union[Mapping[str, float], Sequence[float]]


@dataclasses.dataclass(frozen=True)
class SimulatorOptions:
    """Everything an ``ArmSimulator`` is built from. None means the robot's default."""

    robot: str = "oh_1988"                       # registry name or a URDF path
    control_period: Optional[float] = None       # s
    substeps: Optional[int] = None               # physics steps per control period
    gravity: Vector3 = (0.0, 0.0, -9.81)         # m/s^2, world frame (the arms move in x-z)
    base_position: Vector3 = (0.0, 0.0, 0.0)
    base_orientation: Tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # x y z w
    fixed_base: bool = True
    initial_positions: Optional[JointValues] = None
    effort_limits: Optional[JointValues] = None  # N m per actuated joint; None = URDF effort
    command_timeout: float = 0.05                # s of simulation time; inf disables
    gravity_compensation_fraction: Optional[float] = None
    disturbances: Disturbances = Disturbances()
    # true J and D differ from the robot's nominal ones
    perturbation: Perturbation = Perturbation()
    urdf_search_dirs: Tuple[str, ...] = ()
    # noise.*: a new realisation every trial, the engine's (trial_noise_source.py); the n-th
    # reset starts trial first_trial + n - 1
    noise: NoiseSpec = NoiseSpec()
    first_trial: int = 1


@dataclasses.dataclass(frozen=True)
class JointStateSample:
    """One sample of the arm, in ``names`` order (the simulator's ``joint_names``).

    ``efforts`` are what really acted: for actuated joints the motor torque u
    after the timeout and the effort limit; for the link joints of an elastic
    arm the spring torque k (theta - q) transmitted to the link.
    """

    time: float
    names: Tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray
    saturated: Tuple[str, ...] = ()
    timed_out: Tuple[str, ...] = ()

    def value(self, field: str, name: str) -> float:
        return float(getattr(self, field)[self.names.index(name)])


@dataclasses.dataclass(frozen=True)
class InterfaceOptions:
    """How the node is commanded and how it publishes joint_states (``command.*``,
    ``joint_states.*``; ``parameters.interface_options``)."""

    command_interface: str = "effort_commands"   # command_interface.CommandInterface
    command_controller: str = "effort_controller"
    command_joints: Tuple[str, ...] = ()         # the forward controller's joints, its data order
    state_order: Tuple[str, ...] = ()            # joint_states' joint order
    publish_velocity: bool = True                # false: joint_states' velocity left empty
