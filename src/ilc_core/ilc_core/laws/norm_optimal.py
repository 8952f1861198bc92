"""Norm-optimal ILC (Amann, Owens, Rogers): minimise ||e_{k+1}||_Q^2 + ||u_{k+1} - u_k||_R^2.

On the lifted plant e_{k+1} = e_k - G (u_{k+1} - u_k) the minimiser is
u_{k+1} = u_k + (G^T Q G + R)^{-1} G^T Q e_k. G^T Q G + R is factored once per trial length
(Cholesky) and reused. The lifted G is dense N x N: fine for a few thousand samples, refused
beyond ``max_samples`` (memory grows as N^2).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .. import filters, lifted, systems
from ..trial import INJECTION_EFFORT, ILCInputError
from .base import ContractionTerms, PerJoint, UpdateLaw, check_injection


def _weight(name, value, n_samples):
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = np.full(n_samples, float(array))
    if array.shape == (n_samples,):
        if np.any(array < 0):
            raise ILCInputError(f"{name}: weights must be >= 0")
        return np.diag(array)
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
        Q and R: a scalar, N diagonal weights or a symmetric N x N matrix.
    max_samples : int
        Longest trial whose dense lifted matrices are built.
    """

    def __init__(self, plant, q_weight, r_weight, max_samples):
        self.plant, self.q_weight, self.r_weight, self.max_samples = (plant, q_weight,
                                                                      r_weight, max_samples)
        self._cache = {}

    def factors(self, n_samples, period):
        key = (n_samples, period)
        if key not in self._cache:
            if n_samples > self.max_samples:
                raise ILCInputError(f"norm-optimal: {n_samples} samples exceed "
                                    f"max_samples={self.max_samples} (dense lifted matrices); "
                                    "resample the trial or raise max_samples")
            plant = lifted.plant_lifted_matrix(self.plant, n_samples, period)
            q = _weight("q_weight", self.q_weight, n_samples)
            r = _weight("r_weight", self.r_weight, n_samples)
            gq = plant.T @ q
            try:
                factor = scipy.linalg.cho_factor(gq @ plant + r)
            except np.linalg.LinAlgError:
                raise ILCInputError("norm-optimal: G^T Q G + R is not positive definite (r_weight "
                                    "= 0 and a singular plant?); use r_weight > 0") from None
            self._cache = {key: (factor, gq)}  # one trial length at a time keeps memory bounded
        return self._cache[key]

    def _apply(self, series, period):
        factor, gq = self.factors(series.shape[0], period)
        return scipy.linalg.cho_solve(factor, gq @ series)

    def _lifted(self, n_samples, period):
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
        q, r = float(self.q_weight), float(self.r_weight)
        return q * np.conj(response) / (q * np.abs(response) ** 2 + r)


class NormOptimal(UpdateLaw):
    name = "norm_optimal"

    def __init__(self, plant, q_weight=1.0, r_weight=1e-3, injection: str = INJECTION_EFFORT,
                 max_samples: int = 5000):
        """Minimise ||e_{k+1}||_Q^2 + ||u_{k+1} - u_k||_R^2 on the lifted plant.

        Parameters
        ----------
        plant : model, array_like or mapping of str to either
            G per joint or shared: a systems model, an impulse response (1-D) or a lifted
            N x N matrix, from the injected signal to the measured position.
        q_weight : float or array_like, optional
            Q: a scalar (default 1), N diagonal weights or a symmetric N x N matrix.
        r_weight : float or array_like, optional
            R, in the same forms; default 1e-3.
        injection : str, optional
            Where the memory is played, one of ``trial.INJECTIONS``; default 'effort'.
        max_samples : int, optional
            Longest trial accepted (dense N x N matrices); default 5000.

        Raises
        ------
        ILCInputError
            An unknown injection; at update time, weights of the wrong shape, a trial longer
            than ``max_samples`` or G^T Q G + R not positive definite.
        """
        self.injection = check_injection(injection)
        self.q_weight, self.r_weight = q_weight, r_weight
        self.gains = PerJoint(plant, "plant",
                              lambda model: NormOptimalGain(model, q_weight, r_weight,
                                                            max_samples))

    def parameters(self):
        return {"q_weight": np.asarray(self.q_weight).tolist(),
                "r_weight": np.asarray(self.r_weight).tolist(), "injection": self.injection}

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
