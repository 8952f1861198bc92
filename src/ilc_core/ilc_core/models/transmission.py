"""Transmission modes: the compliance between the torque a drive is commanded and the torque
that acts on the link, tau_acting(s) = H(s) u(s) with, per mode,

    H(s) = w^2 / (s^2 + 2 zeta w s + w^2),   w = 2 pi frequency_hz.

Several modes act in series. Inside a joint's feedback loop the mode changes the closed loop
itself (a real drive's resonance does): with the PD C(s) = K_D s + K_P and the joint
P(s) = 1 / (J s^2 + D s), the loop from reference to position becomes
w(s) = C P H / (1 + C P H) (``closed_loop_with_transmission``).

For simulation the chain is a linear state x = [tau_1, tau_1', ..., tau_m, tau_m'] driven by the
commanded torque, each mode driven by the one before it, the last one acting on the joint
(``TransmissionChain.state_space``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence, Tuple

import numpy as np

from ..trial import ILCInputError

__all__ = ["TransmissionMode", "TransmissionChain", "closed_loop_with_transmission"]


@dataclasses.dataclass(frozen=True)
class TransmissionMode:
    frequency_hz: float   # natural frequency
    damping: float        # damping ratio zeta

    def __post_init__(self):
        if not (math.isfinite(self.frequency_hz) and self.frequency_hz > 0.0):
            raise ILCInputError(f"frequency_hz must be positive, got {self.frequency_hz!r}")
        if not (math.isfinite(self.damping) and self.damping > 0.0):
            raise ILCInputError(f"damping must be positive, got {self.damping!r} (an undamped "
                                "mode has infinite gain at its frequency)")

    @property
    def omega(self) -> float:
        return 2.0 * math.pi * self.frequency_hz

    def transfer(self) -> Tuple[np.ndarray, np.ndarray]:
        """(num, den) of H(s), highest power first."""
        w = self.omega
        return np.array([w * w]), np.array([1.0, 2.0 * self.damping * w, w * w])

    def describe(self) -> str:
        return f"{self.frequency_hz:g} Hz mode (zeta {self.damping:g})"


@dataclasses.dataclass(frozen=True)
class TransmissionChain:
    """Modes in series between the commanded and the acting torque (empty: a rigid drive)."""

    modes: Tuple[TransmissionMode, ...] = ()

    @classmethod
    def from_lists(cls, frequencies_hz: Sequence[float],
                   dampings: Sequence[float]) -> "TransmissionChain":
        """From the two flat lists a parameter file holds (ROS parameters hold no nested lists)."""
        frequencies, dampings = list(frequencies_hz), list(dampings)
        if len(frequencies) != len(dampings):
            raise ILCInputError(f"frequency_hz has {len(frequencies)} values, damping "
                                f"{len(dampings)}: they pair up, one damping per mode")
        return cls(tuple(TransmissionMode(float(f), float(z))
                         for f, z in zip(frequencies, dampings)))

    def __bool__(self) -> bool:
        return bool(self.modes)

    def transfer(self) -> Tuple[np.ndarray, np.ndarray]:
        num, den = np.array([1.0]), np.array([1.0])
        for mode in self.modes:
            mode_num, mode_den = mode.transfer()
            num, den = np.polymul(num, mode_num), np.polymul(den, mode_den)
        return num, den

    def state_space(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C) of the chain: x' = A x + B u, tau_acting = C x (unit DC gain)."""
        size = 2 * len(self.modes)
        a, b, c = np.zeros((size, size)), np.zeros(size), np.zeros(size)
        for index, mode in enumerate(self.modes):
            row, w = 2 * index, mode.omega
            a[row, row + 1] = 1.0
            a[row + 1, row] = -w * w
            a[row + 1, row + 1] = -2.0 * mode.damping * w
            if index == 0:
                b[row + 1] = w * w
            else:
                a[row + 1, row - 2] = w * w   # driven by the previous mode's output torque
        if size:
            c[size - 2] = 1.0
        return a, b, c


def closed_loop_with_transmission(inertia: float, damping: float, kp: float, kd: float,
                                  chain: TransmissionChain) -> Tuple[np.ndarray, np.ndarray]:
    """(num, den) of w = C P H / (1 + C P H), C = kd s + kp, P = 1/(J s^2 + D s), H the chain."""
    h_num, h_den = chain.transfer()
    loop_num = np.polymul([kd, kp], h_num)
    den = np.polyadd(np.polymul([inertia, damping, 0.0], h_den), loop_num)
    return loop_num, den
