"""The norm-optimal update at any trial length, exactly, without an N x N matrix.

The update minimises ||e - G x||_Q^2 + ||x||_R^2 (x = u_{k+1} - u_k, e = e_k) for a plant
G = A^{-1} B given by its difference equation A y = B x from rest (A, B the banded lower-
triangular Toeplitz matrices of the denominator and numerator coefficients, Q and R diagonal:
scalar, per-joint or per-sample weights). Its optimality conditions, with a multiplier l for
A y = B x,

    Q y + A^T l = Q e,    R x - B^T l = f,    A y - B x = 0,

are one sparse symmetric system in (x, y, l). Ordered by time, (x_t, y_t, l_t) for t = 0..N-1,
it is banded, half-bandwidth 3 m + 2 for a plant of order m, and LAPACK's banded LU (dgbtrf,
dgbtrs) solves it in O(N m^2): the x it returns is (G^T Q G + R)^{-1} (G^T Q e + f) exactly
(f = 0 is the update, e = 0 applies the symmetric inverse that the transpose of the learning
operator needs).

Why this and not conjugate gradients: this *is* the two-pass Riccati form. Eliminating the
banded system block by block from the end of the trial is the backward Riccati pass for the
costate (l), the substitution that follows is the forward pass with state feedback; LAPACK does
both passes in compiled code instead of a Python loop over 22,501 samples, factors once per
trial length and weights, and every later update is two triangular sweeps (dgbtrs). It is
direct, so agreement with the dense Cholesky solution is a matter of rounding (~1e-12 measured),
whatever the conditioning of G^T Q G + R. Conjugate gradients on G^T Q G + R would need
~sqrt(cond) iterations per update, and cond = 1 + q ||G||^2 / r grows without bound as r is
made small to learn fast; its iterates also carry lfilter's own rounding through poles near
z = 1 (~1e-7 of the inner products at 400 us, see lifted_operator), which a 1e-9 agreement
cannot absorb.

The input is scaled by 1/||G||_inf inside the system (x = x~ / ||G||_inf) so that its three
kinds of rows are of comparable size: the 1989 effort loop's gain is ~1e-3 and its ZOH numerator
~1e-9, which left unscaled would set the LU's pivoting against the rounding.
"""

from __future__ import annotations

import dataclasses
import numbers
from typing import Optional

import numpy as np
import scipy.linalg.lapack
import scipy.signal

from .. import lifted, systems
from ..trial import ILCInputError

# Longest difference equation solved banded: the band is 3 m + 2 on either side; an impulse
# response longer than this (an FIR plant of many taps) goes to the dense path instead.
MAX_BANDED_ORDER = 64
# Frequency points on which a plant's peak gain ||G||_inf is taken (DC to Nyquist).
PEAK_GAIN_POINTS = 4096
# The default r, relative to q ||G||_inf^2 (see default_r_weight).
DEFAULT_RELATIVE_R = 0.01
# Iterative refinement of the banded solution on the normal equations (see solve).
MAX_REFINEMENTS = 6
REFINEMENT_TOLERANCE = 1e-14


