"""The founding papers' set-ups as ready-made scenarios (for `ilc simulate` and tests).

``scenario(name, **options)`` returns the plant in its feedback loop and the
paper's reference; ``simulate_trial(s.loop, s.reference, memory)`` runs it.

    deluca1989        geared arm, joints 2-3, joint PD, effort memory (400 us)
    kavli1992         TR4000 axis one AR(4) servo, reference-offset memory (10 ms)
    deluca_ulivi1992  elastic-joint arm, motor PD, link-reference memory (2.5 ms)
    oh1988_two_link   two-link arm, tau = tau^N (modeled Newton-Euler) + u_k (1 ms)
    oh1988_example1   linear periodic system (19), u_k only (1 ms)
"""

from __future__ import annotations

import dataclasses
from typing import Optional

from .models.arm_1989 import Arm1989, Arm1989Parameters
from .models.kavli_servo import KavliServo
from .models.ltv_1988 import LTV1988
from .models.two_link_1988 import MODELED_PARAMETERS, TRUE_PARAMETERS, TwoLinkArm1988
from .simulation import Arm1989Loop, ElasticArmLoop, KavliLoop, TorqueLoop
from .trajectories import (Reference, deluca_1989_reference, deluca_ulivi_1992_reference,
                           kavli_1992_reference, oh_1988_example1_reference,
                           oh_1988_two_link_reference)
from .trial import INJECTION_POSITION_REFERENCE, ILCInputError, Memory

__all__ = ["Scenario", "SCENARIO_NAMES", "scenario"]


@dataclasses.dataclass(frozen=True, eq=False)
class Scenario:
    name: str
    loop: object
    reference: Reference
    description: str

    def zero_memory(self) -> Memory:
        return Memory.zeros(self.reference.joint_names, self.reference.sample_period,
                            self.reference.n_samples, injection=self.loop.injection)


def _deluca1989(arm_parameters: Optional[Arm1989Parameters] = None,
                feedback_timing: str = "sampled", initial_jitter: float = 0.0) -> Scenario:
    arm = Arm1989(arm_parameters or Arm1989Parameters())
    return Scenario("deluca1989",
                    Arm1989Loop(arm, feedback_timing=feedback_timing,
                                initial_jitter=initial_jitter),
                    deluca_1989_reference(arm.parameters.sample_period),
                    "De Luca, Paesano, Ulivi 1989: geared arm, joints 2-3, PD + effort memory")


def _kavli1992(arm_position: str = "centred", program_period: Optional[float] = None,
               noise_std: float = 0.0) -> Scenario:
    servo = KavliServo(arm_position)
    return Scenario("kavli1992", KavliLoop(servo, program_period, noise_std),
                    kavli_1992_reference(),
                    f"Kavli 1992: TR4000 axis one, AR(4) '{arm_position}', reference offset")


def _deluca_ulivi1992(integrator: str = "rk2", substeps: int = 1,
                      initial_deformation: bool = False,
                      injection: str = INJECTION_POSITION_REFERENCE) -> Scenario:
    loop = ElasticArmLoop(injection=injection, integrator=integrator, substeps=substeps,
                          initial_deformation=initial_deformation)
    return Scenario("deluca_ulivi1992", loop, deluca_ulivi_1992_reference(),
                    "De Luca & Ulivi 1992: elastic joints, motor PD, link-reference memory")


def _oh1988_two_link(nominal: str = "modeled", coriolis: str = "derived",
                     sample_period: float = 0.001, input_hold: str = "foh") -> Scenario:
    true_arm = TwoLinkArm1988(TRUE_PARAMETERS, coriolis)
    models = {"modeled": TwoLinkArm1988(MODELED_PARAMETERS, coriolis), "true": true_arm,
              "none": None}
    if nominal not in models:
        raise ILCInputError(f"nominal must be one of {sorted(models)}, got {nominal!r}")
    model = models[nominal]
    torque = None if model is None else (
        lambda reference: model.inverse_dynamics(reference.position, reference.velocity,
                                                 reference.acceleration))
    loop = TorqueLoop(true_arm, nominal=torque, input_hold=input_hold, sample_period=sample_period)
    return Scenario("oh1988_two_link", loop, oh_1988_two_link_reference(sample_period),
                    f"Oh, Bien, Suh 1988 Example 2: two-link arm, tau = tau^N({nominal}) + u_k")


def _oh1988_example1(sample_period: float = 0.001, input_hold: str = "foh") -> Scenario:
    loop = TorqueLoop(LTV1988(), input_hold=input_hold, sample_period=sample_period)
    return Scenario("oh1988_example1", loop, oh_1988_example1_reference(sample_period),
                    "Oh, Bien, Suh 1988 Example 1: linear periodic system, u_k only")


_SCENARIOS = {
    "deluca1989": _deluca1989,
    "kavli1992": _kavli1992,
    "deluca_ulivi1992": _deluca_ulivi1992,
    "oh1988_two_link": _oh1988_two_link,
    "oh1988_example1": _oh1988_example1,
}
SCENARIO_NAMES = tuple(_SCENARIOS)


def scenario(name: str, **options) -> Scenario:
    """A paper's plant, feedback law and reference, ready for simulate_trial."""
    if name not in _SCENARIOS:
        raise ILCInputError(f"unknown scenario {name!r}; choose one of {list(SCENARIO_NAMES)}")
    try:
        return _SCENARIOS[name](**options)
    except TypeError as error:
        raise ILCInputError(f"scenario {name!r}: {error}") from error
