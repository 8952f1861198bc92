"""Norm-optimal ILC on a multivariable plant: the joints' cross terms in G.

u_{k+1} = u_k + argmin_x ||e_k - G x||_Q^2 + ||x||_R^2 with G the lifted MIMO operator from
every joint's effort to every joint's position (``models.two_link_linearised.LinearisedLoop``,
the joints stacked), solved exactly by the banded optimality system of
``norm_optimal_state_space`` (no N x N matrix). ``coupling``:

* 'coupled' (default): one solve with the whole G, cross terms included;
* 'per_joint': joint i learns from its own error through the diagonal block G_ii of the same
  G only, with the same weights: the per-joint (SISO) norm-optimal law on the same model, the
  baseline the coupled update is measured against.

Q and R are diagonal: one number, or one per joint (a mapping by joint name); r_weight None:
r = relative_r q ||G||_2^2 per joint (||G||_2 of the whole MIMO G, matrix-free), the rule of
``norm_optimal_solver.default_r_weight`` with the lifted norm for the peak gain, the same r for
both couplings.

Certificate: the per-joint frequency and lifted tests (``certificate.certify``) cannot take a
MIMO law (one M, L, P per joint would drop exactly the cross terms this law is about), so
``contraction_terms`` has no LTI learning filter and ``certify`` refuses with the reason.
``update(trial, memory, plants=<LinearisedLoop of the true loop>)`` gives the MIMO lifted test
instead (``norm_optimal_coupled_certificate``): sigma_max of Q^1/2 (I - G_true K) Q^-1/2.
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Mapping
from typing import Optional

import numpy as np

from .. import certificate as certificates
from .. import filters
from ..trial import INJECTION_EFFORT, ILCInputError
from . import norm_optimal_coupled_certificate as coupled_certificate
from .base import ContractionTerms, UpdateLaw, check_injection
from .norm_optimal_solver import DEFAULT_RELATIVE_R
from .norm_optimal_state_space import StateSpaceNormOptimal, lifted_norm

COUPLINGS = ("coupled", "per_joint")


def _per_joint_values(name, value, joint_names, allow_none=False) -> Optional[np.ndarray]:
    """A weight as one value per joint (a number, or a mapping joint name -> number)."""
    if value is None and allow_none:
        return None
    if isinstance(value, Mapping):
        missing = [joint for joint in joint_names if joint not in value]
        if missing:
            raise ILCInputError(f"{name}: no value for joint(s) {missing}")
        values = [value[joint] for joint in joint_names]
    else:
        values = [value] * len(joint_names)
    if any(isinstance(v, bool) or not isinstance(v, numbers.Real) or not np.isfinite(v)
           for v in values):
        raise ILCInputError(f"{name}: expected finite numbers, got {value!r}")
    return np.asarray(values, dtype=float)


class NormOptimalCoupled(UpdateLaw):
    name = "norm_optimal_coupled"

    def __init__(self, model, q_weight=1.0, r_weight=None, coupling: str = "coupled",
                 relative_r: float = DEFAULT_RELATIVE_R, injection: str = INJECTION_EFFORT):
        """Minimise ||e_{k+1}||_Q^2 + ||u_{k+1} - u_k||_R^2 on the MIMO lifted plant.

        Parameters
        ----------
        model : LinearisedLoop
            G: every joint's injected effort to every joint's position, at the trial's length
            and sample period.
        q_weight, r_weight : float or mapping of str to float, optional
            Q (default 1) and R per joint; r_weight None: relative_r q ||G||_2^2.
        coupling : str, optional
            'coupled' (default) or 'per_joint' (the diagonal blocks G_ii only).
        relative_r : float, optional
            The default rule's r / (q ||G||_2^2); default 0.01.
        injection : str, optional
            Where the memory is played; default 'effort' (what the model's input is).

        Raises
        ------
        ILCInputError
            Unknown coupling or injection, weights that are not finite per joint, q < 0 or
            r <= 0.
        """
        if coupling not in COUPLINGS:
            raise ILCInputError(f"norm-optimal coupled: coupling {coupling!r} is not one of "
                                f"{COUPLINGS}")
        if not (np.isfinite(relative_r) and relative_r > 0):
            raise ILCInputError(f"norm-optimal coupled: relative_r must be > 0, got "
                                f"{relative_r!r}")
        self.injection = check_injection(injection)
        self.model, self.coupling, self.relative_r = model, coupling, float(relative_r)
        self.joint_names = tuple(model.joint_names)
        self.q_weight, self.r_weight = q_weight, r_weight
        self.q = _per_joint_values("q_weight", q_weight, self.joint_names)
        self._r = _per_joint_values("r_weight", r_weight, self.joint_names, allow_none=True)
        if np.any(self.q < 0) or (self._r is not None and not np.all(self._r > 0)):
            raise ILCInputError("norm-optimal coupled: needs q_weight >= 0 and r_weight > 0")
        self._gain_norm = None
        self._solvers = None

    @property
    def model_norm(self) -> float:
        """||G||_2 of the whole MIMO model (computed once)."""
        if self._gain_norm is None:
            self._gain_norm = lifted_norm(self.model)
        return self._gain_norm

    @property
    def r(self) -> np.ndarray:
        """R per joint, as given or by the default rule."""
        if self._r is None:
            self._r = self.relative_r * self.q * self.model_norm ** 2
        return self._r

    def solvers(self):
        """[(solver, joint columns)]: one for the whole G, or one per diagonal block."""
        if self._solvers is None:
            n = self.model.n_samples
            q = np.broadcast_to(self.q, (n, self.q.size))
            r = np.broadcast_to(self.r, (n, self.r.size))
            if self.coupling == "coupled":
                self._solvers = [(StateSpaceNormOptimal(self.model, q, r, self.model_norm),
                                  [index for index in range(len(self.joint_names))])]
            else:
                self._solvers = [(StateSpaceNormOptimal(self.model.block(j, j), q[:, j:j + 1],
                                                        r[:, j:j + 1]), [j])
                                 for j in range(len(self.joint_names))]
        return self._solvers

    def gain(self, error: np.ndarray) -> np.ndarray:
        """K e: the update's change of the memory for an error (N, joints)."""
        error = np.asarray(error, dtype=float)
        change = np.empty((error.shape[0], len(self.joint_names)) + error.shape[2:])
        for solver, columns in self.solvers():
            change[:, columns] = solver.gain(error[:, columns])
        return change

    def gain_transpose(self, series: np.ndarray) -> np.ndarray:
        """K^T z, the certificate's transposed operator."""
        series = np.asarray(series, dtype=float)
        out = np.empty_like(series)
        for solver, columns in self.solvers():
            out[:, columns] = solver.gain_transpose(series[:, columns])
        return out

    def parameters(self):
        return {"q_weight": self.q.tolist(), "r_weight": self.r.tolist(),
                "relative_r": self.relative_r, "coupling": self.coupling,
                "model": self.model.description, "injection": self.injection}

    def contraction_terms(self, joint):
        if joint not in self.joint_names:
            raise ILCInputError(f"{self.name}: no joint {joint!r} (have "
                                f"{list(self.joint_names)})")
        return ContractionTerms(filters.Gain(1.0), None, "error",
                                "a multivariable time-varying law (G couples the joints), which "
                                "the per-joint certificate cannot represent; its certificate is "
                                "the lifted MIMO test: update(..., plants=<LinearisedLoop of "
                                "the true loop>)")

    def check_inputs(self, trial, memory) -> None:
        super().check_inputs(trial, memory)
        if tuple(trial.joint_names) != self.joint_names:
            raise ILCInputError(f"{self.name}: the model's joints are {list(self.joint_names)}, "
                                f"the trial's {list(trial.joint_names)}")
        if trial.n_samples != self.model.n_samples or not np.isclose(
                trial.sample_period, self.model.sample_period, rtol=1e-9, atol=0.0):
            raise ILCInputError(f"{self.name}: the model is of {self.model.n_samples} samples "
                                f"at {self.model.sample_period} s, the trial of "
                                f"{trial.n_samples} at {trial.sample_period} s")

    def _next_values(self, trial, memory):
        return memory.values + self.gain(trial.error), {"coupling": self.coupling}

    def update(self, trial, memory, plants=None, margin: float = certificates.KAVLI_MARGIN,
               lifted: bool = False):
        """As ``UpdateLaw.update``; ``plants`` a LinearisedLoop (the true loop) gives the MIMO
        lifted certificate (``lifted`` is implied: it is the only test there is); other forms
        of ``plants`` go to the per-joint certificate, which refuses this law."""
        if plants is None or not hasattr(plants, "apply_transpose"):
            return super().update(trial, memory, plants, margin, lifted)
        self.check_inputs(trial, memory)
        verdict = coupled_certificate.certify_coupled(self, plants, margin)
        result = super().update(trial, memory, None, margin, lifted)
        return dataclasses.replace(result, certificate=verdict)
