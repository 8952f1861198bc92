"""Kavli's AR(4) closed-loop servo models (Table 1)."""
import numpy as np
import pytest
from scipy import signal

from ilc_core.models import KAVLI_AR4, KavliServo
from ilc_core.trajectories import kavli_1992_reference
from ilc_core.trial import ILCInputError


@pytest.mark.parametrize("position", sorted(KAVLI_AR4))
def test_static_gain_and_stability(position):
    servo = KavliServo(position)
    assert servo.dc_gain == pytest.approx(1.0 / sum(KAVLI_AR4[position]))
    assert np.all(np.abs(servo.poles) < 1.0)
    np.testing.assert_allclose(servo.frequency_response([0.0]), servo.dc_gain, rtol=1e-9)


def test_dc_gains_as_printed():
    np.testing.assert_allclose([KavliServo(p).dc_gain
                                for p in ("centred", "retracted", "extended")],
                               [1.0, 1.0, 1 / 1.1], rtol=1e-9)


def test_resonances_near_the_papers_4_6_8_hz():
    """The lightly damped pole pair of each model sits at the resonance the paper names."""
    resonance = {}
    for position in KAVLI_AR4:
        servo = KavliServo(position)
        poles = servo.poles[servo.poles.imag > 0]
        dominant = poles[np.argmax(np.abs(poles))]
        resonance[position] = np.angle(dominant) / (2 * np.pi * servo.sample_period)
    assert resonance["extended"] < resonance["centred"] < resonance["retracted"]
    np.testing.assert_allclose([resonance["extended"], resonance["centred"],
                                resonance["retracted"]], [4.0, 6.0, 8.0], atol=1.0)


def test_response_is_the_difference_equation_from_rest():
    servo = KavliServo("extended")
    rng = np.random.default_rng(2)
    r = 100 + np.cumsum(rng.normal(size=200))
    a = servo.denominator
    rest_output, rest_input = 7.0, 7.0 / servo.dc_gain
    q_hist = [rest_output] * 4
    r_prev = rest_input
    expected = []
    for n in range(200):
        q_n = (r_prev - a[1] * q_hist[-1] - a[2] * q_hist[-2] - a[3] * q_hist[-3]
               - a[4] * q_hist[-4]) / a[0]
        expected.append(q_n)
        q_hist.append(q_n)
        r_prev = r[n]
    np.testing.assert_allclose(servo.respond(r, rest_position=rest_output), expected, rtol=1e-10)


def test_inverse_reference_reproduces_the_trajectory():
    d = kavli_1992_reference().position[:, 0]
    for position in KAVLI_AR4:
        servo = KavliServo(position)
        q = servo.respond(servo.inverse_reference(d), rest_position=d[0])
        np.testing.assert_allclose(q, d, atol=1e-6)


def test_frequency_response_matches_the_formula():
    servo = KavliServo("centred")
    f = np.array([0.5, 3.0, 6.3])
    z = np.exp(1j * 2 * np.pi * f * 0.01)
    expected = z ** -1 / np.polyval(servo.denominator[::-1], z ** -1)
    np.testing.assert_allclose(servo.frequency_response(f), expected, rtol=1e-12)
    a, b, c, d = servo.state_space()
    np.testing.assert_allclose(signal.ss2tf(a, b, c, d)[1],
                               servo.denominator / servo.denominator[0])


def test_unknown_arm_position_is_refused():
    with pytest.raises(ILCInputError, match="arm_position"):
        KavliServo("sideways")
