"""The norm-optimal step under box AND rate bounds, at any trial length, matrix-free: ADMM whose
x-step is the banded optimality system with a tridiagonal penalty (``norm_optimal_penalised``).

The problem of one trial and one joint is the quadratic program

    min_x ||e - G x||_Q^2 + ||x||_R^2   subject to   lower <= x <= upper,
                                                    rate_lower <= D x <= rate_upper,

x = u_{k+1} - u_k, D the first difference (the rate bound |D(u_k + x)| <= max_rate T is a bound
on D x shifted by D u_k). With H = G^T Q G + R, g = G^T Q e and C = [I; D], it is
min 1/2 x^T H x - g^T x subject to C x in a box.

Method, and why: the rate bound couples neighbouring samples, so the bounds are no longer a box
on x and the active set method of ``norm_optimal_box`` (whose every solve fixes samples) does not
apply; a dual or splitting method keeps the one exact solve we have. ADMM (the form of Stellato
et al.'s OSQP, 2020: over-relaxed, z the projection of C x on the box, y its multiplier) splits
z = C x; its x-step minimises 1/2 x^T H x - g^T x + y^T C x + rho/2 ||C x - z||^2, i.e. solves
(H + rho C^T C) x = g + C^T (rho z - y), and C^T C = I + D^T D is tridiagonal: the banded system
of the unconstrained law with R + rho (I + D^T D) in place of R, one LAPACK LU per rho, two
triangular sweeps (and a refinement) per iteration, O(N m^2), no N x N matrix. ADMM converges
for any convex QP with H positive definite, so for any r > 0 (this is why it is also the fallback
when the active set method cycles); an interior-point method would need a new factorisation per
iteration, and a dual active set method the dense C H^-1 C^T. Its rate is linear and set by rho,
which is adapted (OSQP's rule: rho times sqrt of the ratio of the relative primal and dual
residuals, refactoring when it moves by more than ``RHO_REFACTOR``). It stops when both
residuals are below ``TOLERANCE`` relative to the sizes they compare (OSQP's criterion; the
box rows and the rate rows each on their own scale, so a rate limit ~1e-3 of a box limit still
holds to 1e-10 of itself): measured 1.3e-12 of the dense QP's x (a hand-checked KKT point) at
1,000 samples in ~400 iterations, all three bounds active.

Box-only problems (the fallback) are polished: every ``POLISH_EVERY`` iterations the active set
method of ``norm_optimal_box`` is started from the sets ADMM's multipliers point at, and its
answer (exact) is taken as soon as it settles; the case that cycles from the unconstrained start
(r 1e-6 of the default, 1,000 samples) settles from ADMM's sets after 200 iterations.

Rate-bounded problems are polished exactly (``norm_optimal_rate_polish``): from ADMM's sets (at
its 50th iterate, and once as soon as both relative residuals are below ``POLISH_START``) the
equality-constrained QP with the active differences as rows is ONE banded system (a multiplier
per difference, half-bandwidth 4 m + 2), moved as the primal-dual active set method moves sets;
the step is taken only when it is a KKT point (feasible, every multiplier of the right sign), so
it is THE optimum. Measured: the 1,000-sample case (all three bounds active) in 50 ADMM
iterations and 2 polish rounds, 2.5e-14 of the dense KKT point (ADMM alone: 409 iterations,
1.3e-12). On the 1989 loop at 22,501 samples (rate bound alone, 0.5 of the unconstrained
memory's peak rate, [165.5, 143.7] N m/s) the first two trials' steps were polished at the 50th
(one: 150th) iterate in ~40-70 rounds, 2.5-19 s per joint on the loaded 2-core machine; on the
third trial joint3's polish had not settled after 38 attempts (~1,900 ADMM iterations): the
runs of active differences shift rather than grow, and the rounds' set moves (a violated row
beside a run, a run's wrong-signed multipliers) chase them. So ``NormOptimalConstrained`` still
does not offer a rate bound; ``rate_step`` raises after ``MAX_ITERATIONS`` with the residuals.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np
import scipy.linalg

from ..trial import ILCInputError
from .norm_optimal_box import ActiveSetNotSettled, bounded_step
from .norm_optimal_penalised import PenalisedBanded, difference, difference_transpose
from .norm_optimal_rate_polish import RatePolish
from .norm_optimal_solver import BandedNormOptimal

# OSQP's over-relaxation
RELAXATION = 1.6
# residuals relative to the sizes they compare, inf norms (OSQP's eps_rel)
TOLERANCE = 1e-10
# primal residual floor, relative to the largest finite bound
PRIMAL_FLOOR = 1e-13
# 300-2,500 measured at 200-1,000 samples; see the module's note on long trials
MAX_ITERATIONS = 4000
# rho is reconsidered this often, and refactored when it would move by more than this factor
ADAPT_EVERY = 25
RHO_REFACTOR = 5.0
# a box-only problem tries the active set method from ADMM's sets this often, for at most
# POLISH_ITERATIONS active-set iterations (see box_step)
POLISH_EVERY = 50
POLISH_ITERATIONS = 4
# a memory over its bounds by less than this (relative) is within them (the polish's rounding)
MEMORY_ROUNDING = 1e-11
# a rate-bounded problem is also polished once as soon as both relative residuals are below this
POLISH_START = 1e-5


@dataclasses.dataclass(frozen=True)
class StepBounds:
    """lower <= x <= upper (N values each, +-inf: none) and rate_lower <= D x <= rate_upper
    (N - 1 values each, or None: no rate bound)."""

    lower: np.ndarray
    upper: np.ndarray
    rate_lower: Optional[np.ndarray] = None
    rate_upper: Optional[np.ndarray] = None

    def __post_init__(self):
        if np.any(self.lower > self.upper) or (
                self.rate_lower is not None and np.any(self.rate_lower > self.rate_upper)):
            raise ILCInputError("norm-optimal (rate): a lower bound above its upper bound")


@dataclasses.dataclass(frozen=True)
class SplitStep:
    """One step by ADMM.

    Attributes
    ----------
    step : numpy.ndarray, shape (N,)
    iterations : int
        ADMM iterations (each two banded triangular sweeps and a refinement).
    factorisations : int
        Banded LUs (one per rho).
    active : int
        Sample and rate bounds met to the primal tolerance.
    polish_attempts : int
        Calls of the polish.
    polished : bool
        The step is the polish's (exact), not ADMM's iterate.
    """

    step: np.ndarray
    iterations: int
    factorisations: int
    active: int
    polish_attempts: int = 0
    polished: bool = False


class BandedQuadratic:
    """H = G^T Q G + R of one joint, for ``admm``."""

    def __init__(self, banded: BandedNormOptimal):
        self.banded = banded
        self.n_samples = banded.n_samples
        gain = banded.plant.peak_gain()
        gain = gain if np.isfinite(gain) else 0.0
        smallest, largest = float(banded.r_diagonal.min()), float(banded.r_diagonal.max())
        # H's spectrum lies in [r_min, q_max ||G||^2 + r_max]: rho starts at its geometric mean
        self.initial_rho = np.sqrt(smallest * (float(banded.q_diagonal.max()) * gain ** 2
                                               + largest))

    def hessian(self, series):
        return self.banded.normal_operator(series[:, None])[:, 0]

    def factor(self, sample_weight, difference_weight):
        return PenalisedBanded(self.banded, sample_weight, difference_weight)


class _TridiagonalSolve:
    def __init__(self, sample_weight, difference_weight):
        n = sample_weight.size
        bands = np.zeros((3, n))
        bands[1] = 1.0 + sample_weight
        bands[1, :-1] += difference_weight
        bands[1, 1:] += difference_weight
        bands[0, 1:] = -difference_weight
        bands[2, :-1] = -difference_weight
        self.bands = bands

    def solve(self, linear):
        return scipy.linalg.solve_banded((1, 1), self.bands, linear)


class IdentityQuadratic:
    """H = I (the nearest point, in the 2 norm, to g), for ``admm``."""

    initial_rho = 1.0

    def __init__(self, n_samples: int):
        self.n_samples = n_samples

    def hessian(self, series):
        return series

    def factor(self, sample_weight, difference_weight):
        return _TridiagonalSolve(sample_weight, difference_weight)


def _inf(series):
    return float(np.max(np.abs(series))) if series.size else 0.0


def admm(quadratic, linear: np.ndarray, bounds: StepBounds,
         tolerance: float = TOLERANCE, max_iterations: int = MAX_ITERATIONS,
         polish=None) -> SplitStep:
    """argmin 1/2 x^T H x - linear^T x over ``bounds`` (H from ``quadratic``).

    ``polish``, if given, is tried every ``POLISH_EVERY`` iterations with the bounds' sets the
    multipliers point at (at_upper, at_lower: y > 0, y < 0 on the box rows) and returns an
    exact step (a settled active set from there) or None: ADMM finds the sets long before its
    residuals are small when H is ill-conditioned.

    Raises
    ------
    ILCInputError
        No convergence within ``max_iterations`` (an infeasible rate and box, for one).
    """
    n = quadratic.n_samples
    rated = bounds.rate_lower is not None and n > 1
    lower = np.concatenate((bounds.lower, bounds.rate_lower if rated else []))
    upper = np.concatenate((bounds.upper, bounds.rate_upper if rated else []))
    bounded = np.isfinite(lower) | np.isfinite(upper)

    def block_floor(block):
        finite = np.concatenate((np.abs(lower[block][np.isfinite(lower[block])]),
                                 np.abs(upper[block][np.isfinite(upper[block])]), [0.0]))
        return PRIMAL_FLOOR * float(finite.max())
    # the box rows and the rate rows are judged each on its own scale: a rate limit is ~1e-3
    # of a box limit at 400 us, and must hold to its own 1e-10
    blocks = (slice(0, n), slice(n, None)) if rated else (slice(0, n),)
    floors = [block_floor(block) for block in blocks]

    def primal_met(image, slack):
        met = True
        for block, floor in zip(blocks, floors):
            residual = _inf(image[block] - slack[block])
            met &= residual <= floor + tolerance * max(_inf(image[block]), _inf(slack[block]))
        return met

    def constrained(series):
        if not rated:
            return series
        return np.concatenate((series, difference(series)))

    def constrained_transpose(values):
        result = values[:n].copy()
        if rated:
            result += difference_transpose(values[n:])
        return result

    def factor(rho):
        # rows with no bound carry no penalty: their multiplier stays 0
        weights = np.where(bounded, rho, 0.0)
        return quadratic.factor(weights[:n], weights[n:] if rated else np.zeros(max(n - 1, 0)))

    rho = quadratic.initial_rho
    system, factorisations = factor(rho), 1
    step = system.solve(linear)          # a first step (then z its projection)
    image = constrained(step)
    slack = np.clip(image, lower, upper)
    multiplier = np.zeros_like(image)
    gradient_size = _inf(linear)
    polish_attempts, polished_loose = 0, False
    for iteration in range(1, max_iterations + 1):
        weights = np.where(bounded, rho, 0.0)
        step = system.solve(linear + constrained_transpose(weights * slack - multiplier))
        image = constrained(step)
        relaxed = RELAXATION * image + (1.0 - RELAXATION) * slack
        slack_next = np.where(bounded, np.clip(relaxed + multiplier / rho, lower, upper),
                              relaxed)
        multiplier = multiplier + weights * (relaxed - slack_next)
        slack = slack_next
        primal = _inf(image - slack)
        curvature, pull = quadratic.hessian(step), constrained_transpose(multiplier)
        dual = _inf(curvature - linear + pull)
        primal_scale = max(_inf(image), _inf(slack))
        dual_scale = max(_inf(curvature), _inf(pull), gradient_size)
        if primal_met(image, slack) and dual <= tolerance * dual_scale:
            if not rated:      # a clip of a box-only step changes nothing else
                step = np.clip(step, bounds.lower, bounds.upper)
                image = constrained(step)
            near = max(floors) + tolerance * primal_scale
            active = int(np.count_nonzero((image <= lower + near) | (image >= upper - near)))
            return SplitStep(step, iteration, factorisations, active, polish_attempts)
        loose = (primal <= POLISH_START * primal_scale and dual <= POLISH_START * dual_scale)
        if polish is not None and (iteration % POLISH_EVERY == 0
                                   or (rated and loose and not polished_loose)):
            polished_loose = polished_loose or loose
            polish_attempts += 1
            polished = polish(multiplier > 0, multiplier < 0)
            if polished is not None:
                return SplitStep(polished.step, iteration, factorisations + polished.iterations,
                                 polished.active, polish_attempts, True)
        if iteration % ADAPT_EVERY == 0 and primal_scale > 0 and dual_scale > 0 and dual > 0:
            ratio = np.sqrt((primal / primal_scale) / (dual / dual_scale))
            if ratio > RHO_REFACTOR or ratio < 1.0 / RHO_REFACTOR:
                rho *= ratio
                system, factorisations = factor(rho), factorisations + 1
    raise ILCInputError(f"norm-optimal (rate): ADMM did not converge in {max_iterations} "
                        f"iterations (primal residual {primal:.3g}, dual {dual:.3g}; bounds "
                        "that no step can meet?)")


def rate_step(banded: BandedNormOptimal, error: np.ndarray, bounds: StepBounds) -> SplitStep:
    """argmin ||e - G x||_Q^2 + ||x||_R^2 over ``bounds``, for one joint."""
    error = np.asarray(error, dtype=float)
    gradient_target = banded.plant.apply((banded.q_diagonal * error)[::-1])[::-1]  # G^T Q e
    polish = RatePolish(banded, error, bounds) if bounds.rate_lower is not None else None
    return admm(BandedQuadratic(banded), gradient_target, bounds, polish=polish)


def box_step(banded: BandedNormOptimal, error: np.ndarray, lower: np.ndarray,
             upper: np.ndarray) -> SplitStep:
    """argmin ||e - G x||_Q^2 + ||x||_R^2 over lower <= x <= upper by ADMM, polished by the
    active set method warm-started from ADMM's sets (the fallback where that method, started
    from the unconstrained step, does not settle). The step is the active set method's (exact)
    when a warm start settles, else ADMM's to ``TOLERANCE``."""
    error = np.asarray(error, dtype=float)
    gradient_target = banded.plant.apply((banded.q_diagonal * error)[::-1])[::-1]

    def polish(at_upper, at_lower):
        try:
            return bounded_step(banded, error, lower, upper, initial=(at_upper, at_lower),
                                max_iterations=POLISH_ITERATIONS)
        except ActiveSetNotSettled:
            return None
    return admm(BandedQuadratic(banded), gradient_target, StepBounds(lower, upper),
                polish=polish)


