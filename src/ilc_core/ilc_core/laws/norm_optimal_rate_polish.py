"""The exact polish of ``norm_optimal_rate``'s ADMM: with the active sets guessed (samples on a
box bound, differences on a rate bound), the equality-constrained QP solved as ONE banded system.

With H = G^T Q G + R, g = G^T Q e, the fixed samples F (x_t = b_t) and the active differences
A (x_{t+1} - x_t = c_t, multiplier nu_t), the optimality conditions are

    (H x + D_A^T nu)_t = g_t  (t free),   x_t = b_t  (t in F),   (D x)_t = c_t  (t in A).

In ``norm_optimal_solver``'s banded layout with a fourth unknown per time, (x~_t, y_t, l_t,
nu_t), x = x~ * input_scale, D_A only couples x_t and x_{t+1} to nu_t (three and one rows
apart): the half-bandwidth is 4 m + 2 (m the plant's order) instead of 3 m + 2, one LAPACK
banded LU, O(N m^2). A fixed sample's x row is x~_t = b_t / scale (as ``norm_optimal_box``'s
``_factor_fixed``), an inactive difference's nu row is nu_t = 0. Degenerate guesses are made
regular: in a run of active differences only one sample may be fixed (two fix the run's sum of
differences twice), so the difference just before every further fixed sample of the run is
dropped (a difference with both ends fixed is the shortest such run); a dropped difference is
still checked for feasibility.

The result is accepted only when it is feasible (every bound to ``FEASIBILITY`` of its block's
scale) and every multiplier has the sign of its bound (mu = g - H x - D^T nu on the fixed
samples, nu on the active differences, to ``SIGN_TOLERANCE`` of |g|): then it is THE optimum
(H > 0). Otherwise the sets are moved as the primal-dual active set method moves them (a
violated bound joins, a wrong-signed one leaves: of a run of wrong-signed differences, only the
worst) for a few rounds before giving up.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np
import scipy.linalg.lapack

from ..trial import ILCInputError
from .norm_optimal_penalised import difference, difference_transpose
from .norm_optimal_solver import (MAX_REFINEMENTS, REFINEMENT_TOLERANCE, BandedNormOptimal,
                                  norm, put_plant_constraints)

# bounds hold to this fraction of the largest finite bound of their block (box, rate)
FEASIBILITY = 1e-12
# a multiplier of the wrong sign by less than this fraction of |g|_inf is rounding
SIGN_TOLERANCE = 1e-9
# active-set rounds per polish attempt (each one banded LU, ~50 ms at 22,501 samples); ~40-70
# measured from ADMM's 50th iterate on the 1989 loop at 22,501 samples
POLISH_ROUNDS = 100


@dataclasses.dataclass(frozen=True)
class PolishedStep:
    """An exact rate-bounded step: x, the LUs it took, the bounds active."""

    step: np.ndarray
    iterations: int
    active: int


def _regular_rates(fixed: np.ndarray, rate_active: np.ndarray) -> np.ndarray:
    """``rate_active`` without the differences that over-determine a run (see the module)."""
    n = fixed.size
    linked = np.concatenate(([False], rate_active))       # sample t linked to t - 1
    starts = np.flatnonzero(~linked)                       # the first sample of each run
    run_start = starts[np.searchsorted(starts, np.arange(n), side="right") - 1]
    counted = np.cumsum(fixed)
    fixed_through = counted - counted[run_start] + fixed[run_start]   # in the run, up to t
    # difference t (samples t, t + 1) goes when t + 1 is fixed and the run has a fixed one by t
    return rate_active & fixed[1:] & (fixed_through[:-1] >= 1)


def _runs(flags: np.ndarray):
    rows = np.flatnonzero(flags)
    return [run for run in np.split(rows, np.flatnonzero(np.diff(rows) > 1) + 1) if run.size]


def _leaving_rates(wrong: np.ndarray, size: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """The wrong-signed differences that leave: all of a run of them, except one that ends at
    a fixed sample, of which only the largest (its multipliers add up the pull of the fixed
    sample: one wrong difference beside it turns them all)."""
    leaving = np.zeros_like(wrong)
    for run in _runs(wrong):
        if fixed[run[0]] or fixed[run[-1] + 1]:
            leaving[run[np.argmax(size[run])]] = True
        else:
            leaving[run] = True
    return leaving


def _extended(violated: np.ndarray, active: np.ndarray, extend: int) -> np.ndarray:
    """The violated differences, each beside an active run of its side grown by ``extend``
    rows away from it: a run's true end is usually further (the polish grows it by doubling
    steps while no multiplier turns, instead of one row per round)."""
    joining = violated.copy()
    last = violated.size - 1
    for row in np.flatnonzero(violated):
        if row > 0 and active[row - 1]:
            joining[row:min(row + extend, last + 1)] = True
        elif row < last and active[row + 1]:
            joining[max(row - extend + 1, 0):row + 1] = True
    return joining


class RatePolish:
    """The polish of one joint's rate-bounded step (``norm_optimal_rate.rate_step``).

    Parameters
    ----------
    banded : BandedNormOptimal
        The joint's system (plant, Q, R, trial length).
    error : numpy.ndarray, shape (N,)
        e_k.
    bounds : norm_optimal_rate.StepBounds
        With rate bounds.
    """

    def __init__(self, banded: BandedNormOptimal, error: np.ndarray, bounds):
        self.banded, self.error, self.bounds = banded, np.asarray(error, dtype=float), bounds
        self.gradient = banded.plant.apply((banded.q_diagonal * self.error)[::-1])[::-1]
        self.band = max(4 * banded.plant.order + 2, 3)
        self.lower = np.concatenate((bounds.lower, bounds.rate_lower))
        self.upper = np.concatenate((bounds.upper, bounds.rate_upper))
        n = banded.n_samples

        def block_scale(block):
            finite = np.concatenate((np.abs(self.lower[block][np.isfinite(self.lower[block])]),
                                     np.abs(self.upper[block][np.isfinite(self.upper[block])]),
                                     [0.0]))
            return float(finite.max())
        self.slack = np.concatenate((np.full(n, FEASIBILITY * block_scale(slice(0, n))),
                                     np.full(n - 1, FEASIBILITY * block_scale(slice(n, None)))))

    def _factor(self, fixed, rate_active):
        banded, band = self.banded, self.band
        n, scale = banded.n_samples, banded.input_scale
        storage = np.zeros((3 * band + 1, 4 * n))

        def put(rows, columns, values):
            storage[2 * band + rows - columns, columns] = values

        def put_three(rows, columns, values):     # the 3-unknown layout's index, in 4
            put(4 * (rows // 3) + rows % 3, 4 * (columns // 3) + columns % 3, values)

        times = np.arange(n)
        free = ~fixed
        put(4 * times, 4 * times, np.where(fixed, 1.0, banded.r_diagonal * scale ** 2))
        put(4 * times + 1, 4 * times + 1, banded.q_diagonal)
        put_plant_constraints(put_three, banded.plant, n, scale, free)
        rows = times[:-1]
        on = rate_active.astype(float)
        # the nu_t row: x_{t+1} - x_t = c_t (active) or nu_t = 0
        put(4 * rows + 3, 4 * rows, -scale * on)
        put(4 * rows + 3, 4 * rows + 4, scale * on)
        put(4 * times + 3, 4 * times + 3, 1.0 - np.r_[on, 0.0])
        # D_A^T nu in the free samples' x rows
        put(4 * rows, 4 * rows + 3, np.where(free[:-1], -scale * on, 0.0))
        put(4 * rows + 4, 4 * rows + 3, np.where(free[1:], scale * on, 0.0))
        lu, pivots, info = scipy.linalg.lapack.dgbtrf(storage, band, band, overwrite_ab=1)
        if info != 0:
            raise ILCInputError(f"norm-optimal (rate polish): the reduced system is singular "
                                f"(dgbtrf info {info})")
        return lu, pivots

    def _solve(self, factor, fixed, target, linear, values, rate_values):
        """(x, nu): x = values on ``fixed``, (D x)_t = rate_values_t on the active rows."""
        banded = self.banded
        n, scale = banded.n_samples, banded.input_scale
        rhs = np.zeros(4 * n)
        if target is not None:
            rhs[1::4] = banded.q_diagonal * target
        rhs[0::4] = np.where(fixed, values / scale, scale * linear)
        rhs[3:-1:4] = rate_values
        solution, info = scipy.linalg.lapack.dgbtrs(factor[0], self.band, self.band, rhs,
                                                    factor[1])
        if info != 0:
            raise ILCInputError(f"norm-optimal (rate polish): dgbtrs failed (info {info})")
        return scale * np.ascontiguousarray(solution[0::4]), np.ascontiguousarray(
            solution[3:-1:4])

    def _residuals(self, step, rates, fixed, rate_active):
        residual = (self.gradient - self.banded.normal_operator(step[:, None])[:, 0]
                    - difference_transpose(rates))
        rate_residual = np.where(rate_active, np.where(self._rate_at_upper, self.bounds.rate_upper,
                                                       self.bounds.rate_lower)
                                 - difference(step), 0.0)
        return residual, rate_residual

    def solve_sets(self, at_upper, at_lower):
        """The equality-constrained optimum of the given sets (2 N - 1 rows each: samples, then
        differences): (x, nu, mu, fixed, rate_active), refined."""
        n = self.banded.n_samples
        at_lower = at_lower & ~at_upper
        fixed = at_upper[:n] | at_lower[:n]
        rate_active = at_upper[n:] | at_lower[n:]
        rate_active = rate_active & ~_regular_rates(fixed, rate_active)
        self._rate_at_upper = at_upper[n:]
        values = np.where(at_upper[:n], self.bounds.upper, self.bounds.lower)
        values = np.where(fixed, values, 0.0)
        rate_values = np.where(rate_active, np.where(at_upper[n:], self.bounds.rate_upper,
                                                     self.bounds.rate_lower), 0.0)
        factor = self._factor(fixed, rate_active)
        step, rates = self._solve(factor, fixed, self.error, np.zeros(n), values, rate_values)
        step[fixed] = values[fixed]
        previous = np.inf
        for _ in range(MAX_REFINEMENTS):
            residual, rate_residual = self._residuals(step, rates, fixed, rate_active)
            correction, rate_correction = self._solve(factor, fixed, None,
                                                      np.where(fixed, 0.0, residual),
                                                      np.zeros(n), rate_residual)
            correction[fixed] = 0.0
            step += correction
            rates += rate_correction
            size = norm(correction) / max(norm(step), np.finfo(float).tiny)
            if size < REFINEMENT_TOLERANCE or size > 0.5 * previous:
                break
            previous = size
        residual, _ = self._residuals(step, rates, fixed, rate_active)
        return step, rates, residual, fixed, rate_active

    def __call__(self, at_upper, at_lower) -> Optional[PolishedStep]:
        """The exact step from these sets (2 N - 1 rows each), moved for at most
        ``POLISH_ROUNDS`` rounds, or None when no round gives a KKT point."""
        n = self.banded.n_samples
        at_upper, at_lower = np.asarray(at_upper, bool), np.asarray(at_lower, bool) & ~at_upper
        sign_slack = SIGN_TOLERANCE * float(np.max(np.abs(self.gradient), initial=0.0))
        extend, turned_before = 1, False
        for round_ in range(1, POLISH_ROUNDS + 1):
            step, rates, mu, fixed, rate_active = self.solve_sets(at_upper, at_lower)
            image = np.concatenate((step, difference(step)))
            multiplier = np.concatenate((np.where(fixed, mu, 0.0),
                                         np.where(rate_active, rates, 0.0)))
            active = np.concatenate((fixed, rate_active))
            above, below = image > self.upper + self.slack, image < self.lower - self.slack
            wrong = active & ((at_upper & (multiplier < -sign_slack))
                              | (at_lower & (multiplier > sign_slack)))
            if not (above.any() or below.any() or wrong.any()):
                step = np.clip(step, self.bounds.lower, self.bounds.upper)
                return PolishedStep(step, round_, int(np.count_nonzero(active)))
            # a violated bound joins, a wrong-signed one leaves (a dropped row stays guessed);
            # of a run of wrong-signed differences only the worst leaves: a run's multipliers
            # add up the pull on it, so one wrong row at its end (beside a fixed sample) turns
            # them all, and removing them all then adding them back as violated would cycle
            keep = ~wrong
            keep[n:] = ~_leaving_rates(wrong[n:], np.abs(multiplier[n:]), fixed)
            # the steps double over rounds that only grew; after a turned multiplier, one row
            turned = bool(wrong[n:].any())
            extend = extend * 2 if not (turned or turned_before) else 1
            turned_before = turned
            at_upper, at_lower = at_upper & keep, at_lower & keep
            for side, violated in ((at_upper, above), (at_lower, below)):
                side[:n] |= violated[:n]
                side[n:] |= _extended(violated[n:], side[n:], extend)
            at_lower &= ~at_upper
        return None
