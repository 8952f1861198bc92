"""The lifted MIMO certificate of a coupled norm-optimal law: is I - G_true K a contraction?

The error of trial k + 1 on the linearised true loop is e_{k+1} = (I - G_true K) e_k (plus what
does not repeat). The test is on

    T = Q^1/2 (I - G_true K) Q^-1/2

in the norm the law minimises (Q): its largest singular value (< 1: the error contracts
monotonically in the Q-norm) and its spectral radius (< 1: it converges, possibly after
transient growth). Sample 0 is left out when no input reaches it (D_0 = 0: the trial starts
repositioned, e_0 is whatever it is every trial, and the update leaves it unchanged): there T
has singular value 1 exactly, a fact about the start, not about learning.

How: T's columns are formed by its matrix-free products (banded solves of K, the recursions of
G_true; no lifted G is built), and LAPACK then takes the SVD and eigenvalues of T (2 N x 2 N
for two joints, up to ``MAX_SIZE``; a longer trial is refused, not guessed). Not
``scipy.sparse.linalg.svds``: T's singular values cluster at 1 (every direction the law barely
learns has r / (q sigma_i^2 + r) ~ 1 for the many small sigma_i of G), Lanczos on T^T T then
stalls (measured: no convergence in 10 min at 598 unknowns), and whether sigma_max < 1 is
decided in the 9th digit (1 - 3.9e-9 for the modelled arm at relative_r 1e-6).

Verdicts as ``verdict`` gives them: sigma_max < 1 'converges_monotonically'; else spectral
radius < 1 (or within ``verdict.MARGINAL`` of it) 'converges'; else 'may_diverge'. The model is
a linearisation along the reference: the verdict is about the loop near the trajectory the
learning converges to, not about the first trials' large errors.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np
import scipy.sparse.linalg

from .. import certificate as certificates
from ..trial import ILCInputError
from ..verdict import MARGINAL

# the largest T (rows = reachable samples x joints) whose SVD is taken: a 1 kHz, 1 s trial of
# two joints (2000) with room; 4 n^2 bytes of memory and O(n^3) time
MAX_SIZE = 4096
COLUMN_CHUNK = 512


@dataclasses.dataclass
class CoupledEntry:
    """The one entry of the MIMO test, shaped as the certificate's entries are read."""

    name: str
    model: str
    max_contraction: float
    n_samples: int
    verdict: str
    summary: str
    spectral_radius: float = float("nan")
    # every singular value of T, largest first: how many directions contract, and how fast
    singular_values: Optional[np.ndarray] = None

    @property
    def lifted_max_singular_value(self) -> float:
        return self.max_contraction

    @property
    def lifted_spectral_radius(self) -> float:
        return self.spectral_radius

    def to_dict(self, include_curves: bool = False) -> dict:
        # the keys of the per-joint entries, so that reports and the learner read it alike
        data = {"name": self.name, "model": self.model,
                "max_contraction": float(self.max_contraction), "max_contraction_hz": None,
                "max_contraction_tolerance_hz": None, "refined_peaks": [],
                "bands_above_1": [], "bands_above_margin": [],
                "lifted_max_singular_value": float(self.max_contraction),
                "lifted_spectral_radius": float(self.spectral_radius),
                "lifted_structure": "MIMO lifted I - G_true K, Q-weighted",
                "lifted_methods": {"spectral_radius": "dense eigenvalues (LAPACK)",
                                   "max_singular_value": "dense SVD (LAPACK)"},
                "n_samples": self.n_samples, "verdict": self.verdict, "summary": self.summary}
        if include_curves and self.singular_values is not None:
            data["singular_values"] = self.singular_values.tolist()
        return data


