"""Oh, Bien, Suh 1988: iteration-domain least squares plus an inverse model (eq. 8-15).

For every sample time t (time frozen) the rows of [A(t) B(t)] of xdot = A x + B u are
estimated by recursive least squares over iterations from psi_k = [x_k; u_k] and y_k = xdot_k
(eq. 8-10); then u_hat_k = B~_k^+ (edot_k - A~_k e_k) (eq. 14) and u_{k+1} = u_k + u_hat_k (15).
The estimate is updated with trial k before u_hat_k is computed (the paper's A~_k uses the data
of iterations 1..k).

State x = [q; qdot] over all joints (n = 2 J), input u (m = J): the trial's ``command`` if
recorded (the total effort, which is what B multiplies), else its ``feedforward``. xdot =
[qdot; qddot] with qddot the recorded acceleration, else numpy.gradient of the velocity.
e = x^D - x, edot = xdot^D - xdot from reference(_velocity, _acceleration), each missing
derivative replaced by numpy.gradient of the one below (reported in diagnostics).

``regression``:
* 'absolute' (the paper): y = theta psi. Right for a linear plant with no offset (Example 1).
* 'difference': Delta xdot = A Delta x + B Delta u between successive trials. For a nonlinear
  plant linearised along the trajectory (Example 2: gravity, the modelled torque tau^N added to
  u) the absolute relation has an intercept and the absolute fit is biased; differences cancel
  it. The first trial only stores data.
* 'affine': y = A x + B u + c(t), an intercept per sample estimated alongside.

``forgetting_form``: 'paper' is eq. (9)-(10) as printed, in which alpha weights the newest
measurement (1/alpha in the gain, no division of S by alpha: alpha < 1 means trusting new data
less, a weighted least squares); 'exponential' is the usual exponential forgetting
S <- (S - ...)/alpha with alpha in the denominator (old data forgotten). Both agree at alpha = 1.
"""

from __future__ import annotations

import numpy as np

from .. import filters
from ..trial import INJECTION_EFFORT, ILCInputError
from .base import ContractionTerms, StatefulLaw

REGRESSIONS = ("absolute", "difference", "affine")
FORGETTING_FORMS = ("paper", "exponential")


def _per_sample(name, value, shape, n_samples):
    array = np.asarray(value, dtype=float)
    if array.shape == shape:
        array = np.broadcast_to(array, (n_samples,) + shape)
    elif array.shape != (n_samples,) + shape:
        raise ILCInputError(f"{name}: expected shape {shape} or {(n_samples,) + shape}, got "
                            f"{array.shape}")
    if not np.all(np.isfinite(array)):
        raise ILCInputError(f"{name}: contains NaN or infinite values")
    return np.array(array)


