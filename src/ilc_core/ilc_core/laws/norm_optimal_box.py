"""The norm-optimal step under box bounds, exactly, at any trial length: a primal-dual active
set method whose every linear solve is the banded optimality system of ``norm_optimal_solver``.

The problem of one trial and one joint is the quadratic program

    min_x ||e - G x||_Q^2 + ||x||_R^2   subject to   lower <= x <= upper,

x = u_{k+1} - u_k, H = G^T Q G + R, g = G^T Q e. Its optimality conditions: with the multiplier
mu = g - H x, mu = 0 where lower < x < upper, mu >= 0 where x = upper, mu <= 0 where x = lower.
The primal-dual active set method (Hintermueller, Ito, Kunisch 2003: a semismooth Newton method
on these conditions) guesses the sets at the bounds, solves the equality-constrained problem on
the rest, and moves every sample whose x left its box or whose mu has the wrong sign, until the
sets repeat; then the conditions hold exactly (the free samples' equations are solved, the fixed
ones sit on their bounds with mu of the right sign). It starts from the unconstrained banded
step, so bounds that are never active cost one solve and return the unconstrained update.

The equality-constrained solve is the banded system of the unconstrained solver with the x rows
of the fixed samples replaced by x_t = bound_t: still banded, one LAPACK LU per active-set
iteration, O(N m^2), no N x N matrix; refined on the reduced normal equations like the
unconstrained solve.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg.lapack

from ..trial import ILCInputError
from .norm_optimal_solver import BandedNormOptimal, norm, put_plant_constraints, refine

# Active-set iterations before giving up (each is one banded LU); the method usually stops in
# a handful, and a cycle (possible for a matrix that is not an M-matrix) is reported, not hidden.
MAX_ACTIVE_SET_ITERATIONS = 60


@dataclasses.dataclass(frozen=True)
class BoxStep:
    """One bounded step: x, and how the active set method got it.

    Attributes
    ----------
    step : numpy.ndarray, shape (N,)
        x = u_{k+1} - u_k.
    iterations : int
        Banded LU factorisations after the unconstrained one (0: no bound active).
    active : int
        Samples on a bound.
    """

    step: np.ndarray
    iterations: int
    active: int


class ActiveSetNotSettled(ILCInputError):
    """The active sets did not settle (they cycle): the caller may use another method."""


def _factor_fixed(banded: BandedNormOptimal, fixed: np.ndarray):
    """The banded optimality system (``BandedNormOptimal._factor``'s layout: unknowns
    (x~_t, y_t, l_t) by time, x = x~ * input_scale) with the x rows of ``fixed`` replaced by
    x~_t = value, LU-factored."""
    n, band, scale = banded.n_samples, banded.band, banded.input_scale
    storage = np.zeros((3 * band + 1, 3 * n))

    def put(rows, columns, values):
        storage[2 * band + rows - columns, columns] = values

    times = np.arange(n)
    free = ~fixed
    put(3 * times, 3 * times, np.where(fixed, 1.0, banded.r_diagonal * scale ** 2))
    put(3 * times + 1, 3 * times + 1, banded.q_diagonal)
    # the x row of a fixed sample is x~_t = value only: no multiplier in it
    put_plant_constraints(put, banded.plant, n, scale, free)
    lu, pivots, info = scipy.linalg.lapack.dgbtrf(storage, band, band, overwrite_ab=1)
    if info != 0:
        raise ILCInputError(f"norm-optimal (bounded): the reduced optimality system is singular "
                            f"(dgbtrf info {info})")
    return lu, pivots


def _solve_fixed(banded, factor, fixed, target, linear, values):
    """x with x = values on ``fixed``, minimising the cost over the rest (target: e, linear:
    an added term of g; either None)."""
    n, scale = banded.n_samples, banded.input_scale
    rhs = np.zeros(3 * n)
    if target is not None:
        rhs[1::3] = banded.q_diagonal * target
    x_rows = np.zeros(n) if linear is None else scale * linear
    rhs[0::3] = np.where(fixed, values / scale, x_rows)
    solution, info = scipy.linalg.lapack.dgbtrs(factor[0], banded.band, banded.band, rhs,
                                                factor[1])
    if info != 0:
        raise ILCInputError(f"norm-optimal (bounded): dgbtrs failed (info {info})")
    return scale * np.ascontiguousarray(solution[0::3])


def _refine(banded, factor, fixed, step, gradient_target):
    """Iterative refinement of a reduced solution on the reduced normal equations (the LU's
    relative error is the difference equation's conditioning, ~1e-7 on the 1989 loop)."""
    def correction_of(step):
        residual = gradient_target - banded.normal_operator(step[:, None])[:, 0]
        residual[fixed] = 0.0
        correction = _solve_fixed(banded, factor, fixed, None, residual, np.zeros_like(step))
        correction[fixed] = 0.0
        return correction
    return refine(step, correction_of)


def bounded_step(banded: BandedNormOptimal, error: np.ndarray, lower: np.ndarray,
                 upper: np.ndarray, initial=None,
                 max_iterations: int = MAX_ACTIVE_SET_ITERATIONS) -> BoxStep:
    """argmin ||e - G x||_Q^2 + ||x||_R^2 over lower <= x <= upper, for one joint.

    Parameters
    ----------
    banded : BandedNormOptimal
        The joint's factored unconstrained system (its plant, Q and R, this trial length).
    error : numpy.ndarray, shape (N,)
        e_k.
    lower, upper : numpy.ndarray, shape (N,)
        The box; lower <= 0 <= upper is not required, lower <= upper is.
    initial : (numpy.ndarray, numpy.ndarray) of bool, or None
        A first guess of the samples at the upper and at the lower bound (a warm start, as
        ``norm_optimal_rate`` gives it); None: the unconstrained step's.
    max_iterations : int, optional
        Active-set iterations before giving up.

    Returns
    -------
    BoxStep

    Raises
    ------
    ILCInputError
        An empty box; ActiveSetNotSettled (an ILCInputError) when the active sets did not
        settle within ``MAX_ACTIVE_SET_ITERATIONS``.
    """
    error = np.asarray(error, dtype=float)
    if np.any(lower > upper):
        raise ILCInputError("norm-optimal (bounded): a lower bound above its upper bound")
    gradient_target = banded.plant.apply((banded.q_diagonal * error)[::-1])[::-1]  # g = G^T Q e
    if initial is None:
        step = banded.gain(error)
        at_upper, at_lower = step > upper, step < lower
        if not (at_upper.any() or at_lower.any()):
            return BoxStep(step, 0, 0)
    else:
        at_upper, at_lower = (np.asarray(initial[0], dtype=bool),
                              np.asarray(initial[1], dtype=bool) & ~np.asarray(initial[0]))
    scale = norm(gradient_target)
    # The sets are sought on the LU's solution alone while the number of samples that change
    # set falls, then on refined solutions: the LU's rounding can flip samples that sit at a
    # bound with a multiplier near 0 back and forth. A settled set is always checked refined.
    refine, changed = False, at_upper.size + 1
    for iteration in range(1, max_iterations + 1):
        fixed = at_upper | at_lower
        bounds = np.where(at_upper, upper, lower)
        factor = _factor_fixed(banded, fixed)
        step = _solve_fixed(banded, factor, fixed, error, None, bounds)
        step[fixed] = bounds[fixed]
        while True:
            if refine:
                step = _refine(banded, factor, fixed, step, gradient_target)
            multiplier = gradient_target - banded.normal_operator(step[:, None])[:, 0]
            # a free sample outside its box joins; a fixed one whose multiplier points inside
            # leaves
            next_upper = np.where(fixed, at_upper & (multiplier > 0), step > upper)
            next_lower = np.where(fixed, at_lower & (multiplier < 0), step < lower)
            settled = (np.array_equal(next_upper, at_upper)
                       and np.array_equal(next_lower, at_lower))
            if not settled or refine:
                break
            refine = True
        moved = int(np.count_nonzero(next_upper != at_upper)
                    + np.count_nonzero(next_lower != at_lower))
        refine = refine or moved >= changed
        changed = moved
        if settled:
            return BoxStep(np.clip(step, lower, upper), iteration, int(np.count_nonzero(fixed)))
        at_upper, at_lower = next_upper, next_lower
    raise ActiveSetNotSettled(f"norm-optimal (bounded): the active set did not settle in "
                              f"{max_iterations} iterations (|g| = {scale:.3g})")
