"""Joint states as a ros2_control joint_state_broadcaster publishes them. No rclpy here.

The broadcaster names the joints of its hardware in its own order, extra joints included (the
controller picks its joints by name: ``trial_loop.joint_indices``), and a joint whose hardware
exports no velocity state interface has none: when no joint has one, ``velocity`` is empty.
The PD needs a velocity, so then it is derived from the positions: a backward difference on
the header stamps,

    qdot_n = (q_n - q_{n-1}) / (t_n - t_{n-1}),

causal (state n is answered before state n+1 exists: a central difference would need the state
the command being computed produces), and one half sample late (0.2 ms at 400 us: a phase lag of
0.025 rad at 20 Hz, well inside the loop's margins). The first state of a sequence (a trial's
first sample, the first state after a trial) has no predecessor: its velocity is taken as 0
rad/s, since it follows a reset or a hold, where the arm is at rest (the references start at
rest too). A predecessor more than ``MAX_GAP`` sample periods older, one stamped later (the
clock restarted at a reset) or one naming other joints starts a new sequence the same way.

The bag says which velocities the PD used (custom data ``ilc.velocity_source``: measured |
derived | mixed) and its joint_states topic holds the states as received: without velocities,
so that a law reading the velocity (a D-type law's recorded derivative) finds none and falls
back to its own numerical derivative of the recorded positions rather than learning from ours.
"""

from __future__ import annotations

import enum
from typing import Optional, Sequence

import numpy as np

VELOCITY_SOURCE_KEY = "ilc.velocity_source"
DERIVATION_KEY = "ilc.velocity_derivation"
DERIVATION = ("backward difference of the positions on the joint_states header stamps; the first "
              "sample of a trial 0 rad/s")
MAX_GAP = 10  # sample periods: an older predecessor starts a new sequence


class VelocitySource(enum.StrEnum):
    """Where the PD's velocities came from over a trial."""

    MEASURED = "measured"  # every sample's from joint_states
    DERIVED = "derived"    # every sample's by the backward difference
    MIXED = "mixed"        # some of each (a robot whose state changed form during the trial)


def velocity_source(samples: int, derived: int) -> VelocitySource:
    """The source of a trial of ``samples`` samples, ``derived`` of them derived."""
    if derived == 0:
        return VelocitySource.MEASURED
    return VelocitySource.DERIVED if derived >= samples else VelocitySource.MIXED


class BackwardDifference:
    """Velocities derived from successive joint states (see the module's docstring)."""

    def __init__(self, sample_period: float):
        self._max_gap_ns = MAX_GAP * float(sample_period) * 1e9
        self.restart()

    def restart(self) -> None:
        """The next state starts a new sequence (its velocity 0)."""
        self._names: Optional[Sequence[str]] = None
        self._stamp_ns = 0
        self._positions: Optional[np.ndarray] = None

    def velocities(self, stamp_ns: int, names: Sequence[str], positions) -> np.ndarray:
        """The velocity of every joint of this state (``names`` order), and it becomes the
        predecessor of the next."""
        positions = np.array(positions, dtype=float)
        previous, gap = self._positions, int(stamp_ns) - self._stamp_ns
        same_joints = previous is not None and (names is self._names or (
            previous.size == positions.size and list(names) == list(self._names)))
        if same_joints and 0 < gap <= self._max_gap_ns:
            velocities = (positions - previous) / (gap * 1e-9)
        else:
            velocities = np.zeros(positions.size)
        self._names, self._stamp_ns, self._positions = names, int(stamp_ns), positions
        return velocities
