"""The largest singular value of a long trial map from products with it and its transpose.

Why not ``scipy.sparse.linalg.svds``: a trial map whose edges add nothing to its LTI part
(beta = 1, a plant from rest) is a Toeplitz matrix, and the top of a Toeplitz matrix's singular
values is a dense cluster near the peak of its symbol. ARPACK's restarted Lanczos then never
meets its residual test (measured: no convergence in 400,000 products at N = 2,500) and PROPACK
meets it after ~600 steps but reorthogonalises every one of them (O(N k^2): 98 % of a 67 s run
at N = 22,501 went there, 1 s into the products). Only the largest value is wanted, and that is
what plain Golub-Kahan-Lanczos bidiagonalisation delivers without reorthogonalisation: its
largest Ritz value rises monotonically to sigma_max (lost orthogonality only adds spurious
copies of converged values, Paige 1976), at the cost of the products. The small bidiagonal's
largest value comes from scipy's tridiagonal eigensolver.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
import scipy.linalg

Map = Callable[[np.ndarray], np.ndarray]
# Stop when the largest Ritz value grew by less than this from half the steps to all of them:
# on the clustered case (beta = 1) the value is then within ~1e-7 of sigma_max (measured
# against dense SVD at N = 2,500), i.e. far below the printed digits.
RELATIVE_TOLERANCE = 1e-7
_CHECK_EVERY = 8
_MIN_STEPS = 16


@dataclasses.dataclass(frozen=True)
class SingularValueEstimate:
    value: float
    steps: int              # Lanczos steps (two products each)
    converged: bool         # False: the step limit was reached first
    relative_change: float  # between half the steps and all of them (the error is below it)


def _norm(vector: np.ndarray) -> float:
    # einsum, not BLAS: on a loaded machine a threaded BLAS call on one vector can cost
    # milliseconds of thread hand-over (measured: 8 ms per norm of 22,501 samples)
    return float(np.sqrt(np.einsum("i,i->", vector, vector)))


def _largest_ritz_value(alphas, betas) -> float:
    """Largest singular value of the upper bidiagonal (alphas on, betas above the diagonal),
    as the square root of the largest eigenvalue of B B^T (tridiagonal)."""
    alphas, betas = np.asarray(alphas), np.asarray(betas[: len(alphas) - 1])
    diagonal = alphas ** 2 + np.r_[betas ** 2, 0.0]
    off_diagonal = alphas[1:] * betas
    if diagonal.size == 1:
        return float(np.sqrt(diagonal[0]))
    top = scipy.linalg.eigvalsh_tridiagonal(diagonal, off_diagonal, select="i",
                                            select_range=(diagonal.size - 1, diagonal.size - 1))
    return float(np.sqrt(max(top[0], 0.0)))


def largest_singular_value(forward: Map, transpose: Map, n_samples: int,
                           tolerance: float = RELATIVE_TOLERANCE, max_steps: int = 4000,
                           seed: int = 0) -> SingularValueEstimate:
    """sigma_max of the N x N map given by ``forward`` (A x) and ``transpose`` (A^T y).

    Stops when the largest Ritz value grew by less than ``tolerance`` (relative) from half the
    steps taken to all of them: Lanczos converges at least like k^-2 on a cluster, so the
    remaining error is below that growth."""
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(n_samples)
    v /= _norm(v)
    u = forward(v)
    alphas, betas, history = [_norm(u)], [], []
    if alphas[0] == 0.0:
        return SingularValueEstimate(0.0, 1, True, 0.0)
    u /= alphas[0]
    limit = int(min(max_steps, n_samples))
    for step in range(1, limit + 1):
        r = transpose(u) - alphas[-1] * v
        beta = _norm(r)
        if beta <= 1e-14 * alphas[0]:  # an invariant subspace: the Ritz values are exact
            return SingularValueEstimate(_largest_ritz_value(alphas, betas), step, True, 0.0)
        v = r / beta
        p = forward(v) - beta * u
        alpha = _norm(p)
        betas.append(beta)
        alphas.append(alpha)
        if alpha <= 1e-14 * alphas[0]:
            return SingularValueEstimate(_largest_ritz_value(alphas[:-1], betas), step, True, 0.0)
        u = p / alpha
        if step % _CHECK_EVERY == 0 or step == limit:
            history.append((step, _largest_ritz_value(alphas, betas)))
            if step >= _MIN_STEPS:
                half = next(value for taken, value in history if taken >= step // 2)
                change = (history[-1][1] - half) / history[-1][1]
                if change <= tolerance:
                    return SingularValueEstimate(history[-1][1], step, True, float(change))
    value = history[-1][1]
    half = next(ritz for taken, ritz in history if taken >= limit // 2)
    return SingularValueEstimate(value, limit, False, float((value - half) / value))
