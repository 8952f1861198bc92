"""The lifted trial-to-trial map without its matrix: T = M - L P as a scipy LinearOperator.

``lifted.trial_map`` builds T as a dense N x N matrix: 4 GB for the 22,501 samples of the 1989
trial. Here T is applied to a trial vector instead, by the very code the update runs
(``Filter.apply``: FFT-free FIR correlation, lfilter, sosfiltfilt, each O(N)), with the plant
applied by lfilter of its zero-order-hold equivalent from rest (its lifted matrix is the
Toeplitz matrix of that impulse response). The transpose, which the singular values need,
mirrors each step: a causal filter's transpose is the same filter run backwards in time, a
padding's transpose folds the padded samples back onto the record, an initial state held at
u[0] becomes one inner product added to the first sample. Every transpose is checked against
its forward map (<T x, y> = <x, T^T y> for random x, y) when the operator is built.

Figures (``lifted_figures``):

* ``structure`` 'lower_triangular' when every part is causal (causal IIR, FIR with no future
  taps and 'constant' or 'zero' padding, delays, ZOH plants without lead): the eigenvalues of a
  triangular matrix are its diagonal, so the spectral radius is max |diag T| exactly (the
  start-of-trial effects of these filters, a held first sample or a steady initial state, only
  ever add to column 0, so diag T is T[0, 0] then T[1, 1] repeated; two products give it);
* 'full' otherwise (zero-phase or non-causal filters): spectral radius by ARPACK (``eigs``) on
  long trials, by dense LAPACK eigenvalues of the applied identity up to
  ``DENSE_EIGENVALUE_LIMIT`` samples;
* sigma_max by Golub-Kahan-Lanczos bidiagonalisation either way (``spectral_norm``: why not svds).

Filters this module does not know get their transpose from their dense lifted matrix, up to
``DENSE_FALLBACK_SAMPLES``, or from an ``apply_transpose(series, sample_period)`` method.
"""

from __future__ import annotations

import dataclasses
import numbers
from typing import Callable, Optional

import numpy as np
import scipy.signal
import scipy.sparse
import scipy.sparse.linalg

from . import filters, lifted, spectral_norm, systems
from .trial import ILCInputError

Map = Callable[[np.ndarray], np.ndarray]
DENSE_FALLBACK_SAMPLES = 4000     # an unknown filter's lifted matrix: 128 MB at this length
# A non-triangular map's eigenvalues are computed dense (LAPACK, backward stable) up to this
# length, by ARPACK above: on a strongly non-normal map (Kavli's extended arm: eigenvalue
# condition numbers ~7e11) ARPACK's larger backward error moves the radius by ~1e-2.
DENSE_EIGENVALUE_LIMIT = 1000
EIGS_TOLERANCE = 1e-12
# ARPACK's budget: this many samples x products (~7 s at 22,501 samples here), at least
# EIGS_MIN_PRODUCTS products
EIGS_SAMPLE_PRODUCTS = 70_000_000
EIGS_MIN_PRODUCTS = 3000
# A map is taken as symmetric when T x and T^T x agree to this (relative) on every probe;
# norm-optimal's banded solves are refined to ~1e-12, a non-symmetric map misses by O(1).
SYMMETRY_TOLERANCE = 1e-9
SYMMETRY_PROBES = 2
# A wrong transpose misses by O(1); lfilter's own rounding through poles near z = 1 (a 400 us
# loop) reaches 1e-7 of the inner products on random trials, in the dense matrices alike.
_ADJOINT_TOLERANCE = 1e-6


class LiftedUnavailable(ILCInputError):
    """The lifted test cannot be run for this law at this trial length (said why)."""


@dataclasses.dataclass(frozen=True)
class TrialOperator:
    """A linear map on trial vectors (N,) or (N, k), matrix-free.

    Attributes
    ----------
    n_samples : int
        N.
    forward, transpose : callable
        x -> A x and y -> A^T y on (N,) or (N, k) arrays.
    lower_triangular : bool
        True when A is lower triangular (causal); then ``diagonal`` gives its exact diagonal.
    diagonal : callable or None
        () -> diag(A), (N,).
    """

    n_samples: int
    forward: Map
    transpose: Map
    lower_triangular: bool
    diagonal: Optional[Callable[[], np.ndarray]] = None

    def linear_operator(self) -> scipy.sparse.linalg.LinearOperator:
        """The map as a ``scipy.sparse.linalg.LinearOperator`` (for ARPACK and friends)."""
        return scipy.sparse.linalg.LinearOperator((self.n_samples, self.n_samples),
                                                  matvec=self.forward, rmatvec=self.transpose,
                                                  matmat=self.forward, rmatmat=self.transpose,
                                                  dtype=float)


