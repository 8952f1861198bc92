"""The Oh-Bien-Suh 1988 two-link arm's loop, linearised along the reference: a MIMO LTV model.

The loop is ``simulation.TorqueLoop``'s: per sample k the joint PD (if any) on the sampled state,
held over the step, plus the open-loop torque (nominal + memory v) held ('zoh') or on the
straight line to the next sample ('foh'), integrated by the same explicit Runge-Kutta step. Its
deviation from the trajectory that follows the reference exactly is, to first order,

    x_{k+1} = A_k x_k + B0_k v_k + B1_k v_{k+1},     y_k = [I 0] x_k    (x = [q; q'], y = q)

with both joints' efforts in, both positions out, and every cross term of the inertia, Coriolis
and gravity coupling in A_k, B0_k, B1_k (B1 = 0 for 'zoh'). It is written in the standard form
the norm-optimal solver takes, by xi_k = x_k - B1_{k-1} v_k (B1_{-1} = 0, the trial starts
repositioned: x_0 = 0):

    xi_{k+1} = A_k xi_k + (A_k B1_{k-1} + B0_k) v_k,    y_k = C xi_k + C B1_{k-1} v_k.

Why LTV along the reference and not LTI about one point: the reference (eq. 28) swings joint 2
through 50 degrees and joint 1 through 48, so the inertia D(theta2) (its coupling term D12 by
a factor of ~1.6), the gravity stiffness and the Coriolis terms change along the trial; one
operating point would be wrong by that much at the trial's other end. The operating point is
the state on the reference with the torque the linearised arm needs to follow it exactly
(its inverse dynamics): where ILC converges to, so the model is exact in the limit (the
modelled arm's linearisation is what a law may know; the true arm's is what a certificate
checks against).

Why the Jacobians are complex-step derivatives of the discrete step (not finite differences of
the real step, not continuous Jacobians): they are the derivative of the very map the engine
integrates (same RK scheme, hold and PD timing), exact to rounding (no step-size trade-off: the
torque column is ~1e-6 of the state, which a real difference would resolve to ~1e-6 relative
only). That needs the dynamics of eq. (27) on complex numbers, which ``TwoLinkArm1988`` casts
to float; ``_accelerations`` is eq. (27) again, and the test checks it against the arm's own
``forward_dynamics``.
"""

from __future__ import annotations

import dataclasses
import numpy as np

from ..trial import ILCInputError
from .two_link_1988 import TwoLinkArm1988

__all__ = ["LinearisedLoop", "linearise_loop", "linearise_torque_loop"]

COMPLEX_STEP = 1e-30


