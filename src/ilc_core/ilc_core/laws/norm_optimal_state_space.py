"""The norm-optimal step for a MIMO, time-varying state-space plant, exactly, banded.

For xi_{t+1} = A_t xi_t + B_t x_t, y_t = C xi_t + D_t x_t from xi_0 = 0 (``LinearisedLoop``:
m inputs, p outputs, n states) the update minimises ||e - G x||_Q^2 + ||x||_R^2 with Q and R
diagonal per sample and channel. With a multiplier l_t for the constraint
g_t = xi_t - A_{t-1} xi_{t-1} - B_{t-1} x_{t-1} (g_0 = xi_0) its optimality conditions are

    l_t:   xi_t - A_{t-1} xi_{t-1} - B_{t-1} x_{t-1}                     = 0
    xi_t:  C^T Q_t C xi_t + C^T Q_t D_t x_t + l_t - A_t^T l_{t+1}          = C^T Q_t e_t
    x_t:   D_t^T Q_t C xi_t + (R_t + D_t^T Q_t D_t) x_t - B_t^T l_{t+1}    = D_t^T Q_t e_t + f_t

(l_N = 0), one symmetric system. Ordered by time in blocks (l_t, xi_t, x_t) of 2 n + m unknowns
it is banded, half-bandwidth 2 n + m - 1 (12 for the two-link arm: n = 4, m = 2), and LAPACK's
banded LU (dgbtrf once per trial length and weights, dgbtrs per update) solves it in
O(N (2 n + m)^3), no N x N matrix. f = 0 gives the update (G^T Q G + R)^{-1} G^T Q e, e = 0
the symmetric inverse the certificate's transposed operator needs.

Why banded LU and not a Riccati recursion in numpy: it is the same elimination (eliminating
the blocks from the trial's end is the backward Riccati pass for the costate l, the
substitution the forward pass), but LAPACK runs both passes in compiled code where a numpy
Riccati loop pays Python overhead per sample and per solve (the certificate's matrix-free norm
needs dozens of solves), and its pivoting keeps it exact whatever R is, where the textbook
Riccati form needs R_t + B^T P B inverted per sample. It is direct, so agreement with a dense
solve is a matter of rounding (the test: 1e-9 relative at 300 samples; measured 8.6e-14 at
relative_r 1e-2 and 2.2e-10 at 1e-6, where the dense normal equations' condition number
1 + q ||G||^2 / r ~ 1e6 sets the rounding of either side).

Inputs are scaled by 1/||G||_2 inside the system (x = x~ / ||G||), so the constraint rows
(A ~ 1, B ~ T^2 / inertia ~ 1e-6) and the weight rows are of comparable size; the banded
solution is then refined on the normal equations (matrix-free G, G^T), as in
``norm_optimal_solver``.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
import scipy.linalg.lapack
import scipy.sparse.linalg

from ..trial import ILCInputError
from .norm_optimal_solver import refine

MAX_REFINEMENTS = 4
NORM_TOLERANCE = 1e-6


def lifted_norm(model) -> float:
    """||G||_2 of a LinearisedLoop, matrix-free (svds on its recursion and adjoint)."""
    n, m, p = model.n_samples, model.n_inputs, model.n_outputs
    operator = scipy.sparse.linalg.LinearOperator(
        (n * p, n * m), dtype=float,
        matvec=lambda v: model.apply(v.reshape(m, n).T).T.ravel(),
        rmatvec=lambda w: model.apply_transpose(w.reshape(p, n).T).T.ravel())
    if min(n * p, n * m) < 3:
        return float(np.linalg.norm(model.lifted_matrix(), 2))
    return float(scipy.sparse.linalg.svds(operator, k=1, tol=NORM_TOLERANCE,
                                          return_singular_vectors=False,
                                          random_state=0)[0])


class StateSpaceNormOptimal:
    """The factored optimality system of one model and one set of diagonal weights.

    Parameters
    ----------
    model : LinearisedLoop
        G (its ``a``, ``b``, ``c``, ``d`` and ``apply`` / ``apply_transpose``).
    q_diagonal : numpy.ndarray, shape (N, p)
        Q per sample and output, >= 0.
    r_diagonal : numpy.ndarray, shape (N, m)
        R per sample and input, > 0.
    gain : float, optional
        ||G||_2 if known (the input scaling); None: computed.

    Raises
    ------
    ILCInputError
        Weights of the wrong shape or sign, or a singular system.
    """

    def __init__(self, model, q_diagonal, r_diagonal, gain: Optional[float] = None):
        n_samples, m, p = model.n_samples, model.n_inputs, model.n_outputs
        q_diagonal = np.asarray(q_diagonal, dtype=float)
        r_diagonal = np.asarray(r_diagonal, dtype=float)
        if q_diagonal.shape != (n_samples, p) or r_diagonal.shape != (n_samples, m):
            raise ILCInputError(f"norm-optimal (state space): weights of shapes "
                                f"{q_diagonal.shape}, {r_diagonal.shape}, expected "
                                f"({n_samples}, {p}) and ({n_samples}, {m})")
        if np.any(q_diagonal < 0) or not np.all(r_diagonal > 0):
            raise ILCInputError("norm-optimal (state space): needs q >= 0 and r > 0 everywhere")
        self.model, self.q_diagonal, self.r_diagonal = model, q_diagonal, r_diagonal
        gain = lifted_norm(model) if gain is None else float(gain)
        self.input_scale = 1.0 / gain if np.isfinite(gain) and gain > 0.0 else 1.0
        self.n_states = model.a.shape[1]
        self.block = 2 * self.n_states + m
        self.band = self.block - 1
        self._lu, self._pivots = self._factor()

    def _factor(self):
        model, n_samples = self.model, self.model.n_samples
        n, m, block, band, scale = (self.n_states, model.n_inputs, self.block, self.band,
                                    self.input_scale)
        size = block * n_samples
        storage = np.zeros((3 * band + 1, size))
        starts = np.arange(n_samples) * block
        costate, state, control = starts, starts + n, starts + 2 * n

        def put(row_starts, column_starts, blocks, symmetric=False):
            rows = row_starts[:, None, None] + np.arange(blocks.shape[1])[None, :, None]
            columns = column_starts[:, None, None] + np.arange(blocks.shape[2])[None, None, :]
            np.add.at(storage, (2 * band + rows - columns, columns), blocks)
            if symmetric:   # the transposed block below the diagonal
                np.add.at(storage, (2 * band + columns - rows, rows), blocks)

        q = self.q_diagonal[:, :, None]
        c = np.broadcast_to(model.c, (n_samples,) + model.c.shape)
        d = model.d * scale
        qc, qd = q * c, q * d
        identity = np.broadcast_to(np.eye(n), (n_samples, n, n))
        put(costate, state, identity, symmetric=True)                   # l_t with xi_t
        put(costate[1:], state[:-1], -model.a[:-1], symmetric=True)     # l_{t+1} with xi_t
        put(costate[1:], control[:-1], -scale * model.b[:-1], symmetric=True)  # with x_t
        put(state, state, np.einsum("tpi,tpj->tij", c, qc))             # C^T Q C
        put(state, control, np.einsum("tpi,tpj->tij", c, qd), symmetric=True)  # C^T Q D
        put(control, control, np.einsum("tpi,tpj->tij", d, qd)
            + scale ** 2 * np.einsum("ti,ij->tij", self.r_diagonal, np.eye(m)))
        lu, pivots, info = scipy.linalg.lapack.dgbtrf(storage, band, band, overwrite_ab=1)
        if info != 0:
            raise ILCInputError("norm-optimal (state space): the optimality system is singular "
                                f"(dgbtrf info {info})")
        return lu, pivots

    def _banded_solve(self, target, linear):
        """The system's x for right-hand sides from ``target`` (N, p, k) and ``linear``
        (N, m, k), either None."""
        model, n, scale = self.model, self.n_states, self.input_scale
        given = target if target is not None else linear
        k = given.shape[2]
        rhs = np.zeros((model.n_samples, self.block, k))
        if target is not None:
            weighted = self.q_diagonal[:, :, None] * target
            rhs[:, n:2 * n] = np.einsum("pi,tpk->tik", model.c, weighted)
            rhs[:, 2 * n:] = scale * np.einsum("tpi,tpk->tik", model.d, weighted)
        if linear is not None:
            rhs[:, 2 * n:] += scale * linear
        solution, info = scipy.linalg.lapack.dgbtrs(self._lu, self.band, self.band,
                                                    rhs.reshape(-1, k), self._pivots)
        if info != 0:
            raise ILCInputError(f"norm-optimal (state space): dgbtrs failed (info {info})")
        return scale * solution.reshape(rhs.shape)[:, 2 * n:]

    def normal_operator(self, inputs: np.ndarray) -> np.ndarray:
        """(G^T Q G + R) x, matrix-free, on (N, m, k) arrays."""
        weighted = self.q_diagonal[:, :, None] * self.model.apply(inputs)
        return self.model.apply_transpose(weighted) + self.r_diagonal[:, :, None] * inputs

    def solve(self, target: Optional[np.ndarray], linear: Optional[np.ndarray]) -> np.ndarray:
        """x = (G^T Q G + R)^{-1} (G^T Q target + linear); (N, p) / (N, m) arrays or with a
        trailing axis of columns; None: 0."""
        given = target if target is not None else linear
        squeeze = np.ndim(given) == 2
        as3 = (lambda array: None if array is None
               else np.asarray(array, float).reshape(array.shape[:2] + (-1,)))
        target, linear = as3(target), as3(linear)
        columns = (target if target is not None else linear).shape[2]
        rhs = np.zeros((self.model.n_samples, self.model.n_inputs, columns))
        if target is not None:
            rhs += self.model.apply_transpose(self.q_diagonal[:, :, None] * target)
        if linear is not None:
            rhs += linear
        solution = refine(self._banded_solve(target, linear),
                          lambda solution: self._banded_solve(
                              None, rhs - self.normal_operator(solution)), MAX_REFINEMENTS)
        return solution[:, :, 0] if squeeze else solution

    def gain(self, error: np.ndarray) -> np.ndarray:
        """K e = (G^T Q G + R)^{-1} G^T Q e: the update's change of the memory, (N, m)."""
        return self.solve(error, None)

    def gain_transpose(self, inputs: np.ndarray) -> np.ndarray:
        """K^T z = Q G (G^T Q G + R)^{-1} z, (N, m[, k]) -> (N, p[, k])."""
        inverse = self.solve(None, inputs)
        weights = self.q_diagonal if np.ndim(inputs) == 2 else self.q_diagonal[:, :, None]
        return weights * self.model.apply(inverse)