@dataclasses.dataclass(frozen=True)
class LiftedFigures:
    """The finite-trial test's figures of one trial map, and how each was computed.

    Attributes
    ----------
    n_samples : int
        N.
    spectral_radius : float or None
        rho(T) (< 1: converges); None when not determined (``spectral_radius_method`` says why).
    max_singular_value : float
        sigma_max(T) (< 1: monotone in the 2-norm); bounds rho.
    structure : str
        'lower_triangular' or 'full'.
    spectral_radius_method, singular_value_method : str
        How the two were computed.
    lanczos_steps : int or None
        Steps of the Lanczos bidiagonalisation, when it ran.
    """

    n_samples: int
    spectral_radius: Optional[float]   # None: not determined (said in spectral_radius_method)
    max_singular_value: float
    structure: str                  # 'lower_triangular' or 'full'
    # 'diagonal (exact)', 'dense eigenvalues (LAPACK)', 'eigs (ARPACK)' or 'dense'
    spectral_radius_method: str
    singular_value_method: str      # 'Lanczos bidiagonalisation' or 'dense'
    lanczos_steps: Optional[int] = None   # how many steps sigma_max took (two products each)


def _reverse(series: np.ndarray) -> np.ndarray:
    return series[::-1]


def _probed_diagonal(forward: Map, n_samples: int) -> Callable[[], np.ndarray]:
    def diagonal() -> np.ndarray:
        probes = np.zeros((n_samples, min(n_samples, 2)))
        probes[0, 0] = 1.0
        if n_samples > 1:
            probes[1, 1] = 1.0
        columns = forward(probes)
        tail = np.full(n_samples - 1, columns[1, 1]) if n_samples > 1 else np.zeros(0)
        return np.r_[columns[0, 0], tail]
    return diagonal


def _operator(n_samples: int, forward: Map, transpose: Map, lower: bool) -> TrialOperator:
    return TrialOperator(n_samples, forward, transpose, lower,
                         _probed_diagonal(forward, n_samples) if lower else None)


# ------------------------------------------------------------------------- filters
def _padding_transpose(n_samples: int, before: int, after: int, padding: str) -> Map:
    """Transpose of padding.pad_series(x, before, after, padding): padded record -> record."""
    index = np.arange(n_samples)
    outside = np.r_[np.arange(before), np.arange(before + n_samples, before + n_samples + after)]
    widths = (before, after)
    # which record samples each padded sample copies (numpy's pad modes, as pad_series uses them)
    sources = {"zero": [],
               "constant": [(np.pad(index, widths, mode="edge"), 1.0)],
               "reflect": [(np.pad(index, widths, mode="reflect", reflect_type="even"), 1.0)],
               "periodic": [(np.pad(index, widths, mode="wrap"), 1.0)],
               # u[-k] = 2 u[0] - u[k]: twice the edge sample minus the mirrored one
               "reflect_odd": [(np.pad(index, widths, mode="edge"), 2.0),
                               (np.pad(index, widths, mode="reflect", reflect_type="even"),
                                -1.0)]}[padding]

    def transpose(padded: np.ndarray) -> np.ndarray:
        record = padded[before: before + n_samples].copy()
        for source, weight in sources:
            np.add.at(record, source[outside], weight * padded[outside])
        return record
    return transpose


def _fir_transpose(fir: filters.FIR, n_samples: int) -> Map:
    taps, origin = fir.taps, fir.origin
    before, after = taps.size - 1 - origin, origin
    unpad = _padding_transpose(n_samples, before, after, fir.padding)
    hold = fir.end == "hold" and origin > 0

    def transpose(series: np.ndarray) -> np.ndarray:
        held = series.copy()
        if hold:  # the held outputs all copied output N - origin - 1
            held[n_samples - origin - 1] += held[n_samples - origin:].sum(axis=0)
            held[n_samples - origin:] = 0.0
        # forward: y[n] = sum_j taps[L-1-j] padded[n+j]; transpose: correlate the zero-extended
        # outputs with the taps in their own order
        extended = np.pad(held, [(taps.size - 1, taps.size - 1)] + [(0, 0)] * (held.ndim - 1))
        correlated = scipy.signal.correlate(extended, taps.reshape((-1,) + (1,) * (held.ndim - 1)),
                                            mode="valid")
        return unpad(correlated)
    return transpose