@dataclasses.dataclass(frozen=True)
class CausalPlant:
    """y = (num / den) x from rest, coefficients in powers of z^-1, den[0] = 1, equal lengths.

    Attributes
    ----------
    num, den : numpy.ndarray
        The difference equation's coefficients.
    """

    num: np.ndarray
    den: np.ndarray

    @property
    def order(self) -> int:
        return self.num.size - 1

    def apply(self, series: np.ndarray) -> np.ndarray:
        """G x along axis 0 (the lifted plant's product)."""
        return scipy.signal.lfilter(self.num, self.den, series, axis=0)

    def peak_gain(self) -> float:
        """||G||_inf on ``PEAK_GAIN_POINTS`` frequencies from DC to Nyquist (inf for a pole on
        the unit circle)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            _, response = scipy.signal.freqz(self.num, self.den, worN=PEAK_GAIN_POINTS)
        magnitude = np.abs(response)
        return float(np.max(magnitude)) if np.all(np.isfinite(magnitude)) else np.inf


def causal_plant(model, sample_period: float, method: str = "zoh",
                 max_order: int = MAX_BANDED_ORDER) -> Optional[CausalPlant]:
    """The plant as a causal difference equation, or None when it is not one (a lifted matrix,
    a filter, a lead that is not a leading zero of the numerator, an order above
    ``max_order``).

    Parameters
    ----------
    model : model, float or array_like
        The forms ``lifted.plant_lifted_matrix`` takes.
    sample_period : float
        s.
    method : str, optional
        How a continuous model is discretised (default 'zoh', as the dense path).
    max_order : int, optional
        Longest difference equation accepted.

    Returns
    -------
    CausalPlant or None
    """
    model = lifted.discrete_plant(model, sample_period, method)
    if isinstance(model, numbers.Real):
        num, den = np.array([float(model)]), np.array([1.0])
    elif isinstance(model, (np.ndarray, list, tuple)):
        array = np.asarray(model, dtype=float)
        if array.ndim != 1 or array.size == 0:
            return None   # a lifted matrix: the dense path
        num, den = array, np.array([1.0])
    elif isinstance(model, systems.DiscreteTransferFunction):
        num, den, shift = model.num, model.den, model.shift
        leading = int(np.argmax(num != 0.0)) if np.any(num) else num.size
        if shift > 0:   # z^shift cancels leading zeros of the numerator, else it looks ahead
            if shift > leading:
                return None
            num, shift = num[shift:], 0
        num = np.r_[np.zeros(-shift), num]
    else:
        return None
    length = max(num.size, den.size)
    if length - 1 > max_order:
        return None
    num = np.r_[num, np.zeros(length - num.size)] / den[0]
    den = np.r_[den, np.zeros(length - den.size)] / den[0]
    return CausalPlant(num, den)


def default_r_weight(plant: CausalPlant, q_weight: float,
                     relative_r: float = DEFAULT_RELATIVE_R) -> float:
    """r = relative_r q ||G||_inf^2: the rule for the default input weight.

    For scalar weights the memory of the long-trial update contracts by r / (q |G(f)|^2 + r) at
    frequency f, so this r puts the contraction at relative_r / (1 + relative_r) (about
    relative_r) where the loop's gain peaks, and at r / (q |G|^2 + r) below it: it scales with
    the loop (the 1989 effort loop's gain is ~1e-3, Kavli's servo ~1), where an absolute r
    would learn nothing on one loop and be plain inversion on another.

    Raises
    ------
    ILCInputError
        A plant with a pole on the unit circle (infinite peak gain) or zero gain.
    """
    gain = plant.peak_gain()
    if not np.isfinite(gain) or gain <= 0.0:
        raise ILCInputError(f"norm-optimal: the plant's peak gain is {gain!r}, no default "
                            "r_weight relative to it; give r_weight")
    return float(relative_r) * float(q_weight) * gain ** 2


def norm(series: np.ndarray) -> float:
    """The 2-norm without BLAS: numpy.linalg.norm's ddot right after a LAPACK call took ~8 ms
    per 22,501 samples on the loaded 2-core machine (OpenBLAS's threads waking up)."""
    return float(np.sqrt(np.square(series).sum()))


def refine(solution: np.ndarray, correction_of, max_refinements: int = MAX_REFINEMENTS
           ) -> np.ndarray:
    """Iterative refinement: ``solution += correction_of(solution)`` (the LU's solve of the
    normal equations' residual) until the correction is below ``REFINEMENT_TOLERANCE`` of the
    solution or stops halving, at most ``max_refinements`` times."""
    previous = np.inf
    for _ in range(max_refinements):
        correction = correction_of(solution)
        solution += correction
        size = norm(correction) / max(norm(solution), np.finfo(float).tiny)
        if size < REFINEMENT_TOLERANCE or size > 0.5 * previous:
            break
        previous = size
    return solution


def put_plant_constraints(put, plant: CausalPlant, n_samples: int, input_scale: float,
                          free: Optional[np.ndarray] = None) -> None:
    """The plant's rows of the banded optimality system (unknowns (x~_t, y_t, l_t) by time):
    constraint t, sum_j a_j y_{t-j} - b_j x_{t-j} = 0, and its transpose in the y and x rows.
    ``put(rows, columns, values)`` writes into the band storage; ``free`` False marks samples
    whose x row holds x~_t = value only (no multiplier in it: ``norm_optimal_box``)."""
    times = np.arange(n_samples)
    for lag in range(plant.order + 1):
        later = times[lag:]                                 # constraint rows t >= lag
        earlier = later - lag
        a_value, b_value = plant.den[lag], -input_scale * plant.num[lag]
        put(3 * later + 2, 3 * earlier + 1, a_value)
        put(3 * earlier + 1, 3 * later + 2, a_value)
        put(3 * later + 2, 3 * earlier, b_value)
        put(3 * earlier, 3 * later + 2,
            b_value if free is None else np.where(free[earlier], b_value, 0.0))


class BandedNormOptimal:
    """The factored optimality system of one trial length and one set of diagonal weights.

    Parameters
    ----------
    plant : CausalPlant
        G.
    q_diagonal, r_diagonal : numpy.ndarray, shape (N,)
        Q and R per sample; R > 0 everywhere.

    Raises
    ------
    ILCInputError
        A weight that is not > 0 (R) or >= 0 (Q), or a singular system.
    """

    def __init__(self, plant: CausalPlant, q_diagonal: np.ndarray, r_diagonal: np.ndarray):
        q_diagonal = np.asarray(q_diagonal, dtype=float)
        r_diagonal = np.asarray(r_diagonal, dtype=float)
        if np.any(q_diagonal < 0) or not np.all(r_diagonal > 0):
            raise ILCInputError("norm-optimal (banded): needs q >= 0 and r > 0 on every sample")
        self.plant, self.q_diagonal, self.r_diagonal = plant, q_diagonal, r_diagonal
        self.n_samples = q_diagonal.size
        gain = plant.peak_gain()
        self.input_scale = 1.0 / gain if np.isfinite(gain) and gain > 0.0 else 1.0
        self.band = 3 * plant.order + 2
        self._lu, self._pivots = self._factor(q_diagonal, r_diagonal)

    def _factor(self, q_diagonal, r_diagonal):
        n, band, scale = self.n_samples, self.band, self.input_scale
        size = 3 * n
        # LAPACK band storage with room for the LU's fill: entry (i, j) at [2 band + i - j, j]
        storage = np.zeros((3 * band + 1, size))

        def put(rows, columns, values):
            storage[2 * band + rows - columns, columns] = values

        times = np.arange(n)
        put(3 * times, 3 * times, r_diagonal * scale ** 2)      # x_t row: R x
        put(3 * times + 1, 3 * times + 1, q_diagonal)           # y_t row: Q y
        put_plant_constraints(put, self.plant, n, scale)
        lu, pivots, info = scipy.linalg.lapack.dgbtrf(storage, band, band, overwrite_ab=1)
        if info != 0:
            raise ILCInputError("norm-optimal: the optimality system is singular (dgbtrf "
                                f"info {info})")
        return lu, pivots

    def _banded_solve(self, target, linear, shape) -> np.ndarray:
        rhs = np.zeros((3 * self.n_samples, shape[1]))
        if target is not None:
            rhs[1::3] = self.q_diagonal[:, None] * target
        if linear is not None:
            rhs[0::3] = self.input_scale * linear
        solution, info = scipy.linalg.lapack.dgbtrs(self._lu, self.band, self.band, rhs,
                                                    self._pivots)
        if info != 0:
            raise ILCInputError(f"norm-optimal: dgbtrs failed (info {info})")
        return self.input_scale * solution[0::3]

    def normal_operator(self, series: np.ndarray) -> np.ndarray:
        """(G^T Q G + R) x, matrix-free (two lfilter passes), on (N, k) arrays."""
        forward = self.q_diagonal[:, None] * self.plant.apply(series)
        return self.plant.apply(forward[::-1])[::-1] + self.r_diagonal[:, None] * series

    def solve(self, target: Optional[np.ndarray], linear: Optional[np.ndarray]) -> np.ndarray:
        """x = (G^T Q G + R)^{-1} (G^T Q target + linear) for (N,) or (N, k) arrays (None: 0).

        The banded LU's x is refined on the normal equations (``normal_operator``): the
        difference equation's A is as ill-conditioned as the plant's poles are close to z = 1
        (~1e6 for the 1989 loop at 400 us), which the well-conditioned G^T Q G + R is not; each
        step gains what the LU's relative error (~1e-7 there) says, until the correction stops
        shrinking or falls below ``REFINEMENT_TOLERANCE``.
        """
        given = target if target is not None else linear
        shape = (self.n_samples, int(np.prod(given.shape[1:], dtype=int)))
        target = None if target is None else np.asarray(target, dtype=float).reshape(shape)
        linear = None if linear is None else np.asarray(linear, dtype=float).reshape(shape)
        rhs = np.zeros(shape)
        if target is not None:
            rhs += self.plant.apply((self.q_diagonal[:, None] * target)[::-1])[::-1]
        if linear is not None:
            rhs += linear
        solution = refine(self._banded_solve(target, linear, shape),
                          lambda solution: self._banded_solve(
                              None, rhs - self.normal_operator(solution), shape))
        return solution.reshape(given.shape)

    def gain(self, error: np.ndarray) -> np.ndarray:
        """K e = (G^T Q G + R)^{-1} G^T Q e: the update's change of the memory."""
        return self.solve(error, None)

    def gain_transpose(self, series: np.ndarray) -> np.ndarray:
        """K^T y = Q G (G^T Q G + R)^{-1} y (the certificate's matrix-free transpose)."""
        inverse = self.solve(None, series)
        return self.q_diagonal.reshape((-1,) + (1,) * (series.ndim - 1)) * self.plant.apply(
            inverse)