def contraction_operator(law, true_model) -> scipy.sparse.linalg.LinearOperator:
    """T = Q^1/2 (I - G_true K) Q^-1/2 on the reachable samples, matrix-free."""
    n, joints = true_model.n_samples, len(law.joint_names)
    if (tuple(true_model.joint_names) != law.joint_names or n != law.model.n_samples
            or true_model.n_inputs != joints or true_model.n_outputs != joints):
        raise ILCInputError(f"{law.name}: the certificate's model ({true_model.n_samples} "
                            f"samples, joints {list(true_model.joint_names)}) does not match "
                            f"the law's ({law.model.n_samples}, {list(law.joint_names)})")
    if np.any(law.q <= 0):
        raise ILCInputError(f"{law.name}: the Q-weighted certificate needs q_weight > 0 on "
                            "every joint")
    first = 1 if not np.any(true_model.d[0]) else 0
    size = (n - first) * joints
    root = np.sqrt(law.q)

    def full(columns):
        """(size, k) -> (N, joints, k), the unreachable sample 0 (if any) zero."""
        series = np.zeros((n, joints, columns.shape[1]))
        series[first:] = columns.reshape(n - first, joints, -1)
        return series

    weights = root[:, None]

    def matmat(columns):
        error = full(columns) / weights
        out = error - true_model.apply(law.gain(error))
        return (weights * out)[first:].reshape(size, -1)

    def rmatmat(columns):
        series = full(columns) * weights
        out = series - law.gain_transpose(true_model.apply_transpose(series))
        return (out / weights)[first:].reshape(size, -1)

    return scipy.sparse.linalg.LinearOperator(
        (size, size), dtype=float, matvec=lambda v: matmat(np.reshape(v, (size, 1)))[:, 0],
        rmatvec=lambda v: rmatmat(np.reshape(v, (size, 1)))[:, 0], matmat=matmat,
        rmatmat=rmatmat)


def contraction_matrix(law, true_model) -> np.ndarray:
    """T as a dense matrix, formed column block by column block from its products."""
    operator = contraction_operator(law, true_model)
    size = operator.shape[0]
    if size > MAX_SIZE:
        raise ILCInputError(f"{law.name}: the lifted MIMO certificate of {size} unknowns "
                            f"(samples x joints) exceeds {MAX_SIZE}; certify a shorter trial "
                            "(a coarser sample period of the same reference)")
    columns = [operator.matmat(np.eye(size)[:, start:start + COLUMN_CHUNK])
               for start in range(0, size, COLUMN_CHUNK)]
    return np.hstack(columns)


@dataclasses.dataclass(frozen=True)
class LiftedMimoFigures:
    max_singular_value: float
    spectral_radius: float
    size: int
    singular_values: np.ndarray   # all of them, largest first


def lifted_figures(law, true_model) -> LiftedMimoFigures:
    """sigma_max and the spectral radius of T."""
    matrix = contraction_matrix(law, true_model)
    singular_values = np.linalg.svd(matrix, compute_uv=False)
    rho = float(np.abs(np.linalg.eigvals(matrix)).max())
    return LiftedMimoFigures(float(singular_values[0]), rho, matrix.shape[0], singular_values)


def certify_coupled(law, true_model, margin: float = certificates.KAVLI_MARGIN
                    ) -> certificates.Certificate:
    """The law's certificate on ``true_model`` (a LinearisedLoop), one entry for all joints."""
    figures = lifted_figures(law, true_model)
    sigma, rho = figures.max_singular_value, figures.spectral_radius
    name = "+".join(law.joint_names)
    model = true_model.description or "linearised true loop"
    samples = true_model.n_samples
    lifted = f"lifted MIMO Q^1/2 (I - G_true K) Q^-1/2, {samples} samples"
    if sigma < 1.0:
        verdict = "converges_monotonically"
        above = "" if sigma < margin else f" (above the margin {margin:.4g})"
        summary = (f"{name} [{model}]: converges monotonically: {lifted}: sigma_max "
                   f"{sigma:.10g} < 1{above}")
    elif rho < 1.0 + MARGINAL:
        verdict = "converges"
        summary = (f"{name} [{model}]: converges: {lifted}: spectral radius {rho:.10g} "
                   f"{'< 1' if rho < 1.0 - MARGINAL else '~ 1 (marginal)'}, but sigma_max "
                   f"{sigma:.4g} >= 1: the error may grow before it decays")
    else:
        verdict = "may_diverge"
        summary = (f"{name} [{model}]: may diverge: {lifted}: spectral radius {rho:.6g} > 1")
    entry = CoupledEntry(name, model, sigma, samples, verdict, summary, rho,
                         figures.singular_values)
    return certificates.Certificate([entry], verdict, summary)