def _causal_pass_transpose(b, a, initial_response: Optional[np.ndarray]) -> Map:
    """Transpose of y = lfilter(b, a, x) + initial_response * x[0] (a steady initial state)."""
    def transpose(series: np.ndarray) -> np.ndarray:
        out = _reverse(scipy.signal.lfilter(b, a, _reverse(series), axis=0)).copy()
        if initial_response is not None:
            # not BLAS: see spectral_norm
            out[0] += np.einsum("i,i...->...", initial_response, series)
        return out
    return transpose


def _causal_iir_transpose(item: filters.CausalIIR, n_samples: int, period: float) -> Map:
    b, a = item.coefficients(period)
    if item.initial == "zero" or max(len(a), len(b)) == 1:
        return _causal_pass_transpose(b, a, None)
    # the past held at u[0]: lfilter from the steady state scaled by u[0] (as CausalIIR does)
    free = scipy.signal.lfilter(b, a, np.zeros(n_samples), zi=scipy.signal.lfilter_zi(b, a))[0]
    return _causal_pass_transpose(b, a, free)


def _zero_phase_transpose(item: filters.ZeroPhaseIIR, n_samples: int, period: float) -> Map:
    b, a = item.coefficients(period)
    sos = item.sos(period)
    # the pad length ZeroPhaseIIR._apply uses
    pad = item.pad_length if item.pad_length is not None else filters._default_pad_length(b, a)
    if item.pad_length is None and item.padding in ("reflect", "reflect_odd"):
        pad = min(pad, n_samples - 1)
    length = n_samples + 2 * pad
    unpad = _padding_transpose(n_samples, pad, pad, item.padding)
    # sosfiltfilt starts each pass from the steady state scaled by that pass's first input
    free = scipy.signal.sosfilt(sos, np.zeros(length), zi=scipy.signal.sosfilt_zi(sos))[0]

    def pass_transpose(series):
        out = _reverse(scipy.signal.sosfilt(sos, _reverse(series), axis=0)).copy()
        out[0] += np.einsum("i,i...->...", free, series)
        return out

    def transpose(series: np.ndarray) -> np.ndarray:
        embedded = np.zeros((length,) + series.shape[1:])
        embedded[pad: pad + n_samples] = series
        # forward: reverse(pass(reverse(pass(padded)))); transpose: pass^T reverse pass^T reverse
        return unpad(pass_transpose(_reverse(pass_transpose(_reverse(embedded)))))
    return transpose


def _derivative_transpose(n_samples: int, period: float) -> Map:
    if n_samples < 2:
        raise ILCInputError("a numerical derivative needs at least 2 samples")
    matrix = scipy.sparse.diags([np.full(n_samples - 1, -0.5 / period),
                                 np.full(n_samples - 1, 0.5 / period)],
                                [-1, 1], format="lil")
    matrix[0, 0], matrix[0, 1] = -1.0 / period, 1.0 / period
    (matrix[n_samples - 1, n_samples - 2],
     matrix[n_samples - 1, n_samples - 1]) = -1.0 / period, 1.0 / period
    transposed = matrix.T.tocsr()
    return lambda series: transposed @ series


def _integral_transpose(period: float) -> Map:
    def transpose(series: np.ndarray) -> np.ndarray:
        tail = _reverse(np.cumsum(_reverse(series), axis=0))   # sum over n >= m
        out = period * tail - 0.5 * period * series
        out[0] = 0.5 * period * (tail[0] - series[0])
        return out
    return transpose


