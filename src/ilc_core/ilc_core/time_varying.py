"""Convergence of learning laws on time-varying, multivariable plants (time domain).

For x' = A(t) x + B(t) u and a law u_{k+1} = u_k + Gamma(t) [C e_k]' + (terms in e_k),
the input error w_k = u* - u_k obeys w_{k+1} = (I - Gamma C B) w_k + (terms in e_k), so

    rho(t) = || I - Gamma(t) C B(t) ||_2 < 1  for every t

is the classic sufficient condition (Arimoto, Kawamura, Miyazaki 1984; eq. 26 of Oh, Bien,
Suh 1988, written in input space) for convergence in a lambda-norm: the error converges,
though not necessarily monotonically in the sup norm. Oh, Bien and Suh's inverse-model law
is the case C = I, Gamma = B~^+ (the pseudo-inverse of the estimated B), so with the true B
rho = 0 and with an initial estimate B~_0 it says how good that first guess is.
"""

from __future__ import annotations

import numpy as np

from .trial import ILCInputError


def _per_sample(name: str, matrix, n_samples=None) -> np.ndarray:
    array = np.asarray(matrix, dtype=float)
    if array.ndim == 2:
        array = array[None]
    if array.ndim != 3:
        raise ILCInputError(f"{name}: expected a matrix or one matrix per sample, got shape "
                            f"{array.shape}")
    if not np.all(np.isfinite(array)):
        raise ILCInputError(f"{name}: contains NaN or infinite values")
    if n_samples is not None and array.shape[0] not in (1, n_samples):
        raise ILCInputError(f"{name}: has {array.shape[0]} samples, expected {n_samples}")
    return array


def input_space_contraction(learning_gain, output_matrix, input_matrix) -> np.ndarray:
    """rho(t) = ||I - Gamma(t) C B(t)||_2 per sample.

    ``learning_gain`` Gamma (m x r), ``output_matrix`` C (r x n), ``input_matrix`` B (n x m),
    each one matrix or one per sample (leading axis). Returns rho, shape (n_samples,).
    """
    input_matrix = _per_sample("input_matrix", input_matrix)
    n_samples = input_matrix.shape[0]
    gain = _per_sample("learning_gain", learning_gain, n_samples)
    output = _per_sample("output_matrix", output_matrix, n_samples)
    m = input_matrix.shape[2]
    if (gain.shape[1] != m or gain.shape[2] != output.shape[1]
            or output.shape[2] != input_matrix.shape[1]):
        raise ILCInputError(f"shapes do not chain: Gamma {gain.shape[1:]}, C {output.shape[1:]}, "
                            f"B {input_matrix.shape[1:]} (need m x r, r x n, n x m)")
    loop = np.eye(m)[None] - gain @ output @ input_matrix
    return np.linalg.norm(loop, ord=2, axis=(1, 2))


def pseudo_inverse(matrices) -> np.ndarray:
    """B~^+ per sample (Moore-Penrose), as Oh, Bien and Suh's eq. (14) uses it."""
    return np.linalg.pinv(_per_sample("matrix", matrices))
