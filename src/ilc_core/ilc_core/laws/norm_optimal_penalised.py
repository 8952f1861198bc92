"""The norm-optimal optimality system with a tridiagonal term added to R: the x-step of the
splitting method in ``norm_optimal_rate``.

It solves (G^T Q G + R + P) x = G^T Q target + linear with P = diag(p) + D^T diag(d) D
(D the first difference, p >= 0 per sample, d >= 0 per difference), i.e. the penalty
sum_t p_t x_t^2 + sum_t d_t (x_{t+1} - x_t)^2 of the augmented Lagrangian. P is tridiagonal, so
in ``norm_optimal_solver``'s banded layout (x~_t, y_t, l_t by time) it only adds an x_t - x_{t+1}
coupling three rows/columns apart: the band stays 3 m + 2 (3 for a static plant) and one
LAPACK banded LU per penalty factors it, O(N m^2), no N x N matrix. The solution is refined on
the normal equations (``BandedNormOptimal.normal_operator`` plus P), as the unconstrained solve
is, so each x-step is exact to rounding whatever the plant's poles.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg.lapack

from ..trial import ILCInputError
from .norm_optimal_solver import BandedNormOptimal, put_plant_constraints, refine


def difference(series: np.ndarray) -> np.ndarray:
    """D x: x[t+1] - x[t], N - 1 values."""
    return series[1:] - series[:-1]


def difference_transpose(series: np.ndarray) -> np.ndarray:
    """D^T v for N - 1 values v: N values."""
    padded = np.concatenate(([0.0], series, [0.0]))
    return padded[:-1] - padded[1:]


class PenalisedBanded:
    """(G^T Q G + R + diag(p) + D^T diag(d) D), factored for one p and d.

    Parameters
    ----------
    banded : BandedNormOptimal
        The joint's unconstrained system (plant, Q, R, trial length).
    sample_weight : numpy.ndarray, shape (N,)
        p >= 0.
    difference_weight : numpy.ndarray, shape (N - 1,)
        d >= 0.
    """

    def __init__(self, banded: BandedNormOptimal, sample_weight: np.ndarray,
                 difference_weight: np.ndarray):
        self.banded = banded
        self.sample_weight = np.asarray(sample_weight, dtype=float)
        self.difference_weight = np.asarray(difference_weight, dtype=float)
        n = banded.n_samples
        if self.sample_weight.shape != (n,) or self.difference_weight.shape != (max(n - 1, 0),):
            raise ILCInputError("norm-optimal (penalised): penalty weights of the wrong length")
        self.band = max(banded.band, 3)
        self._lu, self._pivots = self._factor()

    def penalty(self, series: np.ndarray) -> np.ndarray:
        """P x for (N,) x."""
        return (self.sample_weight * series
                + difference_transpose(self.difference_weight * difference(series)))

    def _factor(self):
        banded, band = self.banded, self.band
        n, scale = banded.n_samples, banded.input_scale
        storage = np.zeros((3 * band + 1, 3 * n))

        def put(rows, columns, values):
            storage[2 * band + rows - columns, columns] = values

        times = np.arange(n)
        degree = np.zeros(n)
        degree[:-1] += self.difference_weight
        degree[1:] += self.difference_weight
        put(3 * times, 3 * times, (banded.r_diagonal + self.sample_weight + degree) * scale ** 2)
        put(3 * times[:-1], 3 * times[1:], -self.difference_weight * scale ** 2)
        put(3 * times[1:], 3 * times[:-1], -self.difference_weight * scale ** 2)
        put(3 * times + 1, 3 * times + 1, banded.q_diagonal)
        put_plant_constraints(put, banded.plant, n, scale)
        lu, pivots, info = scipy.linalg.lapack.dgbtrf(storage, band, band, overwrite_ab=1)
        if info != 0:
            raise ILCInputError("norm-optimal (penalised): the optimality system is singular "
                                f"(dgbtrf info {info})")
        return lu, pivots

    def _banded_solve(self, target, linear) -> np.ndarray:
        banded = self.banded
        rhs = np.zeros(3 * banded.n_samples)
        if target is not None:
            rhs[1::3] = banded.q_diagonal * target
        if linear is not None:
            rhs[0::3] = banded.input_scale * linear
        solution, info = scipy.linalg.lapack.dgbtrs(self._lu, self.band, self.band, rhs,
                                                    self._pivots)
        if info != 0:
            raise ILCInputError(f"norm-optimal (penalised): dgbtrs failed (info {info})")
        return banded.input_scale * np.ascontiguousarray(solution[0::3])

    def operator(self, series: np.ndarray) -> np.ndarray:
        """(G^T Q G + R + P) x, matrix-free."""
        return self.banded.normal_operator(series[:, None])[:, 0] + self.penalty(series)

    def solve(self, linear: np.ndarray) -> np.ndarray:
        """x = (G^T Q G + R + P)^{-1} linear, refined on the normal equations."""
        return refine(self._banded_solve(None, linear),
                      lambda solution: self._banded_solve(None, linear - self.operator(solution)))
