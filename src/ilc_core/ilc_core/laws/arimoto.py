"""Arimoto-type laws: u_{k+1} = u_k + Gamma_p e_k + Gamma_d de_k/dt (+ Gamma_i int e_k).

P-, D- and PD-type (Arimoto, Kawamura, Miyazaki 1984; Kavli eq. 1). ``output`` chooses what
e is: 'position' (e = reference - position) or 'velocity' (e = reference_velocity - velocity,
as in Oh-Bien-Suh's comparison, where the output is y = x2 and the law is D-type on it).

de/dt: from recorded derivatives when both are in the trial (reference_velocity and velocity
for output 'position'; reference_acceleration and acceleration for 'velocity'), otherwise the
numerical derivative numpy.gradient (central inside, one-sided at the ends), the
``filters.Derivative`` the certificate uses. With recorded derivatives the certificate's
numerical derivative is an approximation, close below a tenth of the sample rate.
"""

from __future__ import annotations

import numpy as np

from .. import filters
from ..trial import INJECTION_EFFORT, ILCInputError
from .base import ContractionTerms, UpdateLaw, check_injection, per_joint_gains

OUTPUTS = ("position", "velocity")


class Arimoto(UpdateLaw):
    """u_{k+1} = u_k + Gamma_p e_k + Gamma_d de_k/dt + Gamma_i int e_k, per joint.

    Parameters
    ----------
    p_gain, d_gain, i_gain : float or mapping of str to float, optional
        Proportional, derivative and integral learning gains: one for all joints or
        joint name -> gain. Default 0.
    output : {'position', 'velocity'}, optional
        What the error e is taken on; default 'position'.
    injection : str, optional
        Where the memory is played, one of ``trial.INJECTIONS``; default 'effort'.

    Raises
    ------
    ILCInputError
        A gain that is not a finite real number, an unknown output or injection.
    """

    name = "arimoto"

    def __init__(self, p_gain=0.0, d_gain=0.0, i_gain=0.0, output: str = "position",
                 injection: str = INJECTION_EFFORT):
        self.p_gain = per_joint_gains(p_gain, "p_gain")
        self.d_gain = per_joint_gains(d_gain, "d_gain")
        self.i_gain = per_joint_gains(i_gain, "i_gain")
        if output not in OUTPUTS:
            raise ILCInputError(f"output must be one of {OUTPUTS}, got {output!r}")
        self.output = output
        self.injection = check_injection(injection)

    def parameters(self):
        describe = lambda value: value  # noqa: E731 - gains describe themselves
        return {"p_gain": self.p_gain.describe(describe), "d_gain": self.d_gain.describe(describe),
                "i_gain": self.i_gain.describe(describe), "output": self.output,
                "injection": self.injection}

    def contraction_terms(self, joint):
        p, d, i = (self.p_gain.for_joint(joint), self.d_gain.for_joint(joint),
                   self.i_gain.for_joint(joint))
        parts = [filters.Gain(p)]
        if d:
            parts.append(filters.Cascade(filters.Derivative(), filters.Gain(d)))
        if i:
            parts.append(filters.Cascade(filters.CumulativeIntegral(), filters.Gain(i)))
        learning = parts[0] if len(parts) == 1 else filters.ParallelSum(*parts)
        plant = f"P: from the injected {self.injection} to the measured {self.output}"
        return ContractionTerms(filters.Gain(1.0), learning, f"{self.output}_error", plant)

    def _errors(self, trial):
        if self.output == "position":
            error = trial.error
            derivative_pair = (trial.reference_velocity, trial.velocity)
        else:
            reference_velocity = trial.require("reference_velocity", self.name)
            error = reference_velocity - trial.require("velocity", self.name)
            derivative_pair = (trial.reference_acceleration, trial.acceleration)
        if not any(self.d_gain.for_joint(joint) for joint in trial.joint_names):
            return error, np.zeros_like(error), "unused"
        if derivative_pair[0] is not None and derivative_pair[1] is not None:
            return error, derivative_pair[0] - derivative_pair[1], "recorded"
        return error, filters.Derivative().apply(error, trial.sample_period), "numerical"

    def _next_values(self, trial, memory):
        names = trial.joint_names
        gains = {key: np.array([getattr(self, key).for_joint(joint) for joint in names])
                 for key in ("p_gain", "d_gain", "i_gain")}
        error, error_rate, source = self._errors(trial)
        change = gains["p_gain"] * error + gains["d_gain"] * error_rate
        if np.any(gains["i_gain"]):
            change = change + gains["i_gain"] * filters.CumulativeIntegral().apply(
                error, trial.sample_period)
        return memory.values + change, {"error_derivative": source}
