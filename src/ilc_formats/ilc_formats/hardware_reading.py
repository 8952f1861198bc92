"""What a robot's hardware hands an in-process controller, and the answer to a reset: the types
both sides of a direct hardware port share (ilc_controller's HardwarePort, sim_bridge's
DirectPort), written once here because the two node packages never import each other."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Sequence

import numpy as np


class JointReading(NamedTuple):
    """One joint state as the robot publishes it: every joint of the robot in its published order,
    ``velocities`` empty when it publishes none; ``stamp_ns`` its header stamp."""

    stamp_ns: int
    names: Sequence[str]
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray


@dataclasses.dataclass(frozen=True)
class ResetOutcome:
    """The answer to a reset, as the ResetJoints service's: the state after it."""

    success: bool
    message: str
    state: JointReading
