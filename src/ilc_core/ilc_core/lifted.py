"""Lifted (trial-as-one-vector) matrices: the exact finite-trial operators.

A trial of N samples is a vector; a linear filter or plant is an N x N matrix. The
trial-to-trial map of a law u_{k+1} = M u_k + L s_k with s_k = (...) - P u_k is

    T = lifted(M) - lifted(L) @ lifted(P),

its spectral radius says whether the iteration converges at all, its largest singular
value whether it converges monotonically in the 2-norm. Plants are physical systems with
zero input before the trial (zero initial state), so their lifted matrix is the Toeplitz
matrix of the impulse response with nothing folded in from outside the record; filters
carry their own edge policy (see ``filters``).
"""

from __future__ import annotations

import numbers

import numpy as np
import scipy.linalg
import scipy.sparse.linalg

from . import filters, systems
from .trial import ILCInputError

# Dense SVD up to this size; above it ARPACK (svds) for the largest singular value only.
_DENSE_SVD_LIMIT = 600


def toeplitz_from_impulse(impulse_response, n_samples: int, anticausal=()) -> np.ndarray:
    """Lower-triangular Toeplitz matrix of h[0..] plus optional anticausal taps h[-1], h[-2], ...

    Parameters
    ----------
    impulse_response : array_like
        h[0], h[1], ... (truncated or zero-filled to ``n_samples``).
    n_samples : int
        N.
    anticausal : array_like, optional
        Taps at lags -shift .. -1, as ``DiscreteTransferFunction.anticausal_taps`` gives them.

    Returns
    -------
    numpy.ndarray, shape (N, N)
    """
    n_samples = filters.check_n_samples(n_samples)
    impulse = np.asarray(impulse_response, dtype=float).ravel()
    column = np.zeros(n_samples)
    column[: min(n_samples, impulse.size)] = impulse[:n_samples]
    row = np.zeros(n_samples)
    row[0] = column[0]
    anticausal = np.asarray(anticausal, dtype=float).ravel()
    # anticausal[j] is the tap at lag -(shift - j); reorder to lags -1, -2, ...
    for lag_index, value in enumerate(anticausal[::-1], start=1):
        if lag_index < n_samples:
            row[lag_index] = value
    return scipy.linalg.toeplitz(column, row)


def discrete_plant(model, sample_period: float, method: str = "zoh"):
    """A transfer function or FIR filter as a DiscreteTransferFunction at the trial's sample period
    (checked); every other form of a plant is returned as it is."""
    if isinstance(model, systems.TransferFunction):
        model = model.discretize(sample_period, method)
    if isinstance(model, systems.FIRFilter):
        model = model.to_transfer_function()
    if isinstance(model, systems.DiscreteTransferFunction) and not np.isclose(
            model.sample_period, sample_period, rtol=1e-9, atol=0):
        raise ILCInputError(f"plant is defined at {model.sample_period} s, trial sampled at "
                            f"{sample_period} s")
    return model


