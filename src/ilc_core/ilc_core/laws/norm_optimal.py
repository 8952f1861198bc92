"""Norm-optimal ILC (Amann, Owens, Rogers): minimise ||e_{k+1}||_Q^2 + ||u_{k+1} - u_k||_R^2.

On the lifted plant e_{k+1} = e_k - G (u_{k+1} - u_k) the minimiser is
u_{k+1} = u_k + (G^T Q G + R)^{-1} G^T Q e_k. Two solvers (``solver``):

* 'banded' (``norm_optimal_solver``): for a plant that is a causal difference equation (a
  model, a short impulse response) and diagonal weights with r > 0, the optimality conditions as
  one banded system, LU-factored once per trial length (the two-pass Riccati form in LAPACK),
  O(N m^2), no N x N matrix, any trial length; agrees with 'dense' to ~1e-12 relative;
* 'dense': the lifted G (N x N) and a Cholesky factor of G^T Q G + R, for lifted-matrix or
  filter plants, full weight matrices, or r = 0 somewhere; refused beyond ``max_samples``
  (memory grows as N^2).

'auto' (the default) takes 'banded' wherever it applies. Without an r_weight, r is
``norm_optimal_solver.default_r_weight``: relative_r q ||G||_inf^2 per joint.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from collections.abc import Mapping

from .. import filters, lifted, systems
from ..trial import INJECTION_EFFORT, ILCInputError
from . import norm_optimal_solver as solver_module
from .base import ContractionTerms, PerJoint, UpdateLaw, check_injection

SOLVERS = ("auto", "banded", "dense")


def _weight(name, value, n_samples):
    """A weight as N diagonal values (scalar or per sample) or a symmetric N x N matrix."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = np.full(n_samples, float(array))
    if array.shape == (n_samples,):
        if np.any(array < 0):
            raise ILCInputError(f"{name}: weights must be >= 0")
        return array
    if array.shape != (n_samples, n_samples):
        raise ILCInputError(f"{name}: expected a scalar, {n_samples} diagonal weights or a "
                            f"{n_samples}^2 matrix, got shape {array.shape}")
    if not np.allclose(array, array.T):
        raise ILCInputError(f"{name}: weight matrix must be symmetric")
    return array


class NormOptimalGain(filters.Filter):
    """The learning operator K = (G^T Q G + R)^{-1} G^T Q as a filter (lifted, exact; its
    frequency response is the long-trial limit q G*/(q |G|^2 + r), for scalar weights).

    Parameters
    ----------
    plant : model, array_like
        G: a systems model, an impulse response (1-D) or a lifted N x N matrix.
    q_weight, r_weight : float or array_like
        Q and R: a scalar, N diagonal weights or a symmetric N x N matrix; r_weight None: the
        default rule (``norm_optimal_solver.default_r_weight``).
    max_samples : int
        Longest trial whose dense lifted matrices are built.
    solver : str, optional
        'auto' (default), 'banded' or 'dense' (see the module).
    relative_r : float, optional
        The default rule's r / (q ||G||_inf^2).
    """

    def __init__(self, plant, q_weight, r_weight, max_samples, solver: str = "auto",
                 relative_r: float = solver_module.DEFAULT_RELATIVE_R):
        if solver not in SOLVERS:
            raise ILCInputError(f"norm-optimal: solver {solver!r} is not one of {SOLVERS}")
        self.plant, self.q_weight, self.r_weight, self.max_samples = (plant, q_weight,
                                                                      r_weight, max_samples)
        self.solver, self.relative_r = solver, relative_r
        self._cache, self._banded_cache = {}, {}

    def _causal_plant(self, period):
        plant = self.plant
        if isinstance(plant, filters.Filter):
            return None
        return solver_module.causal_plant(plant, period)

    def resolved_r_weight(self, period):
        """R as given, or by the default rule on this plant at ``period``."""
        if self.r_weight is not None:
            return self.r_weight
        plant = self._causal_plant(period)
        if plant is None or np.ndim(self.q_weight):
            raise ILCInputError("norm-optimal: the default r_weight needs a plant model (a "
                                "difference equation) and a scalar q_weight; give r_weight")
        return solver_module.default_r_weight(plant, float(self.q_weight), self.relative_r)

    def banded(self, n_samples, period):
        """The banded solver of this trial length, or None where the dense path is needed."""
        key = (n_samples, period)
        if key not in self._banded_cache:
            q = _weight("q_weight", self.q_weight, n_samples)
            r = _weight("r_weight", self.resolved_r_weight(period), n_samples)
            plant = None if self.solver == "dense" else self._causal_plant(period)
            usable = plant is not None and q.ndim == 1 and r.ndim == 1 and np.all(r > 0)
            if self.solver == "banded" and not usable:
                raise ILCInputError("norm-optimal: solver 'banded' needs a plant model (a causal "
                                    "difference equation), diagonal weights and r_weight > 0")
            # one trial length at a time keeps memory bounded
            self._banded_cache = {key: solver_module.BandedNormOptimal(plant, q, r) if usable
                                  else None}
        return self._banded_cache[key]

    def factors(self, n_samples, period):
        key = (n_samples, period)
        if key not in self._cache:
            if n_samples > self.max_samples:
                raise ILCInputError(f"norm-optimal: {n_samples} samples exceed "
                                    f"max_samples={self.max_samples} (dense lifted matrices); "
                                    "resample the trial or raise max_samples")
            plant = lifted.plant_lifted_matrix(self.plant, n_samples, period)
            q = _weight("q_weight", self.q_weight, n_samples)
            r = _weight("r_weight", self.resolved_r_weight(period), n_samples)
            q, r = (np.diag(q) if q.ndim == 1 else q), (np.diag(r) if r.ndim == 1 else r)
            gq = plant.T @ q
            try:
                factor = scipy.linalg.cho_factor(gq @ plant + r)
            except np.linalg.LinAlgError:
                raise ILCInputError("norm-optimal: G^T Q G + R is not positive definite (r_weight "
                                    "= 0 and a singular plant?); use r_weight > 0") from None
            self._cache = {key: (factor, gq)}  # one trial length at a time keeps memory bounded
        return self._cache[key]

    def _apply(self, series, period):
        banded = self.banded(series.shape[0], period)
        if banded is not None:
            return banded.gain(series)
        factor, gq = self.factors(series.shape[0], period)
        return scipy.linalg.cho_solve(factor, gq @ series)

    def apply_transpose(self, series, sample_period):
        """K^T y = Q G (G^T Q G + R)^{-1} y, as the certificate's matrix-free test needs it."""
        series = np.asarray(series, dtype=float)
        banded = self.banded(series.shape[0], sample_period)
        if banded is not None:
            return banded.gain_transpose(series)
        factor, gq = self.factors(series.shape[0], sample_period)
        return gq.T @ scipy.linalg.cho_solve(factor, series)

    def _lifted(self, n_samples, period):
        if self.banded(n_samples, period) is not None:
            return self._apply(np.eye(n_samples), period)
        factor, gq = self.factors(n_samples, period)
        return scipy.linalg.cho_solve(factor, gq)

    def _response(self, freqs, period):
        if np.ndim(self.q_weight) or np.ndim(self.r_weight):
            raise ILCInputError("norm-optimal: a frequency response exists only for scalar "
                                "weights")
        plant = self.plant
        if isinstance(plant, (np.ndarray, list, tuple)):
            plant = np.asarray(plant, dtype=float)
            if plant.ndim != 1:
                raise ILCInputError("norm-optimal: a lifted plant matrix has no frequency "
                                    "response; give an impulse response or a model")
            plant = systems.FIRFilter(plant, period, origin=0)
        response = systems.frequency_response(plant, freqs, period)
        q, r = float(self.q_weight), float(self.resolved_r_weight(period))
        return q * np.conj(response) / (q * np.abs(response) ** 2 + r)


