"""Constrained norm-optimal ILC: each trial's norm-optimal step, optimised within bounds.

Each update solves, per joint,

    min ||e_{k+1}||_Q^2 + ||u_{k+1} - u_k||_R^2   subject to   |u_{k+1}| <= max_abs,
                                                             |u_{k+1} - u_k| <= max_change

on the lifted model e_{k+1} = e_k - G (u_{k+1} - u_k): the bounds are part of the optimisation
(the samples the bounds stop are compensated by the free ones), not a clip of the
unconstrained update afterwards.

Method, and why: both bounds are boxes on the step x = u_{k+1} - u_k (their intersection,
sample by sample), so the problem is a box-constrained QP whose Hessian G^T Q G + R the banded
solver of ``norm_optimal_solver`` already factors exactly. ``norm_optimal_box`` solves it by a
primal-dual active set method whose every step is that banded solve with the bounded samples
fixed: exact (the optimality conditions hold to rounding, 1e-12 of the dense QP measured at
1,000 samples), a handful of O(N m^2) factorisations at 22,501 samples, and one solve when no
bound is active (then it is the unconstrained update). scipy.optimize.lsq_linear ('trf' with a
LinearOperator) was measured first: 1e-6 of the dense QP at 1,000 samples, but ~36 s per update
at 22,501 (its inner LSMR on this loop), against ~0.3-0.7 s per joint here (6-9 LUs).

A memory that starts outside max_abs (a limit lowered under a stored memory) cannot meet both
bounds on the samples where |u_k| > max_abs + max_change: there the memory bound wins, the step
goes to the memory bound and is larger than max_change.

ADMM (``norm_optimal_rate``) is the fallback where the active set method does not settle (its
sets can cycle for a tiny r_weight): it converges for any r > 0, and is polished by the active
set method started from the sets its multipliers point at. ``diagnostics['method']`` says per
joint which answered ('active_set' or 'admm').

Not offered: a rate bound |u_{k+1}[n+1] - u_{k+1}[n]| / T <= max_rate. It bounds a difference of
the next memory, not a box on x; ``norm_optimal_rate.rate_step`` solves that QP (ADMM with the
banded solve as its x-step, polished exactly by ``norm_optimal_rate_polish``) and agrees with a
dense KKT point at 1,000 samples, but on the 1989 loop at 22,501 samples the polish settled on
the first two trials only (the third ran past 1,900 ADMM iterations, measured), so the law does
not take the key.

Certificate: ``contraction_terms`` are the unconstrained law's (the learning operator
K = (G^T Q G + R)^{-1} G^T Q), so the frequency and lifted certificates cover the unconstrained
step. The bounded step is the projection of the unconstrained step, in the norm of
H = G^T Q G + R, onto the convex set of allowed steps, which contains 0 (for a memory within its
bound): a projection onto a convex set is non-expansive, so the bounded step is never larger
than the unconstrained one in the H norm, and the model's predicted cost never rises (x = 0 is
allowed): ||e_{k+1}||_Q <= ||e_k||_Q on the model. With the memory bound alone the iteration
is the proximal point method (in the R norm) on min ||e||_Q^2 over |u| <= max_abs, so on the
model the error converges to that constrained optimum; a change bound only shortens the steps
(the tests show the same limit, to rounding, with both). What it does not give: the
certificate's contraction is in the 2 norm (frequency, lifted spectral norm) of a linear map;
composed with a projection in the H norm it does not prove monotone convergence on a plant that
differs from the model, so on a mismatched plant the certificate is evidence about the
unconstrained step only.

``norm_optimal_box.bounded_step`` is the projection itself (one joint, any box on the step), for
any caller that must keep a memory within limits.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..trial import INJECTION_EFFORT, ILCInputError
from . import norm_optimal_solver as solver_module
from .base import PerJoint
from .norm_optimal import NormOptimal
from .norm_optimal_box import ActiveSetNotSettled, bounded_step
from .norm_optimal_rate import box_step


def _limit(value, what):
    if value is None:
        return np.inf
    value = float(value)
    if not value > 0:
        raise ILCInputError(f"norm-optimal (constrained): {what} must be > 0 (or absent), got "
                            f"{value!r}")
    return value


def _per_joint_limits(spec, what):
    if isinstance(spec, Mapping):
        return PerJoint({name: _limit(value, what) for name, value in spec.items()}, what)
    return PerJoint(_limit(spec, what), what)


def step_box(memory: np.ndarray, max_abs: float, max_change: float):
    """The allowed steps x of one joint, lower <= x <= upper: |u + x| <= max_abs and
    |x| <= max_change; where both cannot hold, the memory bound (the step to it)."""
    memory_lower, memory_upper = -max_abs - memory, max_abs - memory
    lower = np.maximum(memory_lower, -max_change)
    upper = np.minimum(memory_upper, max_change)
    empty = lower > upper
    nearest = np.clip(0.0, memory_lower, memory_upper)
    return np.where(empty, nearest, lower), np.where(empty, nearest, upper)


class NormOptimalConstrained(NormOptimal):
    name = "norm_optimal_constrained"

    def __init__(self, plant, q_weight=1.0, r_weight=None, max_abs=None, max_change=None,
                 injection: str = INJECTION_EFFORT,
                 relative_r: float = solver_module.DEFAULT_RELATIVE_R):
        """Norm-optimal with bounds on the memory and on its change per trial.

        Parameters
        ----------
        plant, q_weight, r_weight, injection, relative_r
            As ``NormOptimal`` (the plant must be a causal difference equation: the banded
            solver; weights diagonal, r > 0).
        max_abs : float, mapping of str to float, or None, optional
            |u_{k+1}| <= max_abs per joint (None: no bound), in the memory's unit.
        max_change : float, mapping of str to float, or None, optional
            |u_{k+1} - u_k| <= max_change per joint (None: no bound).

        Raises
        ------
        ILCInputError
            A limit that is not > 0; at update time, a plant the banded solver cannot take,
            or a fallback ADMM that did not converge.
        """
        super().__init__(plant, q_weight, r_weight, injection=injection, solver="banded",
                         relative_r=relative_r)
        self.max_abs, self.max_change = max_abs, max_change
        self.abs_limits = _per_joint_limits(max_abs, "max_abs")
        self.change_limits = _per_joint_limits(max_change, "max_change")

    def parameters(self):
        def listed(limit):
            if isinstance(limit, Mapping):
                return {name: None if value is None else float(value)
                        for name, value in limit.items()}
            return None if limit is None else float(limit)
        return {**super().parameters(), "max_abs": listed(self.max_abs),
                "max_change": listed(self.max_change)}

    def _joint_step(self, banded, joint, error, memory):
        """(step, method) of one joint."""
        max_abs = self.abs_limits.for_joint(joint)
        max_change = self.change_limits.for_joint(joint)
        lower, upper = step_box(memory, max_abs, max_change)
        try:
            return bounded_step(banded, error, lower, upper), "active_set"
        except ActiveSetNotSettled:
            # the active sets cycle (a tiny r_weight): ADMM converges for any r > 0
            return box_step(banded, error, lower, upper), "admm"

    def _next_values(self, trial, memory):
        values = memory.values.copy()
        iterations, active, methods, admm_iterations = {}, {}, {}, {}
        for gain, columns in self.gains.groups(trial.joint_names):
            banded = gain.banded(trial.n_samples, trial.sample_period)
            for column in columns:
                joint = trial.joint_names[column]
                step, method = self._joint_step(banded, joint, trial.error[:, column],
                                                memory.values[:, column])
                values[:, column] += step.step
                methods[joint], active[joint] = method, step.active
                if method == "active_set":
                    iterations[joint] = step.iterations
                else:
                    admm_iterations[joint] = step.iterations
        diagnostics = {"active_set_iterations": iterations, "bounded_samples": active,
                       "method": methods}
        if admm_iterations:
            diagnostics["admm_iterations"] = admm_iterations
        return values, diagnostics