def plant_lifted_matrix(model, n_samples, sample_period, method: str = "zoh") -> np.ndarray:
    """Lifted matrix of a plant: TransferFunction (discretised by ``method``, default ZOH,
    the exact equivalent for a sampled, piecewise-constant input), DiscreteTransferFunction,
    systems.FIRFilter, a 1-D impulse response (lag 0 first), an N x N matrix, or a Filter.

    Parameters
    ----------
    model : model, Filter, float or array_like
        The plant, in one of the forms above.
    n_samples : int
        N.
    sample_period : float
        s; a discrete model must be defined at it.
    method : str, optional
        How a continuous model is discretised (default 'zoh').

    Returns
    -------
    numpy.ndarray, shape (N, N)
        G with y = G u on a trial from rest.

    Raises
    ------
    ILCInputError
        Another sample period, non-finite values, or a matrix of the wrong shape.
    """
    n_samples = filters.check_n_samples(n_samples)
    period = systems.check_sample_period(sample_period)
    model = discrete_plant(model, period, method)
    if isinstance(model, systems.DiscreteTransferFunction):
        return toeplitz_from_impulse(model.impulse_response(n_samples), n_samples,
                                     model.anticausal_taps())
    if isinstance(model, filters.Filter):
        return model.lifted_matrix(n_samples, period)
    if isinstance(model, numbers.Real):
        return float(model) * np.eye(n_samples)
    array = np.asarray(model, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ILCInputError("plant: contains NaN or infinite values")
    if array.ndim == 1:
        return toeplitz_from_impulse(array, n_samples)
    if array.shape == (n_samples, n_samples):
        return array
    raise ILCInputError(
        f"plant: expected an impulse response or a {n_samples} x {n_samples} lifted matrix, got "
        f"shape {array.shape}")


def filter_lifted_matrix(obj, n_samples, sample_period) -> np.ndarray:
    """``filters.as_filter(obj).lifted_matrix(n_samples, sample_period)``: the (N, N) matrix of
    the filter as a law applies it, edges included."""
    return filters.as_filter(obj).lifted_matrix(n_samples, sample_period)


def trial_map(memory_filter, learning_filter, plant, n_samples, sample_period,
              method: str = "zoh") -> np.ndarray:
    """T = lifted(memory_filter) - lifted(learning_filter) @ lifted(plant), dense.

    Parameters
    ----------
    memory_filter, learning_filter : filter
        M and L (anything ``filters.as_filter`` takes).
    plant : model or array_like
        P, in a form ``plant_lifted_matrix`` takes.
    n_samples : int
        N.
    sample_period : float
        s.
    method : str, optional
        How a continuous plant is discretised (default 'zoh').

    Returns
    -------
    numpy.ndarray, shape (N, N)
        The map u_k -> u_{k+1} of the memory over one trial (inputs held).
    """
    memory = filter_lifted_matrix(memory_filter, n_samples, sample_period)
    learning = filter_lifted_matrix(learning_filter, n_samples, sample_period)
    return memory - learning @ plant_lifted_matrix(plant, n_samples, sample_period, method)


def _check_square(matrix) -> np.ndarray:
    array = np.asarray(matrix, dtype=float)
    if array.ndim != 2 or array.shape[0] != array.shape[1] or array.shape[0] == 0:
        raise ILCInputError(f"expected a non-empty square matrix, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ILCInputError("matrix contains NaN or infinite values")
    return array


def triangular_structure(matrix) -> str:
    """'lower', 'upper' or 'full' (exactly, no tolerance: a triangular shortcut must be exact).

    Parameters
    ----------
    matrix : array_like
        Square, finite.

    Returns
    -------
    str
    """
    array = _check_square(matrix)
    if not np.any(np.triu(array, 1)):
        return "lower"
    if not np.any(np.tril(array, -1)):
        return "upper"
    return "full"


def spectral_radius(matrix) -> float:
    """max |eigenvalue|. Exact from the diagonal for a triangular map (the usual causal ILC case,
    where the eigenvalues of a non-normal Toeplitz matrix are otherwise computed badly);
    dense LAPACK eigenvalues otherwise (about 2 s at N = 2000 on this machine).

    Parameters
    ----------
    matrix : array_like
        Square, finite.

    Returns
    -------
    float
        < 1: the iteration converges.
    """
    array = _check_square(matrix)
    if triangular_structure(array) != "full":
        return float(np.max(np.abs(np.diag(array))))
    return float(np.max(np.abs(np.linalg.eigvals(array))))


def max_singular_value(matrix) -> float:
    """Largest singular value (induced 2-norm): dense for small N, ARPACK above.

    Parameters
    ----------
    matrix : array_like
        Square, finite.

    Returns
    -------
    float
        < 1: the iteration converges monotonically in the 2-norm.
    """
    array = _check_square(matrix)
    if array.shape[0] <= _DENSE_SVD_LIMIT:
        return float(np.linalg.norm(array, 2))
    try:
        value = scipy.sparse.linalg.svds(array, k=1, return_singular_vectors=False, tol=1e-10)
        return float(value[0])
    except (scipy.sparse.linalg.ArpackNoConvergence, scipy.sparse.linalg.ArpackError):
        return float(np.linalg.norm(array, 2))


def analyse(matrix) -> dict:
    """The figures of a trial map.

    Parameters
    ----------
    matrix : array_like
        Square, finite.

    Returns
    -------
    dict
        n_samples, structure ('lower', 'upper', 'full'), spectral_radius, max_singular_value.
    """
    array = _check_square(matrix)
    return {"n_samples": int(array.shape[0]), "structure": triangular_structure(array),
            "spectral_radius": spectral_radius(array),
            "max_singular_value": max_singular_value(array)}