def nearest_memory(memory: np.ndarray, max_abs: float, rate_limit: float) -> np.ndarray:
    """The memory nearest (2 norm) to ``memory`` with |v| <= max_abs and |D v| <= rate_limit
    (rate_limit = max_rate T); the memory itself when it meets both."""
    memory = np.asarray(memory, dtype=float)
    rates = difference(memory)
    # a memory the polish left on a bound to its rounding (FEASIBILITY) meets it
    if (np.all(np.abs(memory) <= max_abs * (1 + MEMORY_ROUNDING))
            and np.all(np.abs(rates) <= rate_limit * (1 + MEMORY_ROUNDING))):
        return memory
    n = memory.size
    bounds = StepBounds(np.full(n, -max_abs), np.full(n, max_abs),
                        np.full(n - 1, -rate_limit), np.full(n - 1, rate_limit))
    return admm(IdentityQuadratic(n), memory, bounds).step


def rate_bounds(memory: np.ndarray, max_abs: float, max_change: float,
                rate_limit: float) -> StepBounds:
    """The allowed steps x of one joint with a rate bound (rate_limit = max_rate T):
    |u + x| <= max_abs, |D(u + x)| <= rate_limit, and |u + x - c| <= max_change, c the nearest
    memory within max_abs and rate_limit (u itself when it is within them)."""
    centre = nearest_memory(memory, max_abs, rate_limit)
    lower = np.maximum(-max_abs - memory, centre - memory - max_change)
    upper = np.minimum(max_abs - memory, centre - memory + max_change)
    rates = difference(memory)
    return StepBounds(np.minimum(lower, upper), upper, -rate_limit - rates, rate_limit - rates)