@dataclasses.dataclass(frozen=True)
class LinearisedLoop:
    """xi_{t+1} = A_t xi_t + B_t v_t, y_t = C xi_t + D_t v_t from xi_0 = 0, t = 0..N-1.

    Attributes
    ----------
    joint_names : tuple of str
        The inputs (efforts) and the outputs (positions), in this order.
    sample_period : float
        s.
    a, b, d : numpy.ndarray
        Shapes (N, n, n), (N, n, m), (N, p, m).
    c : numpy.ndarray
        (p, n), constant.
    description : str
        Which arm and loop, for reports.
    """

    joint_names: tuple
    sample_period: float
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    description: str = ""

    @property
    def n_samples(self) -> int:
        return self.a.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.b.shape[2]

    @property
    def n_outputs(self) -> int:
        return self.c.shape[0]

    def apply(self, inputs: np.ndarray) -> np.ndarray:
        """G v: (N, m) or (N, m, k) inputs -> (N, p) or (N, p, k) outputs."""
        inputs = np.asarray(inputs, dtype=float)
        columns = inputs.reshape(inputs.shape[0], inputs.shape[1], -1)
        state = np.zeros((self.a.shape[1], columns.shape[2]))
        out = np.empty((self.n_samples, self.n_outputs, columns.shape[2]))
        for t in range(self.n_samples):
            out[t] = self.c @ state + self.d[t] @ columns[t]
            state = self.a[t] @ state + self.b[t] @ columns[t]
        return out.reshape((self.n_samples, self.n_outputs) + inputs.shape[2:])

    def apply_transpose(self, outputs: np.ndarray) -> np.ndarray:
        """G^T w: the adjoint recursion backwards in time, (N, p[, k]) -> (N, m[, k])."""
        outputs = np.asarray(outputs, dtype=float)
        columns = outputs.reshape(outputs.shape[0], outputs.shape[1], -1)
        costate = np.zeros((self.a.shape[1], columns.shape[2]))
        out = np.empty((self.n_samples, self.n_inputs, columns.shape[2]))
        for t in range(self.n_samples - 1, -1, -1):
            out[t] = self.d[t].T @ columns[t] + self.b[t].T @ costate
            costate = self.a[t].T @ costate + self.c.T @ columns[t]
        return out.reshape((self.n_samples, self.n_inputs) + outputs.shape[2:])

    def lifted_matrix(self) -> np.ndarray:
        """The dense lifted G, (N p, N m), joints stacked: row i N + t is output i at sample t,
        column j N + s input j at sample s. For tests and short trials only (N^2 memory)."""
        n, m = self.n_samples, self.n_inputs
        identity = np.eye(n * m).reshape(m, n, n * m).transpose(1, 0, 2)   # (N, m, N m)
        response = self.apply(identity)                                      # (N, p, N m)
        return response.transpose(1, 0, 2).reshape(self.n_outputs * n, n * m)

    def block(self, output: int, input_: int) -> "LinearisedLoop":
        """The SISO block G_{output, input}: the same states, one input column, one output row."""
        return LinearisedLoop((self.joint_names[output],), self.sample_period, self.a,
                              self.b[:, :, input_:input_ + 1], self.c[output:output + 1],
                              self.d[:, output:output + 1, input_:input_ + 1],
                              f"{self.description} [block {output},{input_}]")


def _accelerations(arm: TwoLinkArm1988, theta, theta_dot, torque):
    """Eq. (27) solved for theta'' on any (complex) arrays, last axis the joints."""
    p = arm.parameters
    m1, m2, length = p.mass1, p.mass2, p.length
    h = m2 * length * length
    d11_0, d22 = m1 * length * length / 3 + 4 * h / 3, h / 3
    g1, g2 = (0.5 * m1 + m2) * p.gravity * length, 0.5 * m2 * p.gravity * length
    sign = -1.0 if arm.coriolis_form == "derived" else 1.0
    th1, th2, w1, w2 = theta[..., 0], theta[..., 1], theta_dot[..., 0], theta_dot[..., 1]
    s2, c2 = np.sin(th2), np.cos(th2)
    r1 = torque[..., 0] - h * s2 * (sign * 0.5 * w2 * w2 - w1 * w2) + g1 * np.cos(th1) + \
        g2 * np.cos(th1 + th2)
    r2 = torque[..., 1] - 0.5 * h * s2 * w1 * w1 + g2 * np.cos(th1 + th2)
    d11, d12 = d11_0 + h * c2, d22 + 0.5 * h * c2
    determinant = d11 * d22 - d12 * d12
    return np.stack([(d22 * r1 - d12 * r2) / determinant, (d11 * r2 - d12 * r1) / determinant],
                    axis=-1)