class OhBienSuh(StatefulLaw):
    """Oh-Bien-Suh's law: per-sample recursive least squares of [A(t) B(t)] over iterations,
    then u_{k+1} = u_k + B~^+ (edot - A~ e). Its estimate is its ``state()``.

    Parameters
    ----------
    initial_A : array_like, shape (n, n) or (n_samples, n, n)
        Initial estimate of A, one for all samples or one per sample; n = 2 m.
    initial_B : array_like, shape (n, m) or (n_samples, n, m)
        Initial estimate of B; m is the number of joints.
    initial_covariance : float or array_like, optional
        Initial covariance S: a positive scalar (times the identity, default 1e4), a (p, p)
        matrix or one per sample (p regressors).
    forgetting : float or array_like of shape (n,), optional
        Forgetting factor per state row, in (0, 1]; default 1 (no forgetting).
    regression : {'absolute', 'difference', 'affine'}, optional
        What is regressed (see the module's docstring); default 'absolute', the paper's.
    forgetting_form : {'paper', 'exponential'}, optional
        Eq. (9)-(10) as printed (default) or the usual exponential forgetting.
    rcond : float, optional
        Cut-off of the pseudo-inverse of B~ (``numpy.linalg.pinv``), default 1e-10.

    Raises
    ------
    ILCInputError
        Shapes that do not fit x = [q; qdot], an unknown option, or forgetting outside (0, 1].
    """

    name = "oh_bien_suh"
    injection = INJECTION_EFFORT

    def __init__(self, initial_A, initial_B, initial_covariance=1e4, forgetting=1.0,
                 regression: str = "absolute", forgetting_form: str = "paper",
                 rcond: float = 1e-10):
        self.initial_A = np.asarray(initial_A, dtype=float)
        self.initial_B = np.asarray(initial_B, dtype=float)
        if (self.initial_A.ndim not in (2, 3)
                or self.initial_A.shape[-1] != self.initial_A.shape[-2]):
            raise ILCInputError("initial_A: expected (n, n) or (n_samples, n, n), got "
                                f"{self.initial_A.shape}")
        self.n_states = self.initial_A.shape[-1]
        if self.initial_B.ndim not in (2, 3) or self.initial_B.shape[-2] != self.n_states:
            raise ILCInputError(
                f"initial_B: expected ({self.n_states}, m) or (n_samples, {self.n_states}, m), "
                f"got {self.initial_B.shape}")
        self.n_inputs = self.initial_B.shape[-1]
        if self.n_states != 2 * self.n_inputs:
            raise ILCInputError(f"state x = [q; qdot] needs n = 2 m, got n = {self.n_states}, m = "
                                f"{self.n_inputs}")
        if regression not in REGRESSIONS:
            raise ILCInputError(f"regression must be one of {REGRESSIONS}, got {regression!r}")
        if forgetting_form not in FORGETTING_FORMS:
            raise ILCInputError(f"forgetting_form must be one of {FORGETTING_FORMS}, got "
                                f"{forgetting_form!r}")
        self.regression, self.forgetting_form, self.rcond = (regression, forgetting_form,
                                                             float(rcond))
        forgetting = np.broadcast_to(np.asarray(forgetting, dtype=float), (self.n_states,)).copy()
        if not np.all((forgetting > 0) & (forgetting <= 1)):
            raise ILCInputError(f"forgetting factors must be in (0, 1], got {forgetting.tolist()}")
        self.forgetting = forgetting
        self.n_regressors = self.n_states + self.n_inputs + (1 if regression == "affine" else 0)
        self.initial_covariance = initial_covariance
        self.reset()

    def state(self) -> dict:
        """The estimate (theta, covariances, last trial for 'difference') as named arrays."""
        if self.theta is None:
            return {"n_updates": np.array(self.n_updates)}
        arrays = {"n_updates": np.array(self.n_updates), "theta": self.theta,
                  "forgetting_values": np.array(sorted(self.covariance))}
        for i, value in enumerate(sorted(self.covariance)):
            rows, covariance = self.covariance[value]
            arrays[f"covariance_rows_{i}"], arrays[f"covariance_{i}"] = rows, covariance
        if self.previous is not None:
            arrays["previous_psi"], arrays["previous_rate"] = self.previous
        return arrays

    def load_state(self, arrays) -> None:
        """Continue from ``state()``'s arrays (the initial model when they hold no estimate)."""
        self.reset()
        self.n_updates = int(arrays["n_updates"])
        if "theta" not in arrays:
            return
        self.theta = np.array(arrays["theta"], dtype=float)
        self.covariance = {float(value): (np.array(arrays[f"covariance_rows_{i}"]),
                                          np.array(arrays[f"covariance_{i}"], dtype=float))
                           for i, value in enumerate(
                               np.asarray(arrays["forgetting_values"]).tolist())}
        if "previous_psi" in arrays:
            self.previous = (np.array(arrays["previous_psi"], dtype=float),
                             np.array(arrays["previous_rate"], dtype=float))

    def reset(self) -> None:
        """Forget every estimate: the next update starts from the initial model."""
        self.theta = None          # (N, n, p): rows [a^i b^i (c^i)] of eq. (5)
        self.covariance = None     # {forgetting value: (rows, S of shape (N, p, p))}
        self.previous = None       # (psi, y) of the last trial, for 'difference'
        self.n_updates = 0

    def parameters(self):
        return {"regression": self.regression, "forgetting": self.forgetting.tolist(),
                "forgetting_form": self.forgetting_form, "n_states": self.n_states,
                "n_inputs": self.n_inputs}

    def contraction_terms(self, joint):
        return ContractionTerms(filters.Gain(1.0), None, "state_error",
                                "time-varying multivariable inverse model: no per-joint LTI "
                                "certificate")

    def _initialise(self, n_samples):
        p = self.n_regressors
        theta = np.zeros((n_samples, self.n_states, p))
        theta[:, :, : self.n_states] = _per_sample("initial_A", self.initial_A,
                                                   (self.n_states,) * 2, n_samples)
        theta[:, :, self.n_states: self.n_states + self.n_inputs] = _per_sample(
            "initial_B", self.initial_B, (self.n_states, self.n_inputs), n_samples)
        covariance = np.asarray(self.initial_covariance, dtype=float)
        if covariance.ndim == 0:
            if not covariance > 0:
                raise ILCInputError("initial_covariance must be positive, got "
                                    f"{self.initial_covariance!r}")
            covariance = covariance * np.eye(p)
        covariance = _per_sample("initial_covariance", covariance, (p, p), n_samples)
        self.theta = theta
        self.covariance = {}
        for value in np.unique(self.forgetting):
            rows = np.flatnonzero(self.forgetting == value)
            self.covariance[float(value)] = (rows, covariance.copy())

    def _signals(self, trial, memory):
        period = trial.sample_period
        derivative = filters.Derivative()
        numerical = []

        def pick(field, below):
            value = getattr(trial, field)
            if value is None:
                numerical.append(field)
                return derivative.apply(below, period)
            return value

        velocity = trial.require("velocity", self.name)
        acceleration = pick("acceleration", velocity)
        reference_velocity = pick("reference_velocity", trial.reference)
        reference_acceleration = pick("reference_acceleration", reference_velocity)
        # The input is the feedforward the memory applied, not the total command: a feedback loop
        # around the arm (the controller's PD) is a function of the state, which the estimate of A
        # absorbs; what the learner can change from trial to trial is the feedforward. Without
        # feedback (the paper's tau = tau^N + u_k, tau^N along the reference) the two regress
        # alike.
        inputs = trial.feedforward
        state = np.hstack([trial.position, velocity])
        state_rate = np.hstack([velocity, acceleration])
        error = np.hstack([trial.reference, reference_velocity]) - state
        error_rate = np.hstack([reference_velocity, reference_acceleration]) - state_rate
        return state, state_rate, inputs, error, error_rate, numerical

    def _estimate(self, psi, y):
        for value, (rows, covariance) in self.covariance.items():
            s_psi = np.einsum("tij,tj->ti", covariance, psi)
            quadratic = np.einsum("ti,ti->t", psi, s_psi)
            denominator = (1.0 / value if self.forgetting_form == "paper" else value) + quadratic
            gain = s_psi / denominator[:, None]
            residual = y[:, rows] - np.einsum("trj,tj->tr", self.theta[:, rows], psi)
            self.theta[:, rows] += residual[:, :, None] * gain[:, None, :]
            covariance -= s_psi[:, :, None] * gain[:, None, :]
            if self.forgetting_form == "exponential":
                covariance /= value

    def _next_values(self, trial, memory):
        n_samples = trial.n_samples
        if trial.n_joints != self.n_inputs:
            raise ILCInputError(f"{self.name}: model has {self.n_inputs} inputs, trial has "
                                f"{trial.n_joints} joints")
        if self.theta is None:
            self._initialise(n_samples)
        elif self.theta.shape[0] != n_samples:
            raise ILCInputError(f"{self.name}: estimates are for {self.theta.shape[0]} samples, "
                                f"trial has {n_samples}")
        state, state_rate, inputs, error, error_rate, numerical = self._signals(trial, memory)
        psi = np.hstack([state, inputs]
                        + ([np.ones((n_samples, 1))] if self.regression == "affine" else []))
        estimated = True
        if self.regression == "difference":
            if self.previous is None:
                estimated = False
            else:
                self._estimate(psi - self.previous[0], state_rate - self.previous[1])
            self.previous = (psi, state_rate)
        else:
            self._estimate(psi, state_rate)
        self.n_updates += 1
        a_estimate = self.theta[:, :, : self.n_states]
        b_estimate = self.theta[:, :, self.n_states: self.n_states + self.n_inputs]
        target = error_rate - np.einsum("tij,tj->ti", a_estimate, error)
        b_pinv = np.linalg.pinv(b_estimate, rcond=self.rcond)
        correction = np.einsum("tij,tj->ti", b_pinv, target)
        singular = np.linalg.svd(b_estimate, compute_uv=False)
        diagnostics = {"estimated": estimated, "numerical_derivatives": numerical,
                       "min_singular_value_B": float(singular[:, -1].min()),
                       "correction_max_abs": float(np.max(np.abs(correction)))}
        return memory.values + correction, diagnostics

    def estimates(self):
        """(A~, B~) per sample, shapes (N, n, n) and (N, n, m); None before the first update."""
        if self.theta is None:
            return None
        return (self.theta[:, :, : self.n_states].copy(),
                self.theta[:, :, self.n_states: self.n_states + self.n_inputs].copy())
