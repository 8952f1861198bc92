"""Plant models of the founding papers (pure numpy/scipy).

Each module documents its state layout, units and the source of every
parameter:

- :mod:`.arm_1989`: geared two-joint arm, De Luca, Paesano & Ulivi 1989 (Table 1).
- :mod:`.kavli_servo`: Trallfa TR4000 axis-one closed-loop servo, AR(4) models, Kavli 1992
  (Table 1).
- :mod:`.elastic_1992`: two-link elastic-joint arm, De Luca & Ulivi 1992 (eqs. 13, 16-19).
- :mod:`.two_link_1988`: two-link rigid arm, Oh, Bien & Suh 1988 (eq. 27, Table I).
- :mod:`.ltv_1988`: linear periodic system of Oh, Bien & Suh 1988, Example 1 (eq. 19).
"""

from .arm_1989 import POSITION_LSB, VELOCITY_LSB, Arm1989, Arm1989Parameters
from .elastic_1992 import (ElasticArm1992, ElasticArm1992Parameters, ElasticLinearisation,
                           NominalMotion)
from .integration import integrate_step
from .kavli_servo import KAVLI_AR4, KavliServo
from .ltv_1988 import LTV1988
from .two_link_1988 import (MODELED_PARAMETERS, TRUE_PARAMETERS, TwoLink1988Parameters,
                            TwoLinkArm1988)

__all__ = [
    "Arm1989", "Arm1989Parameters", "POSITION_LSB", "VELOCITY_LSB",
    "KavliServo", "KAVLI_AR4",
    "ElasticArm1992", "ElasticArm1992Parameters", "ElasticLinearisation", "NominalMotion",
    "TwoLinkArm1988", "TwoLink1988Parameters", "TRUE_PARAMETERS", "MODELED_PARAMETERS",
    "LTV1988", "integrate_step",
]
