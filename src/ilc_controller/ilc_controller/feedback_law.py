"""The feedback loop the learning plugs into, and where the learned signal enters it.

The papers keep the feedback loop as it is and add the learned signal in parallel:

* effort injection (De Luca, Paesano, Ulivi 1989 Fig. 1; Oh, Bien, Suh 1988): the memory v_k is
  added to the feedback effort, u = sat(u' + v_k);
* position-reference injection (De Luca & Ulivi 1992 Fig. 1, mu_k; Kavli 1992's offset): the
  memory shifts the position reference the loop tracks, u = sat(u'(q_d + mu_k)).

The feedback laws are registered by ``controller.type`` (:data:`LAWS`), each saying what it needs
of a model term (``ilc_core.models.terms``): the joint PD of eq. (14) of the 1989 paper, with an
optional gravity g(q), or the motor-side PD of eqs. (2)/(15) of the elastic-joint paper, which
feeds back motor variables only and needs the link gravity and the joint stiffness. The robot's
model is not the law's: the node names a registered model term. No rclpy here: the node calls
:meth:`FeedbackLaw.compute` once per sample.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Callable, Dict, Optional, Sequence

import numpy as np

from ilc_core.control import JointPD, MotorPD
from ilc_core.trial import (INJECTION_EFFORT, INJECTION_POSITION_REFERENCE, INJECTIONS,
                            ILCInputError)


class ControllerType(enum.StrEnum):
    """``controller.type``: compares equal to its value ("joint_pd" == ControllerType.JOINT_PD)."""

    JOINT_PD = "joint_pd"
    MOTOR_PD = "motor_pd"


@dataclasses.dataclass(frozen=True)
class LawSpec:
    """A registered feedback law: what it is and what it needs of the model term."""

    name: ControllerType
    description: str
    needs_stiffness: bool  # the model must give the joint stiffness K_E (an elastic-joint arm)


LAWS: Dict[str, LawSpec] = {law.name.value: law for law in (
    LawSpec(ControllerType.JOINT_PD,
            "eq. (14) of De Luca et al. 1989: the joint PD, plus the model's g(q) "
            "when controller.gravity_compensation names one",
            needs_stiffness=False),
    LawSpec(ControllerType.MOTOR_PD,
            "eq. (2)/(15) of De Luca & Ulivi 1992: the motor-side PD, feeding back the "
            "motors (fed_back_joints) only, with the model's link gravity and joint stiffness",
            needs_stiffness=True),
)}
CONTROLLER_TYPES = tuple(LAWS)


class FeedbackLaw:
    """u' and the total command for one sample, with the memory at the chosen injection point.

    ``tracked`` are the joints whose positions follow the reference (the links of an elastic
    arm); ``fed_back`` the measured joints the PD feeds back (the same joints for ``joint_pd``,
    the motors for ``motor_pd``); ``actuated`` the joints the command goes to, pairwise.
    ``gravity`` (q -> g(q)) and ``stiffness`` (K_E) come from the configured model term.
    """

    def __init__(self, controller_type: str, tracked: Sequence[str], actuated: Sequence[str],
                 fed_back: Sequence[str], kp, kd, injection: str = INJECTION_EFFORT,
                 effort_limit=None, gravity: Optional[Callable] = None, stiffness=None):
        if controller_type not in LAWS:
            raise ILCInputError(f"controller.type must be one of {CONTROLLER_TYPES}, "
                                f"got {controller_type!r}")
        if injection not in INJECTIONS:
            raise ILCInputError(f"controller.injection must be one of {INJECTIONS}, "
                                f"got {injection!r}")
        self.tracked, self.actuated = tuple(tracked), tuple(actuated)
        self.fed_back = tuple(fed_back)
        n = len(self.tracked)
        for label, names in (("actuated joints", self.actuated),
                             ("fed-back joints", self.fed_back)):
            if len(names) != n:
                raise ILCInputError(f"{label} {list(names)} must pair one-to-one with the joints "
                                    f"{list(self.tracked)}")
        self.controller_type, self.injection = ControllerType(controller_type), injection
        self.effort_limit = (None if effort_limit is None else
                             np.broadcast_to(np.asarray(effort_limit, dtype=float), (n,)).copy())
        if LAWS[controller_type].needs_stiffness:
            if gravity is None or stiffness is None:
                raise ILCInputError(f"{controller_type} needs the link gravity e1(q) and the "
                                    "joint stiffness K_E")
            self._pd = MotorPD(kp, kd, stiffness, gravity, effort_limit=None,
                               joint_names=self.tracked)
            self._step = self._motor_pd
        else:
            # JointPD clips u' + v itself (JointPD.command); gravity g(q) is part of u'.
            self._pd = JointPD(kp, kd, gravity=gravity, effort_limit=self.effort_limit,
                               joint_names=self.tracked)
            self._step = self._joint_pd
        if self._pd.n_joints != n:
            raise ILCInputError(f"controller gains have {self._pd.n_joints} values for {n} joints")
        self._shifted = np.empty(n)
        self.saturated = np.zeros(n, dtype=bool)

    @property
    def n_joints(self) -> int:
        return len(self.tracked)

    def compute(self, reference_position, reference_velocity, position, velocity,
                fed_back_position, fed_back_velocity, feedforward, feedback_out,
                command_out) -> None:
        """Fill ``feedback_out`` with u' and ``command_out`` with the command actually sent."""
        target = reference_position
        if self.injection == INJECTION_POSITION_REFERENCE:
            target = np.add(reference_position, feedforward, out=self._shifted)
        self._step(target, reference_velocity, position, velocity, fed_back_position,
                   fed_back_velocity, feedforward, feedback_out, command_out)

    def _joint_pd(self, target, reference_velocity, position, velocity, fed_back_position,
                  fed_back_velocity, feedforward, feedback_out, command_out) -> None:
        self._pd.feedback(target, reference_velocity, position, velocity, out=feedback_out)
        self._pd.command(feedback_out, feedforward if self.injection == INJECTION_EFFORT else None,
                         out=command_out)
        self.saturated = self._pd.saturated

    def _motor_pd(self, target, reference_velocity, position, velocity, fed_back_position,
                  fed_back_velocity, feedforward, feedback_out, command_out) -> None:
        self._pd.feedback(target, fed_back_position, fed_back_velocity, out=feedback_out)
        command_out[...] = feedback_out
        if self.injection == INJECTION_EFFORT:
            command_out += feedforward
        if self.effort_limit is not None:
            np.greater(np.abs(command_out), self.effort_limit, out=self.saturated)
            np.clip(command_out, -self.effort_limit, self.effort_limit, out=command_out)
