"""Kavli 1992: the closed-loop position servo of the Trallfa TR4000, axis one.

The servo is a closed box identified as AR(4) models (Table 1), from the
servo reference r (the programmed trajectory d plus the learned offset u) to
the measured joint position q, both in resolver units, at 100 Hz:

    P(z) = z^-1 / (a0 + a1 z^-1 + a2 z^-2 + a3 z^-3 + a4 z^-4)
    a0 q[n] + a1 q[n-1] + ... + a4 q[n-4] = r[n-1]

State: the last four outputs and the last input (the lfilter state). The
static gain is 1 / sum(a): 1.0 for 'centred' and 'retracted', 1 / 1.1 = 0.909
for 'extended' (its coefficients as printed sum to 1.1), so the extended arm
has a 9 % steady-state error even at rest.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from scipy import signal

from ..trial import ILCInputError

__all__ = ["KAVLI_AR4", "KavliServo"]

KAVLI_AR4 = {
    "centred": (333.3, -1173.4, 1596.2, -991.8, 236.7),
    "retracted": (111.8, -357.8, 455.0, -271.6, 63.6),
    "extended": (651.5, -2301.3, 3093.2, -1871.5, 429.2),
}


class KavliServo:
    """One AR(4) closed-loop servo model; ``arm_position`` picks a Table 1 row."""

    def __init__(self, arm_position: str = "centred", coefficients=None,
                 sample_period: float = 0.01, joint_name: str = "axis1"):
        if coefficients is None:
            if arm_position not in KAVLI_AR4:
                raise ILCInputError(f"arm_position must be one of {sorted(KAVLI_AR4)}, got "
                                    f"{arm_position!r}")
            coefficients = KAVLI_AR4[arm_position]
        a = np.asarray(coefficients, dtype=float)
        if a.ndim != 1 or a.shape[0] < 1 or not np.all(np.isfinite(a)) or a[0] == 0.0:
            raise ILCInputError("coefficients: need finite a0..an with a0 != 0, got "
                                f"{coefficients!r}")
        if abs(a.sum()) < 1e-12:
            raise ILCInputError("coefficients: sum(a) = 0 means an integrating servo; no rest "
                                "state exists")
        self.arm_position = arm_position
        self.denominator = a
        self.numerator = np.array([0.0, 1.0])
        self.sample_period = float(sample_period)
        self.joint_names = (str(joint_name),)

    @property
    def dc_gain(self) -> float:
        return float(1.0 / self.denominator.sum())

    @property
    def poles(self) -> np.ndarray:
        return np.roots(self.denominator)

    def transfer(self):
        """(b, a) in ascending powers of z^-1, the scipy.signal.lfilter/dlti convention."""
        return self.numerator.copy(), self.denominator.copy()

    def state_space(self):
        """(A, B, C, D) of P(z) (scipy.signal.tf2ss, controllable canonical form).

        In positive powers P(z) = z^(n-1) / (a0 z^n + ... + an), strictly proper (D = 0).
        """
        order = len(self.denominator) - 1
        return signal.tf2ss(np.r_[1.0, np.zeros(order - 1)], self.denominator)

    def frequency_response(self, frequencies_hz):
        """P(e^{j w T}) at the given frequencies (Hz)."""
        omega = 2.0 * np.pi * np.asarray(frequencies_hz, float) * self.sample_period
        return signal.freqz(self.numerator, self.denominator, worN=omega)[1]

    def respond(self, servo_reference, rest_position=None) -> np.ndarray:
        """q[n] for the given r[n], starting at rest.

        At rest at ``rest_position`` means every past output equals it and
        every past input is the steady input holding it there,
        rest_position / dc_gain. The default, ``None``, rests on the first
        reference value (rest_position = dc_gain * r[0]). The trial loop rests
        the arm at the trajectory's start d[0] every trial, whatever the
        memory, which is the identical reset the convergence proofs assume.
        Works on (n_samples,) or (n_samples, n_channels) arrays.
        """
        r = np.asarray(servo_reference, dtype=float)
        rest_input = (r[0] if rest_position is None
                      else np.asarray(rest_position, float) / self.dc_gain)
        unit_rest = signal.lfilter_zi(self.numerator, self.denominator)
        if r.ndim == 1:
            return signal.lfilter(self.numerator, self.denominator, r,
                                  zi=unit_rest * rest_input)[0]
        zi = unit_rest[:, None] * np.broadcast_to(rest_input, r.shape[1:])[None, :]
        return signal.lfilter(self.numerator, self.denominator, r, axis=0, zi=zi)[0]

    def inverse_reference(self, desired_position) -> np.ndarray:
        """The r that makes :meth:`respond` return ``desired_position`` exactly.

        r[n] = a0 d[n+1] + a1 d[n] + ... + a4 d[n-3], with d held before the
        first and after the last sample (the trajectory starts and ends at
        rest). It is one sample non-causal, as Kavli's inverse of P is.
        """
        d = np.asarray(desired_position, dtype=float)
        one_d = d.ndim == 1
        d = d[:, None] if one_d else d
        order = len(self.denominator) - 1
        padded = np.concatenate([np.repeat(d[:1], order, axis=0), d, d[-1:]], axis=0)
        n = d.shape[0]
        r = np.zeros_like(d)
        for k, coefficient in enumerate(self.denominator):
            # term a_k d[n + 1 - k]; padded index of d[m] is m + order
            start = order + 1 - k
            r += coefficient * padded[start:start + n]
        return r[:, 0] if one_d else r

    def noise(self, n_samples: int, standard_deviation: float, rng: Optional[np.random.Generator]):
        """White Gaussian measurement noise (resolver units), from ``rng``."""
        if standard_deviation < 0 or not np.isfinite(standard_deviation):
            raise ILCInputError("noise standard deviation must be >= 0, got "
                                f"{standard_deviation!r}")
        if standard_deviation == 0:
            return np.zeros(n_samples)
        generator = rng if rng is not None else np.random.default_rng()
        return generator.normal(0.0, standard_deviation, n_samples)