def filter_operator(obj, n_samples: int, sample_period: float) -> TrialOperator:
    """The lifted map of a law filter, applied exactly as the update applies it.

    Parameters
    ----------
    obj : filter
        Anything ``filters.as_filter`` takes.
    n_samples : int
        N.
    sample_period : float
        s.

    Returns
    -------
    TrialOperator
    """
    item = filters.as_filter(obj)
    period = systems.check_sample_period(sample_period)
    n_samples = filters.check_n_samples(n_samples)

    def forward(series):
        return item.apply(series, period)

    if isinstance(item, filters.Gain):
        return _operator(n_samples, forward, lambda series: item.value * series, True)
    if isinstance(item, (filters.Cascade, filters.ParallelSum)):
        parts = [filter_operator(part, n_samples, period) for part in item.filters]
        lower = all(part.lower_triangular for part in parts)
        if isinstance(item, filters.Cascade):
            def transpose(series):
                for part in reversed(parts):
                    series = part.transpose(series)
                return series
        else:
            def transpose(series):
                return sum(part.transpose(series) for part in parts)
        return _operator(n_samples, forward, transpose, lower)
    if isinstance(item, filters.TimeLead):
        return filter_operator(item.fir(period), n_samples, period)
    if isinstance(item, filters.FIR):
        causal = item.origin == 0 and (item.taps.size == 1 or item.padding in ("constant", "zero"))
        return _operator(n_samples, forward, _fir_transpose(item, n_samples), causal)
    if isinstance(item, filters.CausalIIR):
        return _operator(n_samples, forward, _causal_iir_transpose(item, n_samples, period), True)
    if isinstance(item, filters.ZeroPhaseIIR):
        return _operator(n_samples, forward, _zero_phase_transpose(item, n_samples, period), False)
    if isinstance(item, filters.Derivative):
        return _operator(n_samples, forward, _derivative_transpose(n_samples, period), False)
    if isinstance(item, filters.CumulativeIntegral):
        return _operator(n_samples, forward, _integral_transpose(period), True)
    own = getattr(item, "apply_transpose", None)
    if callable(own):
        return _operator(n_samples, forward, lambda series: own(series, period), False)
    if n_samples > DENSE_FALLBACK_SAMPLES:
        raise LiftedUnavailable(f"{type(item).__name__} has no matrix-free transpose: its lifted "
                                f"test is limited to {DENSE_FALLBACK_SAMPLES} samples (dense), "
                                f"the trial has {n_samples}")
    matrix = item.lifted_matrix(n_samples, period)
    return _operator(n_samples, forward, lambda series: matrix.T @ series, False)


# ------------------------------------------------------------------------- plants
def _discrete_plant(model: systems.DiscreteTransferFunction, n_samples: int) -> TrialOperator:
    num, den, shift = model.num, model.den, model.shift

    def forward(series):
        # z^shift: the first outputs read inputs up to shift samples ahead (zero past the end)
        if shift >= 0:
            extended = np.concatenate([series, np.zeros((shift,) + series.shape[1:])])
            return scipy.signal.lfilter(num, den, extended, axis=0)[shift: shift + n_samples]
        out = np.zeros_like(series)
        out[-shift:] = scipy.signal.lfilter(num, den, series[: n_samples + shift], axis=0)
        return out

    # a Toeplitz matrix is persymmetric: its transpose is the same map on the time-reversed trial
    return _operator(n_samples, forward, lambda series: _reverse(forward(_reverse(series))),
                     shift <= 0)


def plant_operator(model, n_samples: int, sample_period: float,
                   method: str = "zoh") -> TrialOperator:
    """The lifted map of a plant, from rest.

    Parameters
    ----------
    model : model, Filter, float or array_like
        The forms ``lifted.plant_lifted_matrix`` takes.
    n_samples : int
        N.
    sample_period : float
        s.
    method : str, optional
        How a continuous model is discretised (default 'zoh').

    Returns
    -------
    TrialOperator
    """
    n_samples = filters.check_n_samples(n_samples)
    period = systems.check_sample_period(sample_period)
    model = lifted.discrete_plant(model, period, method)
    if isinstance(model, systems.DiscreteTransferFunction):
        return _discrete_plant(model, n_samples)
    if isinstance(model, filters.Filter):
        return filter_operator(model, n_samples, period)
    if isinstance(model, numbers.Real):
        gain = float(model)
        return _operator(n_samples, lambda series: gain * series, lambda series: gain * series,
                         True)
    array = np.asarray(model, dtype=float)
    if array.ndim == 2:
        matrix = lifted.plant_lifted_matrix(array, n_samples, period)
        return TrialOperator(n_samples, lambda series: matrix @ series,
                             lambda series: matrix.T @ series, not np.any(np.triu(matrix, 1)),
                             lambda: np.diag(matrix).copy())
    if array.ndim != 1 or array.size == 0 or not np.all(np.isfinite(array)):
        raise ILCInputError(f"plant: expected a finite impulse response or a {n_samples} x "
                            f"{n_samples} lifted matrix, got shape {array.shape}")
    impulse = array[:n_samples]

    def convolve(series):
        kernel = impulse.reshape((-1,) + (1,) * (series.ndim - 1))
        return scipy.signal.oaconvolve(series, kernel, axes=0)[:n_samples]
    return _operator(n_samples, convolve, lambda series: _reverse(convolve(_reverse(series))),
                     True)