def _step(arm, state, feedback, start_torque, end_torque, period, hold, method, substeps):
    """One sample of TorqueLoop on stacked states (..., 4): PD effort held, open-loop torque
    held or linear between the samples; the integrator of ``models.integration``."""
    n = 2

    def derivatives(x, fraction):
        torque = feedback + (start_torque if hold == "zoh"
                             else start_torque + fraction * (end_torque - start_torque))
        return np.concatenate([x[..., n:], _accelerations(arm, x[..., :n], x[..., n:], torque)],
                              axis=-1)

    h = 1.0 / substeps
    x = state
    for index in range(substeps):
        s = index * h
        if method == "rk2":
            k1 = derivatives(x, s)
            k2 = derivatives(x + h * period * k1, s + h)
            x = x + 0.5 * h * period * (k1 + k2)
        else:
            k1 = derivatives(x, s)
            k2 = derivatives(x + 0.5 * h * period * k1, s + 0.5 * h)
            k3 = derivatives(x + 0.5 * h * period * k2, s + 0.5 * h)
            k4 = derivatives(x + h * period * k3, s + h)
            x = x + (h * period / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def linearise_torque_loop(arm: TwoLinkArm1988, reference, kp=None, kd=None,
                          input_hold: str = "foh", integrator: str = "rk4", substeps: int = 1,
                          description: str = "") -> LinearisedLoop:
    """The loop of ``arm`` (joint PD kp, kd or none), linearised along ``reference``.

    Parameters
    ----------
    arm : TwoLinkArm1988
        Whose dynamics (the modelled arm for a law's model, the true one for a certificate).
    reference : trajectories.Reference
        Positions, velocities, accelerations of both joints.
    kp, kd : array_like or None
        The joint PD's gains (N m/rad, N m s/rad); None: no PD (tau = tau^N + u).
    input_hold, integrator, substeps
        As TorqueLoop simulates.
    description : str, optional
        For reports.

    Returns
    -------
    LinearisedLoop
        From both joints' injected effort to both positions, cross terms included.
    """
    if input_hold not in ("foh", "zoh") or integrator not in ("rk2", "rk4") or substeps < 1:
        raise ILCInputError(f"linearisation: input_hold {input_hold!r}, integrator "
                            f"{integrator!r}, substeps {substeps!r} not one TorqueLoop runs")
    if len(reference.joint_names) != 2:
        raise ILCInputError(f"linearisation: the two-link arm needs a 2-joint reference, got "
                            f"{list(reference.joint_names)}")
    period = float(reference.sample_period)
    gains = (np.zeros((2, 2)) if kp is None
             else np.array([np.broadcast_to(kp, 2), np.broadcast_to(kd, 2)], float))
    position = np.asarray(reference.position, float)
    velocity = np.asarray(reference.velocity, float)
    torque = arm.inverse_dynamics(position, velocity, reference.acceleration)
    torque = np.concatenate([torque, torque[-1:]])       # the engine holds the last sample
    state = np.concatenate([position, velocity], axis=1)  # (N, 4)
    # 8 complex-step directions at once: 4 of the state, 2 of v_k, 2 of v_{k+1}
    directions = np.eye(8) * COMPLEX_STEP * 1j
    x = state[None] + directions[:, None, :4]
    start = torque[None, :-1] + directions[:, None, 4:6]
    end = torque[None, 1:] + directions[:, None, 6:8]
    # the PD on the sampled state, held; zero on the reference, its derivative -kp, -kd
    feedback = -(gains[0] * (x[..., :2] - position) + gains[1] * (x[..., 2:] - velocity))
    stepped = _step(arm, x, feedback, start, end, period, input_hold, integrator, int(substeps))
    jacobian = stepped.imag / COMPLEX_STEP                 # (8, N, 4): d x_{k+1} / d direction
    a = jacobian[:4].transpose(1, 2, 0)                    # (N, 4, 4)
    b_now = jacobian[4:6].transpose(1, 2, 0)               # (N, 4, 2)
    b_next = jacobian[6:8].transpose(1, 2, 0)
    previous = np.concatenate([np.zeros((1, 4, 2)), b_next[:-1]])   # B1_{k-1}, B1_{-1} = 0
    c = np.hstack([np.eye(2), np.zeros((2, 2))])
    return LinearisedLoop(tuple(reference.joint_names), period, a, a @ previous + b_now, c,
                          c @ previous, description)


def linearise_loop(loop, reference, arm: TwoLinkArm1988 = None,
                   description: str = "") -> LinearisedLoop:
    """A ``simulation.TorqueLoop`` of the two-link arm (its PD, hold, integrator) linearised
    along ``reference``, with ``arm``'s dynamics (default: the arm the loop simulates, the true
    one: what a certificate checks against)."""
    arm = loop.plant if arm is None else arm
    if not isinstance(arm, TwoLinkArm1988) or getattr(loop, "injection", "effort") != "effort":
        raise ILCInputError("linearisation: defined for the two-link arm of 1988 with an effort "
                            "memory")
    pd = loop.pd
    return linearise_torque_loop(arm, reference, None if pd is None else pd.kp,
                                 None if pd is None else pd.kd, loop.input_hold,
                                 loop.integrator, loop.substeps, description)
