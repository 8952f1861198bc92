"""Joint PD (1989 eq. 14) and motor PD (1992 eqs. 2-3)."""
import numpy as np
import pytest

from ilc_core.control import JointPD, MotorPD, amp_gains_to_torque, saturate
from ilc_core.models import ElasticArm1992
from ilc_core.trial import ILCInputError


def test_table_1_gains_convert_to_torque_gains():
    np.testing.assert_allclose(amp_gains_to_torque([22.7, 47.2], [45.7, 27.5]), [1037.39, 1298.0])
    np.testing.assert_allclose(amp_gains_to_torque([20.4, 12.3], [45.7, 27.5]), [932.28, 338.25])


def test_joint_pd_is_eq_14_and_reuses_buffers():
    def gravity(q):
        return np.array([2.0 * np.sin(q[0]), -np.cos(q[1])])

    pd = JointPD([10.0, 20.0], [1.0, 3.0], gravity=gravity)
    q_d, v_d, q, v = (np.array([0.3, -0.2]), np.array([1.0, 0.5]), np.array([0.1, 0.1]),
                      np.array([0.0, 1.5]))
    buffer = np.empty(2)
    out = pd.feedback(q_d, v_d, q, v, out=buffer)
    assert out is buffer
    np.testing.assert_allclose(out, [10 * 0.2 + 1 * 1.0 + 2 * np.sin(0.1),
                                     20 * -0.3 + 3 * -1.0 - np.cos(0.1)])


def test_joint_pd_series_equals_the_per_step_call():
    rng = np.random.default_rng(3)
    pd = JointPD([5.0, 7.0], [0.5, 0.2])
    signals = rng.normal(size=(4, 50, 2))
    series = pd.feedback_series(*signals)
    steps = np.array([pd.feedback(*(s[k] for s in signals)) for k in range(50)])
    np.testing.assert_allclose(series, steps, rtol=1e-14)


def test_command_adds_feedforward_and_reports_saturation():
    pd = JointPD([1.0, 1.0], [0.0, 0.0], effort_limit=[5.0, 10.0])
    out = pd.command(np.array([4.0, -8.0]), np.array([3.0, -1.0]))
    np.testing.assert_allclose(out, [5.0, -9.0])
    np.testing.assert_array_equal(pd.saturated, [True, False])
    clipped, mask = saturate(np.array([1.0, -20.0]), np.array([2.0, 2.0]))
    np.testing.assert_allclose(clipped, [1.0, -2.0])
    np.testing.assert_array_equal(mask, [False, True])


def test_motor_pd_holds_the_elastic_arm_at_rest_at_its_reference():
    """P4 of the 1992 paper: with theta_d = q_d + K_E^-1 e1(q_d) the set-point is an
    equilibrium."""
    arm = ElasticArm1992()
    pd = arm.motor_pd()
    for q_d in ([0.0, 0.0], [0.7, -0.4], [-1.2, 2.0]):
        q_d = np.array(q_d)
        state = arm.rest_state(q_d, deformation=True)
        np.testing.assert_allclose(pd.motor_reference(q_d), state[2:4], atol=1e-15)
        u = pd.feedback(q_d, state[2:4], state[6:8])
        np.testing.assert_allclose(u, arm.gravity(q_d), rtol=1e-12)
        np.testing.assert_allclose(arm.accelerations(state, u), 0.0, atol=1e-9)


def test_motor_pd_series_matches_steps():
    arm = ElasticArm1992()
    pd = arm.motor_pd()
    rng = np.random.default_rng(0)
    v, theta, omega = rng.normal(size=(3, 20, 2))
    steps = np.array([pd.feedback(v[k], theta[k], omega[k]) for k in range(20)])
    np.testing.assert_allclose(pd.feedback_series(v, theta, omega), steps, rtol=1e-13)


@pytest.mark.parametrize("build", [
    lambda: JointPD([1.0, -1.0], [0.0, 0.0]),
    lambda: JointPD([1.0, 1.0], [0.0] * 3),
    lambda: JointPD([1.0, np.nan], [0.0, 0.0]),
    lambda: JointPD([1.0], [1.0], effort_limit=[-1.0]),
    lambda: MotorPD([1.0], [1.0], [0.0], gravity=lambda q: q),
    lambda: MotorPD([1.0], [1.0], [1.0], gravity=None),
])
def test_bad_gains_are_refused(build):
    with pytest.raises(ILCInputError):
        build()