# ------------------------------------------------------------------------- the trial map
def _check_transpose(operator: TrialOperator, what: str) -> None:
    """<A x, y> = <x, A^T y> for random x, y: a transpose written here must follow its filter's
    apply. Each part is checked on its own (the trial map M - L P can cancel to far below the
    rounding of its parts)."""
    rng = np.random.default_rng(0)
    x, y = rng.standard_normal(operator.n_samples), rng.standard_normal(operator.n_samples)
    forward, transpose = operator.forward(x), operator.transpose(y)
    scale = (np.linalg.norm(forward) * np.linalg.norm(y)
             + np.linalg.norm(x) * np.linalg.norm(transpose))
    if abs(forward @ y - x @ transpose) > _ADJOINT_TOLERANCE * max(scale, np.finfo(float).tiny):
        raise LiftedUnavailable(f"the matrix-free transpose of the {what} disagrees with its "
                                f"forward map (<Ax, y> = {forward @ y!r}, <x, A'y> = "
                                f"{x @ transpose!r}): its apply changed without its transpose in "
                                "lifted_operator")


def trial_map_operator(memory_filter, learning_filter, plant, n_samples: int, sample_period: float,
                       method: str = "zoh") -> TrialOperator:
    """T = lifted(memory_filter) - lifted(learning_filter) lifted(plant), matrix-free.

    Parameters
    ----------
    memory_filter, learning_filter : filter
        M and L (anything ``filters.as_filter`` takes).
    plant : model or array_like
        P (the forms ``plant_operator`` takes).
    n_samples : int
        N.
    sample_period : float
        s.
    method : str, optional
        How a continuous plant is discretised (default 'zoh').

    Returns
    -------
    TrialOperator

    Raises
    ------
    ILCInputError
        A part whose transpose does not match its forward map.
    """
    memory = filter_operator(memory_filter, n_samples, sample_period)
    learning = filter_operator(learning_filter, n_samples, sample_period)
    plant_map = plant_operator(plant, n_samples, sample_period, method)
    for part, what in ((memory, "memory filter"), (learning, "learning filter"),
                       (plant_map, "plant")):
        _check_transpose(part, what)

    def forward(series):
        return memory.forward(series) - learning.forward(plant_map.forward(series))

    def transpose(series):
        return memory.transpose(series) - plant_map.transpose(learning.transpose(series))

    lower = memory.lower_triangular and learning.lower_triangular and plant_map.lower_triangular
    # diag(A B) = diag(A) diag(B) for lower-triangular A and B
    diagonal = ((lambda: memory.diagonal() - learning.diagonal() * plant_map.diagonal())
                if lower else None)
    return TrialOperator(int(n_samples), forward, transpose, lower, diagonal)


