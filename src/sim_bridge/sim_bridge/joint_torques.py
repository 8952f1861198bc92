"""The joint torques of one physics step: what PyBullet must apply for the arm to move as modelled.

Steps 2 and 3 of physics.py's docstring: the motor torque plus intrinsic viscous damping, the
springs of elastic transmissions, spring gravity compensation, external torque and friction;
then, where the arm has armature or damping, the implicit solve that turns their sum into the
torque PyBullet's explicit step must be given.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .arm_description import ArmDescription
from .disturbances import ExternalTorqueProfile, FrictionModel
from .dynamics import JointSpaceDynamics


class JointTorques:
    """The torque on each joint for one physics step, internal order, published coordinates.

    Stateless: the torque depends only on the joint state, the motor torque and the time given.
    """

    def __init__(self, arm: ArmDescription, dynamics: JointSpaceDynamics,
                 external: Optional[ExternalTorqueProfile], friction: Optional[FrictionModel]):
        self.dynamics = dynamics
        self._arm = arm
        self._joints = arm.joints
        self._external = external
        self._friction = friction
        self._stick_slip = (friction if friction is not None and friction.stick_slip
                            and friction.has_dry_friction else None)
        # Without armature, damping and friction PyBullet's own step is already the model.
        self._implicit = bool(np.any(arm.armature > 0) or np.any(arm.damping > 0)
                              or friction is not None)

    def __call__(self, positions: np.ndarray, velocities: np.ndarray, motor_torque: np.ndarray,
                 time: float) -> np.ndarray:
        """The torque to apply over the physics step that starts at ``time`` (a new array)."""
        arm, joints = self._arm, self._joints
        torque = motor_torque - arm.damping * velocities
        if joints.stiffness.size:
            spring = joints.stiffness * (positions[joints.elastic_motors]
                                         - positions[joints.elastic_links])
            torque[joints.elastic_links] += spring
            torque[joints.elastic_motors] -= spring
        if arm.gravity_compensation_fraction:
            torque += arm.gravity_compensation_fraction * self.dynamics.bias_torque(
                positions, np.zeros_like(positions))
        if self._external is not None:
            torque += joints.internal(self._external(time))
        slope = arm.damping
        if self._friction is not None:
            friction, friction_slope = self._friction.torque_and_slope(
                joints.published(velocities))
            torque += joints.internal(friction)
            slope = slope + joints.internal(friction_slope)
        if self._implicit:
            torque = self.dynamics.implicit_torque(positions, velocities, torque, arm.armature,
                                                   slope, arm.timing.physics_time_step,
                                                   self._stick_slip, joints.order)
        return torque
