"""The stable, non-causal inverse of a discrete model z^-d b(z^-1) / a(z^-1): Kavli's P^-1 for any
ARX model, not only for his AR form with one b coefficient.

    P^-1 = z^d a(z^-1) / b(z^-1),   b(z^-1) = b0 prod (1 - z_i z^-1)

A zero inside the unit circle is inverted by a causal recursion, one outside by an anticausal
one (run backwards in time), so the inverse is stable and its response on the unit circle is
exactly 1 / P (stable inversion: the learning between trials may look ahead, the papers'
non-causal filters do). Outside the trial the series is zero, so the map is a product of
truncated convolutions and its transpose is the time-reversed product in reverse order: the
lifted certificate takes it matrix-free.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import scipy.signal

from .filter_base import Filter
from .trial import ILCInputError

UNIT_CIRCLE_TOLERANCE = 1e-6


class StableInverse(Filter):
    def __init__(self, a: Sequence[float], b: Sequence[float], delay: int = 0):
        self.a = np.asarray(a, dtype=float)
        self.b = np.trim_zeros(np.asarray(b, dtype=float), "b")
        self.delay = int(delay)
        if not self.a.size or not self.b.size or not self.b[0] or self.delay < 0:
            raise ILCInputError("model inverse: need a, a b with b[0] != 0 and delay >= 0, got "
                                f"a={self.a.tolist()}, b={self.b.tolist()}, delay={self.delay}")
        if not (np.all(np.isfinite(self.a)) and np.all(np.isfinite(self.b))):
            raise ILCInputError("model inverse: the coefficients contain NaN or infinite values")
        zeros = np.roots(self.b) if self.b.size > 1 else np.zeros(0)
        if np.any(np.abs(np.abs(zeros) - 1.0) < UNIT_CIRCLE_TOLERANCE):
            raise ILCInputError("model inverse: the model has a zero on the unit circle "
                                f"({zeros.tolist()}): no stable inverse")
        inside, outside = zeros[np.abs(zeros) < 1.0], zeros[np.abs(zeros) > 1.0]
        # b(z^-1) = b0 prod_inside (1 - z_i z^-1) prod_outside (1 - z_o z^-1), and for an outside
        # zero 1 - z_o z^-1 = -z_o z^-1 (1 - z z_o^-1): an anticausal factor, an advance and a gain
        self._causal = np.real(np.poly(inside)) if inside.size else np.ones(1)
        self._anticausal = np.real(np.poly(1.0 / outside[::-1])) if outside.size else np.ones(1)
        self._gain = float(np.real(self.b[0] * np.prod(-outside)))
        self._advance = self.delay + outside.size     # z^d, over the outside factors' z^-1 each

    def _shift(self, series: np.ndarray, samples: int) -> np.ndarray:
        """y[n] = x[n + samples], zero beyond the trial."""
        out = np.zeros_like(series)
        if samples >= 0:
            out[: series.shape[0] - samples] = series[samples:]
        else:
            out[-samples:] = series[: series.shape[0] + samples]
        return out

    def _stages(self):
        """The maps of the forward apply, in order."""
        # the advance comes last: the recursions need the first samples it would drop
        return [lambda x: scipy.signal.lfilter(self.a, [1.0], x, axis=0),
                lambda x: scipy.signal.lfilter([1.0], self._causal, x, axis=0),
                lambda x: scipy.signal.lfilter([1.0], self._anticausal, x[::-1], axis=0)[::-1],
                lambda x: self._shift(x, self._advance) / self._gain]

    def _apply(self, series, period):
        out = np.asarray(series, dtype=float)
        for stage in self._stages():
            out = stage(out)
        return np.ascontiguousarray(out)

    def apply_transpose(self, series, period):
        """The transpose of the trial map: each stage is a truncated convolution (Toeplitz), whose
        transpose is itself on the reversed trial, so the whole is the reversed stages reversed."""
        out = np.asarray(series, dtype=float)[::-1]
        for stage in reversed(self._stages()):
            out = stage(out)
        return np.ascontiguousarray(out[::-1])

    def _response(self, freqs, period):
        z_inverse = np.exp(-2j * np.pi * freqs * period)
        numerator = np.polyval(self.a[::-1], z_inverse)
        denominator = np.polyval(self.b[::-1], z_inverse)
        return numerator / denominator * z_inverse ** (-self.delay)

    def describe(self) -> dict:
        return {"type": "StableInverse", "a": self.a.tolist(), "b": self.b.tolist(),
                "delay": self.delay}