def _largest_eigenvalue_magnitude(operator: TrialOperator):
    """(max |eigenvalue| or None, how): ARPACK within a budget of products. A long non-triangular
    map's largest eigenvalues crowd (a zero-phase beta at 22,501 samples: no convergence in 10^4
    products, at 5,000 in ~200); then the radius is left undetermined (sigma_max bounds it)."""
    n_samples = operator.n_samples
    linear = scipy.sparse.linalg.LinearOperator((n_samples,) * 2, matvec=operator.forward,
                                                dtype=float)
    ncv = min(n_samples - 1, 100)
    # products are O(N): a time budget
    budget = max(EIGS_MIN_PRODUCTS, EIGS_SAMPLE_PRODUCTS // n_samples)
    # ARPACK's own start is not seeded
    start = np.random.default_rng(0).standard_normal(n_samples)
    try:
        values = scipy.sparse.linalg.eigs(linear, k=1, which="LM", tol=EIGS_TOLERANCE,
                                          return_eigenvectors=False, ncv=ncv,
                                          maxiter=max(1, budget // (ncv - 1)), v0=start)
    except scipy.sparse.linalg.ArpackNoConvergence:
        return None, (f"eigs (ARPACK) did not converge within {budget} products: the largest "
                      f"eigenvalues of this {n_samples}-sample map crowd; rho <= sigma_max")
    return float(np.max(np.abs(values))), "eigs (ARPACK)"


def is_symmetric(operator: TrialOperator) -> bool:
    """Whether T = T^T, probed: (T - T^T) x = 0 for random x only if T - T^T = 0 (with
    probability 1). Norm-optimal's T = I - q G (G^T q G + R)^{-1} G^T on its own model is
    symmetric; ARPACK on it crowds (its eigenvalues pile up near 1) and took minutes at
    22,501 samples, where Lanczos' sigma_max is the radius."""
    rng = np.random.default_rng(1)
    for _ in range(SYMMETRY_PROBES):
        probe = rng.standard_normal(operator.n_samples)
        forward = operator.forward(probe)
        scale = float(np.linalg.norm(forward)) + float(np.linalg.norm(probe))
        if np.linalg.norm(forward - operator.transpose(probe)) > SYMMETRY_TOLERANCE * scale:
            return False
    return True


def _largest_singular_value(operator: TrialOperator):
    estimate = spectral_norm.largest_singular_value(operator.forward, operator.transpose,
                                                    operator.n_samples)
    method = "Lanczos bidiagonalisation"
    if not estimate.converged:
        method += (" (stopped at its step limit, last relative growth "
                   f"{estimate.relative_change:.1e})")
    return estimate.value, method, estimate.steps


def lifted_figures(operator: TrialOperator,
                   dense_eigenvalue_limit: int = DENSE_EIGENVALUE_LIMIT) -> LiftedFigures:
    """Spectral radius and largest singular value of ``operator``, and how they were computed.

    Parameters
    ----------
    operator : TrialOperator
        The map.
    dense_eigenvalue_limit : int, optional
        Up to this N a full map's eigenvalues are computed densely, ARPACK above.

    Returns
    -------
    LiftedFigures
    """
    n_samples = operator.n_samples
    structure = "lower_triangular" if operator.lower_triangular else "full"
    if n_samples <= 3:  # ARPACK and Lanczos need room; a three-sample trial is cheap dense
        matrix = operator.forward(np.eye(n_samples))
        return LiftedFigures(n_samples, lifted.spectral_radius(matrix),
                             lifted.max_singular_value(matrix), structure, "dense", "dense")
    symmetric = False
    if operator.lower_triangular:
        radius, radius_method = float(np.max(np.abs(operator.diagonal()))), "diagonal (exact)"
    elif n_samples <= dense_eigenvalue_limit:
        radius = lifted.spectral_radius(operator.forward(np.eye(n_samples)))
        radius_method = "dense eigenvalues (LAPACK)"
    elif is_symmetric(operator):
        symmetric = True
    else:
        radius, radius_method = _largest_eigenvalue_magnitude(operator)
    sigma, sigma_method, steps = _largest_singular_value(operator)
    if symmetric:
        # a symmetric map's eigenvalues are its singular values up to sign: rho = sigma_max
        radius = sigma
        radius_method = ("sigma_max (a symmetric map: T x = T^T x on random probes to "
                         f"{SYMMETRY_TOLERANCE:g})")
    return LiftedFigures(n_samples, radius, sigma, structure, radius_method, sigma_method, steps)


def trial_map_figures(memory_filter, learning_filter, plant, n_samples: int, sample_period: float,
                      method: str = "zoh",
                      dense_eigenvalue_limit: int = DENSE_EIGENVALUE_LIMIT) -> LiftedFigures:
    """``lifted_figures`` of ``trial_map_operator(memory_filter, learning_filter, plant,
    n_samples, sample_period, method)``: the finite-trial test of one (joint, model).

    Returns
    -------
    LiftedFigures
    """
    return lifted_figures(trial_map_operator(memory_filter, learning_filter, plant, n_samples,
                                             sample_period, method), dense_eigenvalue_limit)
