"""Model-inverse learning: alpha = 1/w (De Luca-Paesano-Ulivi 1989 eq. 11) with a band-limited
beta.

v_{k+1} = alpha[u'_k] + beta[v_k] with alpha the inverse of the (discretised) closed loop w,
applied off line and non-causally: w = z^-d B(z^-1)/A(z^-1) (d samples of delay, B with
b0 != 0) has the inverse z^d A/B, run as a d-sample time lead (its last d samples from
``padding``) followed by the causal IIR A/B from rest. This is exactly the lifted inverse of
w's invertible block (rows d.., columns ..N-d-1): w alpha u' = u' on every sample an input can
reach; the first d samples of u' cannot be changed by any input. B must have its zeros
inside the unit circle (ILCInputError otherwise): a non-minimum-phase w has no stable
inverse; use NormOptimal there.

``implementation='fft'`` divides the trial's DFT by w's response instead: circular
deconvolution, exact only for a periodic trial. On an ordinary trial it wraps the end of the
record onto its start; test_laws_model_inverse shows it turning a convergent iteration
(spectral radius 0.1) into a divergent one (> 2). It is offered to make that point, not as a
default.

``learning='inverse'`` is eq. (11), alpha = 1/w: with a low-pass beta the contraction is
|beta - 1|, which tends to 1 where beta -> 0 (high-frequency memory content flips sign every
trial instead of decaying). ``learning='lowpass_inverse'`` uses alpha = beta/w (Kavli's
L = B P^-1), contraction 0 for an exact model.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.signal

from .. import filters, systems
from ..trial import INJECTION_EFFORT, ILCInputError
from .base import (PLANT_CLOSED_LOOP, ContractionTerms, PerJoint, UpdateLaw, _describe_filter,
                   apply_per_joint, per_joint_filters)


IMPLEMENTATIONS = ("recursive", "fft")
LEARNINGS = ("inverse", "lowpass_inverse")


class InverseModel(filters.Filter):
    """1/w applied off line, as a ``filters.Filter``.

    Parameters
    ----------
    model : systems.TransferFunction or systems.DiscreteTransferFunction
        The closed loop w to invert; its zeros (after discretisation) must lie inside the
        unit circle.
    method : str, optional
        How a continuous w is discretised (default 'zoh': the sampled loop).
    padding : str, optional
        How the d-sample time lead fills the trial's end (``filters.DEFAULT_PADDING``).
    implementation : {'recursive', 'fft'}, optional
        The exact recursive inverse (default) or circular deconvolution (see the module).

    Raises
    ------
    ILCInputError
        Another model type or an unknown implementation.
    """

    def __init__(self, model, method: str = "zoh", padding: str = filters.DEFAULT_PADDING,
                 implementation: str = "recursive"):
        if not isinstance(model, (systems.TransferFunction, systems.DiscreteTransferFunction)):
            raise ILCInputError(
                "model must be a TransferFunction or DiscreteTransferFunction, got "
                f"{type(model).__name__}")
        if implementation not in IMPLEMENTATIONS:
            raise ILCInputError(f"implementation must be one of {IMPLEMENTATIONS}, got "
                                f"{implementation!r}")
        self.model, self.method, self.padding = model, method, filters.check_padding(padding)
        self.implementation = implementation

    def discrete(self, period):
        model = self.model.discretize(period, self.method) if isinstance(
            self.model, systems.TransferFunction) else self.model
        if not np.isclose(model.sample_period, period, rtol=1e-9, atol=0):
            raise ILCInputError(f"model is defined at {model.sample_period} s, trial sampled at "
                                f"{period} s")
        return model

    def _fft_apply(self, series, period):
        n_samples = series.shape[0]
        freqs = np.fft.rfftfreq(n_samples, period)
        response = self.discrete(period).frequency_response(freqs)
        if np.any(np.abs(response) < 1e-12 * np.max(np.abs(response))):
            raise ILCInputError("model response vanishes at a DFT frequency: circular inverse "
                                "undefined")
        return np.fft.irfft(np.fft.rfft(series, axis=0) / response[:, None], n=n_samples, axis=0)

    def parts(self, period):
        model = self.discrete(period)
        num = np.trim_zeros(model.num, "b")
        if not np.any(num):
            raise ILCInputError("cannot invert a model that is identically zero")
        delay = int(np.argmax(np.abs(num) > 1e-12 * np.max(np.abs(num))))
        num = num[delay:]
        zeros = np.roots(num) if num.size > 1 else np.zeros(0)
        if zeros.size and np.max(np.abs(zeros)) >= 1.0 - 1e-9:
            raise ILCInputError(f"model has a zero at z = {zeros[np.argmax(np.abs(zeros))]:.4g} "
                                "on or outside the unit circle: its inverse is unstable "
                                "(non-minimum phase after discretisation)")
        lead = filters.TimeLead((delay - model.shift) * period, padding=self.padding)
        return model.den, num, lead

    def _apply(self, series, period):
        if self.implementation == "fft":
            return self._fft_apply(series, period)
        den, num, lead = self.parts(period)
        # lead first, then the causal inverse from rest: the triangular solve of w's invertible
        # block
        return scipy.signal.lfilter(den, num, lead._apply(series, period), axis=0)

    def _lifted(self, n_samples, period):
        if self.implementation == "fft":
            return self._fft_apply(np.eye(n_samples), period)
        den, num, lead = self.parts(period)
        impulse = scipy.signal.lfilter(den, num, np.r_[1.0, np.zeros(n_samples - 1)])
        return (scipy.linalg.toeplitz(impulse, np.zeros(n_samples))
                @ lead._lifted(n_samples, period))

    def _response(self, freqs, period):
        return 1.0 / self.discrete(period).frequency_response(freqs, period)

    def describe(self):
        return {"type": "InverseModel", "method": self.method, "padding": self.padding,
                "implementation": self.implementation}


class ModelInverse(UpdateLaw):
    """v_{k+1} = alpha[u'_k] + beta[v_k] with alpha = 1/w (or beta/w), on effort.

    Parameters
    ----------
    model_w : model, InverseModel or mapping of str to either
        The closed loop w per joint or one for all (an ``InverseModel`` is used as given).
    beta : filter or mapping of str to filter, optional
        The band-limiting memory filter; default 1.
    learning : {'inverse', 'lowpass_inverse'}, optional
        alpha = 1/w (eq. 11, default) or alpha = beta/w.
    method, padding, implementation : str, optional
        As ``InverseModel`` takes them, for the models given as w.

    Raises
    ------
    ILCInputError
        An unknown learning, or a model or filter the constructors refuse.
    """

    name = "model_inverse"
    injection = INJECTION_EFFORT

    def __init__(self, model_w, beta=1.0, learning: str = "inverse", method: str = "zoh",
                 padding: str = filters.DEFAULT_PADDING, implementation: str = "recursive"):
        if learning not in LEARNINGS:
            raise ILCInputError(f"learning must be one of {LEARNINGS}, got {learning!r}")
        self.learning = learning

        def convert(model):
            return (model if isinstance(model, InverseModel)
                    else InverseModel(model, method, padding, implementation))
        self.inverse = PerJoint(model_w, "model_w", convert)
        self.beta = per_joint_filters(beta, "beta")

    def alpha(self, joint):
        inverse = self.inverse.for_joint(joint)
        return (inverse if self.learning == "inverse"
                else filters.Cascade(inverse, self.beta.for_joint(joint)))

    def parameters(self):
        return {"inverse": self.inverse.describe(_describe_filter),
                "beta": self.beta.describe(_describe_filter), "learning": self.learning}

    def contraction_terms(self, joint):
        return ContractionTerms(self.beta.for_joint(joint), self.alpha(joint), "feedback_effort",
                                PLANT_CLOSED_LOOP)

    def _next_values(self, trial, memory):
        effort = trial.require("feedback_effort", self.name)
        period = trial.sample_period
        learned = apply_per_joint(self.inverse, effort, trial.joint_names, period)
        if self.learning == "lowpass_inverse":
            learned = apply_per_joint(self.beta, learned, trial.joint_names, period)
        return learned + apply_per_joint(self.beta, memory.values, trial.joint_names, period), {}