class NormOptimal(UpdateLaw):
    name = "norm_optimal"

    def __init__(self, plant, q_weight=1.0, r_weight=None, injection: str = INJECTION_EFFORT,
                 max_samples: int = 5000, solver: str = "auto",
                 relative_r: float = solver_module.DEFAULT_RELATIVE_R):
        """Minimise ||e_{k+1}||_Q^2 + ||u_{k+1} - u_k||_R^2 on the lifted plant.

        Parameters
        ----------
        plant : model, array_like or mapping of str to either
            G per joint or shared: a systems model, an impulse response (1-D) or a lifted
            N x N matrix, from the injected signal to the measured position.
        q_weight : float, array_like or mapping of str to either, optional
            Q: a scalar (default 1), N diagonal weights (per sample) or a symmetric N x N
            matrix; a mapping joint name -> weight for per-joint weights.
        r_weight : float, array_like, mapping or None, optional
            R, in the same forms; None (default): relative_r q ||G||_inf^2 per joint
            (``norm_optimal_solver.default_r_weight``).
        injection : str, optional
            Where the memory is played, one of ``trial.INJECTIONS``; default 'effort'.
        max_samples : int, optional
            Longest trial the dense solver accepts (N x N matrices); default 5000.
        solver : str, optional
            'auto' (default: banded wherever it applies), 'banded' or 'dense'.
        relative_r : float, optional
            The default rule's r / (q ||G||_inf^2); default 0.01.

        Raises
        ------
        ILCInputError
            An unknown injection or solver; at update time, weights of the wrong shape, a
            dense trial longer than ``max_samples`` or G^T Q G + R not positive definite.
        """
        self.injection = check_injection(injection)
        if solver not in SOLVERS:
            raise ILCInputError(f"norm-optimal: solver {solver!r} is not one of {SOLVERS}")
        self.q_weight, self.r_weight, self.solver = q_weight, r_weight, solver
        self.relative_r = float(relative_r)
        specs = (plant, q_weight, r_weight)
        if not any(isinstance(spec, Mapping) for spec in specs):
            self.gains = PerJoint(plant, "plant",
                                  lambda model: NormOptimalGain(model, q_weight, r_weight,
                                                                max_samples, solver,
                                                                self.relative_r))
            return
        plants, q_weights, r_weights = (PerJoint(plant, "plant"), PerJoint(q_weight, "q_weight"),
                                        PerJoint(r_weight, "r_weight"))
        names = [name for spec in specs if isinstance(spec, Mapping) for name in spec]
        self.gains = PerJoint({name: NormOptimalGain(plants.for_joint(name),
                                                     q_weights.for_joint(name),
                                                     r_weights.for_joint(name), max_samples,
                                                     solver, self.relative_r)
                               for name in dict.fromkeys(names)}, "plant")

    def parameters(self):
        def listed(weight):
            if isinstance(weight, Mapping):
                return {name: np.asarray(value).tolist() for name, value in weight.items()}
            return np.asarray(weight).tolist()
        return {"q_weight": listed(self.q_weight), "r_weight": listed(self.r_weight),
                "relative_r": self.relative_r, "solver": self.solver,
                "injection": self.injection}

    def contraction_terms(self, joint):
        gain = self.gains.for_joint(joint)
        return ContractionTerms(filters.Gain(1.0), gain, "error",
                                "P: the plant model given to the law (injected signal to "
                                "position)")

    def _next_values(self, trial, memory):
        change = np.empty_like(memory.values)
        for gain, columns in self.gains.groups(trial.joint_names):
            change[:, columns] = gain.apply(trial.error[:, columns], trial.sample_period)
        return memory.values + change, {}
