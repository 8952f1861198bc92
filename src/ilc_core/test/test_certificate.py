"""certificate: utilities against closed forms, and the papers' headline analyses recomputed."""

import json

import numpy as np
import pytest
import scipy.signal

from ilc_core import certificate, filters, systems
from ilc_core.certificate import VERDICTS, Verdict
from ilc_core.laws import FilterPairLaw, ar_model, inverse_model_lowpass
from ilc_core.trial import ILCInputError
from law_cases import make_memory, make_trial

# De Luca, Paesano, Ulivi 1989 Table 1: J, D, K_P [A/rad], K_D [A s/rad], K_M [Nm/A]
TABLE_1989 = {"joint_2": (82.5, 130.0, 22.7, 20.4, 45.7),
              "joint_3": (26.0, 100.0, 47.2, 12.3, 27.5)}
# Kavli 1992 Table 1
KAVLI_AR = {"centred": [333.3, -1173.4, 1596.2, -991.8, 236.7],
            "retracted": [111.8, -357.8, 455.0, -271.6, 63.6],
            "extended": [651.5, -2301.3, 3093.2, -1871.5, 429.2]}


def loop_1989(joint, delay=0.0):
    inertia, damping, kp, kd, km = TABLE_1989[joint]
    loop = systems.pd_closed_loop(inertia, damping, kp * km, kd * km)
    return systems.TransferFunction(loop.num, loop.den, lead=-delay)


def test_bands_and_crossings():
    freqs = np.arange(6.0)
    values = np.array([0.5, 1.5, 1.5, 0.5, 0.5, 2.0])
    assert certificate.bands_above(freqs, values, 1.0) == [[0.5, 2.5],
                                                           [pytest.approx(4 + 1 / 3), 5.0]]
    assert certificate.bands_above(freqs, values, 3.0) == []


def test_converged_error_ratio_closed_form():
    freqs = np.linspace(0, 10, 11)
    beta = systems.TransferFunction([1.0], [0.05, 1.0])
    plant = systems.TransferFunction([1.0], [0.1, 1.0])
    ratio = certificate.converged_error_ratio(beta, 0.5, plant, freqs, 0.01)
    # beta as implemented: bilinear discretisation (scipy.signal.bilinear + freqz), the plant at jw
    _, b = scipy.signal.freqz(*scipy.signal.bilinear([1.0], [0.05, 1.0], fs=100.0), worN=freqs,
                              fs=100.0)
    p = plant.frequency_response(freqs)
    np.testing.assert_allclose(ratio, np.abs((1 - b) / (1 - b + 0.5 * p)), atol=1e-12)
    assert ratio[0] == 0.0  # beta(0) = 1: exact learning at DC (1992 eq. 11)


def test_window_corners_and_envelope():
    freqs = np.linspace(0, 5, 6)
    models = {"a": systems.TransferFunction([1.0], [1.0, 1.0]),
              "b": systems.TransferFunction([2.0], [0.5, 1.0])}
    window = certificate.AmplitudePhaseWindow.envelope(models, freqs)
    responses = np.array([m.frequency_response(freqs) for m in models.values()])
    np.testing.assert_allclose(window.gain_high, np.abs(responses).max(0))
    np.testing.assert_allclose(window.phase_low_deg, np.degrees(np.angle(responses)).min(0))
    corners = window.corners()
    assert len(corners) == 4
    np.testing.assert_allclose(np.abs(corners["window corner (max gain, min phase)"]),
                               window.gain_high)
    assert window.interior().shape == (65, freqs.size)
    around = certificate.AmplitudePhaseWindow.around(models["a"], freqs, (0.5, 2.0), (-10.0, 10.0))
    np.testing.assert_allclose(around.gain_high / around.gain_low, 4.0)
    np.testing.assert_allclose(around.phase_high_deg - around.phase_low_deg, 20.0)


def test_certificate_dict_is_json_ready_with_the_fields_the_cli_prints():
    law = FilterPairLaw.de_luca_paesano_ulivi(0.25, systems.TransferFunction([1.0], [0.008, 1.0]))
    plants = {joint: {"nominal": loop_1989(joint), "with 1.6 ms delay": loop_1989(joint, 0.0016)}
              for joint in TABLE_1989}
    cert = certificate.certify(law, plants, 0.0008, n_samples=300)
    data = json.loads(json.dumps(cert.to_dict()))
    assert data["verdict"] in certificate.VERDICTS
    for entry in data["entries"]:
        for key in ("name", "model", "max_contraction", "max_contraction_hz", "bands_above_1",
                    "bands_above_margin", "lifted_spectral_radius", "lifted_max_singular_value",
                    "verdict"):
            assert key in entry
    assert {entry["model"] for entry in data["entries"]} == {"nominal", "with 1.6 ms delay"}
    with_curves = cert.to_dict(include_curves=True)
    assert (len(with_curves["entries"][0]["contraction"])
            == len(with_curves["entries"][0]["freqs_hz"]))


def test_1989_alpha_beta_contraction_on_table_1_loops():
    """alpha = 0.25, beta = 1/(1 + 0.008 s) on joints 2 and 3 (gains times K_M)."""
    period = 0.0008  # the 400 us loop stored every other sample
    freqs = certificate.frequency_grid(period, 5001)
    beta = systems.TransferFunction([1.0], [0.008, 1.0])
    # "20 Hz"
    assert abs(beta.frequency_response([19.9])[0]) == pytest.approx(1 / np.sqrt(2), abs=1e-3)
    for joint in TABLE_1989:
        loop = loop_1989(joint)
        assert loop.dc_gain() == pytest.approx(1.0)
        with_beta = certificate.contraction(beta, 0.25, loop, freqs, period)
        assert with_beta.max() < 0.95
        assert 3.0 < freqs[np.argmax(with_beta)] < 6.0
        assert with_beta[0] == pytest.approx(0.75)  # |1 - alpha| at DC
        # beta = 1: inside the circle, but with no margin left at high frequency
        without_beta = certificate.contraction(1.0, 0.25, loop, freqs, period)
        assert without_beta.max() < 1.0
        assert without_beta[-1] > 0.99999
        # a small unmodelled delay (1.6 ms, 2 samples) pushes the beta = 1 plot out of
        # the circle ...
        delayed = loop_1989(joint, 0.0016)
        out = certificate.bands_above(freqs, certificate.contraction(1.0, 0.25, delayed, freqs,
                                                                     period), 1.0)
        assert out and 5.0 < out[0][0] < 20.0
        # ... the slow growth the paper saw (just above 1: a few percent per trial) ...
        assert 1.0 < certificate.contraction(1.0, 0.25, delayed, freqs, period).max() < 1.05
        # ... and beta pulls it back in.
        assert certificate.contraction(beta, 0.25, delayed, freqs, period).max() < 0.95
    law = FilterPairLaw.de_luca_paesano_ulivi(0.25, beta)
    # 9 s at 20 ms
    cert = certificate.certify(law, {j: loop_1989(j) for j in TABLE_1989}, 0.02, n_samples=450)
    assert cert.verdict != "may_diverge"
    cert_no_beta = certificate.certify(FilterPairLaw.de_luca_paesano_ulivi(0.25, 1.0),
                                       {j: loop_1989(j, 0.0016) for j in TABLE_1989}, period)
    assert cert_no_beta.verdict == "may_diverge"


def kavli_law(cutoff_hz):
    lowpass = filters.windowed_sinc_design(cutoff_hz, 27, 0.01)
    return FilterPairLaw.kavli(inverse_model_lowpass(KAVLI_AR["centred"], lowpass), lowpass)


def test_kavli_criterion_for_three_arm_positions_and_windows():
    period = 0.01
    freqs = certificate.frequency_grid(period, 2001)
    models = {name: ar_model(coefficients, period) for name, coefficients in KAVLI_AR.items()}
    window = certificate.AmplitudePhaseWindow.envelope(models, freqs)
    five = certificate.certify(kavli_law(5.0), {"axis_1": models}, period, freqs_hz=freqs,
                               n_samples=250, windows=window, window_interior=True)
    by_model = {entry.model: entry for entry in five.entries}
    assert by_model["centred"].max_contraction < 1e-12  # L = B P_c^-1 is exact for the centred arm
    # every model and window corner inside the unit circle; the worst is Kavli's
    # "maximum amplitude and most negative phase" corner, close to the 0.7 margin
    assert all(entry.max_contraction < 1.0 for entry in five.entries)
    worst_corner = max((e for e in five.entries if "corner" in e.model),
                       key=lambda e: e.max_contraction)
    assert worst_corner.model == "window corner (max gain, min phase)"
    assert 0.65 < worst_corner.max_contraction < certificate.KAVLI_MARGIN
    assert 4.0 < worst_corner.max_contraction_hz < 5.5
    six = certificate.certify(kavli_law(6.0), {"axis_1": models}, period, freqs_hz=freqs,
                              windows=window)
    # 6 Hz: the margin is exceeded, but with the three-model envelope the plot stays inside
    # the circle
    assert max(entry.max_contraction for entry in six.entries) < 1.0
    assert any(entry.bands_above_margin for entry in six.entries)
    # a window 20 degrees and 10 % wider than the envelope separates the designs as the paper says
    wider = certificate.AmplitudePhaseWindow(freqs, window.gain_low / 1.1, window.gain_high * 1.1,
                                             window.phase_low_deg - 20, window.phase_high_deg + 20)
    five_wide = certificate.certify(kavli_law(5.0), {"axis_1": {}}, period, freqs_hz=freqs,
                                    windows=wider)
    six_wide = certificate.certify(kavli_law(6.0), {"axis_1": {}}, period, freqs_hz=freqs,
                                   windows=wider)
    assert five_wide.verdict == "converges_monotonically"
    assert six_wide.verdict == "may_diverge"
    band = six_wide.worst().bands_above_1[0]
    assert 3.5 < band[0] < band[1] < 6.0


def test_kavli_predicted_converged_error_extended_arm():
    """Eq. (13) over the uncompensated error, extended arm, 5 Hz design (Kavli Fig. 8)."""
    lowpass = filters.windowed_sinc_design(5.0, 27, 0.01)
    learning = inverse_model_lowpass(KAVLI_AR["centred"], lowpass)
    freqs = np.linspace(0, 10, 1001)
    ratio = certificate.converged_error_ratio(lowpass, learning,
                                              ar_model(KAVLI_AR["extended"], 0.01), freqs, 0.01)
    assert np.all(ratio[freqs <= 0.25] < 0.01)  # paper: below -40 dB under 0.25 Hz
    # paper: above -6 dB over 4 Hz (computed: from 4.7 Hz)
    assert np.all(ratio[(freqs >= 5.0)] > 0.5)
    assert ratio[np.argmin(np.abs(freqs - 4.0))] < 0.5


def elastic_two_link_loops():
    """Linearised two-link elastic arm of De Luca-Ulivi 1992, eq. (14) at q0 = theta0 = 0,
    data (16)-(17), motor PD (15) with gains (19) around a reference v: the diagonal of
    q(s) = W(s) v(s). Gravity's gradient vanishes at q0 = 0, so K holds only K_E."""
    a1, a2, a3, a4, a5, a6 = 11.743, 2.7, 2.4817, 70.656, 23.296, 0.1456
    stiffness = np.diag([29800.0, 14210.0])
    kp, kd = np.diag([24000.0, 5300.0]), np.diag([1800.0, 450.0])
    inertia = np.zeros((4, 4))
    inertia[:2, :2] = [[a1 + 2 * a2, a3 + a2], [a3 + a2, a3]]
    inertia[:2, 2:] = [[0.0, a6], [0.0, 0.0]]
    inertia[2:, :2] = inertia[:2, 2:].T
    inertia[2:, 2:] = np.diag([a4, a5])
    spring = np.block([[stiffness, -stiffness], [-stiffness, stiffness]])
    spring[2:, 2:] += kp
    damping = np.zeros((4, 4))
    damping[2:, 2:] = kd
    inverse = np.linalg.inv(inertia)
    a_matrix = np.block([[np.zeros((4, 4)), np.eye(4)], [-inverse @ spring, -inverse @ damping]])
    b_matrix = np.vstack([np.zeros((4, 2)), inverse @ np.vstack([np.zeros((2, 2)), kp])])
    c_matrix = np.hstack([np.eye(2), np.zeros((2, 6))])
    loops = []
    for joint in range(2):
        num, den = scipy.signal.ss2tf(a_matrix, b_matrix, c_matrix, np.zeros((2, 2)), input=joint)
        loops.append(systems.TransferFunction(num[joint], den))
    return loops, np.linalg.eigvals(a_matrix)


def test_1992_filters_as_implemented():
    period = 0.0025
    freqs = np.linspace(0, 200, 401)
    lead_lag = systems.TransferFunction([0.00025, 1.0], [0.001, 1.0])
    beta = filters.Cascade(filters.CausalIIR(lead_lag), filters.wcam(1, 4))
    wcam4 = ((1 + 2 * np.cos(2 * np.pi * freqs * period)) / 3) ** 4
    implemented = beta.frequency_response(freqs, period)
    np.testing.assert_allclose(implemented
                               / filters.CausalIIR(lead_lag).frequency_response(freqs, period),
                               wcam4, atol=1e-12)
    low = freqs <= 50
    np.testing.assert_allclose(implemented[low], (lead_lag.frequency_response(freqs) * wcam4)[low],
                               rtol=0.02)
    rational = systems.TransferFunction(10 * np.polymul([0.1, 1], [1, 16, 1600]),
                                        np.polymul([0.01, 1], [1, 640, 160000]))
    alpha = filters.Cascade(filters.CausalIIR(rational), filters.time_lead(0.015))
    continuous = systems.TransferFunction(rational.num, rational.den,
                                          lead=0.015).frequency_response(freqs)
    np.testing.assert_allclose(alpha.frequency_response(freqs, period)[freqs <= 20],
                               continuous[freqs <= 20], rtol=0.03)
    assert rational.dc_gain() == pytest.approx(0.1)


def test_1992_contraction_on_the_linearised_elastic_arm():
    """Paper: Nyquist plots of beta_i - alpha_i w_ii inside the unit circle. Computed here on
    the model built from (14)-(19): inside everywhere except a narrow band at the second,
    almost undamped elastic mode (about 22 Hz), where alpha's high-frequency gain meets a
    resonant w_ii. Reported, not forced."""
    loops, modes = elastic_two_link_loops()
    period = 0.0025
    freqs = np.linspace(0, 200, 8001)
    assert all(loop.dc_gain() == pytest.approx(1.0) for loop in loops)
    frequencies = np.sort(np.abs(modes.imag))[::2]
    # alpha's zero pair at 40 rad/s sits on the first elastic mode (about 43 rad/s)
    assert any(abs(frequency - 40.0) < 5.0 for frequency in frequencies)
    second_mode = max(modes, key=lambda mode: abs(mode.imag))
    assert -second_mode.real / abs(second_mode) < 0.01  # almost undamped
    beta = filters.Cascade(filters.CausalIIR(systems.TransferFunction([0.00025, 1.0],
                                                                      [0.001, 1.0])),
                           filters.wcam(1, 4))
    gains = {0: (10.0, [1, 640, 160000]), 1: (2.5, [1, 320, 40000])}
    for joint, loop in enumerate(loops):
        gain, poles = gains[joint]
        rational = systems.TransferFunction(gain * np.polymul([0.1, 1], [1, 16, 1600]),
                                            np.polymul([0.01, 1], poles))
        alpha = filters.Cascade(filters.CausalIIR(rational), filters.time_lead(0.015))
        curve = certificate.contraction(beta, alpha, loop, freqs, period)
        bands = certificate.bands_above(freqs, curve, 1.0)
        assert curve[freqs < 20].max() < 1.0 and curve[freqs > 24].max() < 1.0
        assert len(bands) == 1 and 20.0 < bands[0][0] < bands[0][1] < 24.0
        assert abs(second_mode.imag) / (2 * np.pi) == pytest.approx(freqs[np.argmax(curve)],
                                                                    abs=0.3)


def test_reference_learning_law_certifies_against_w():
    loops, _ = elastic_two_link_loops()
    law = FilterPairLaw.reference_learning({"link_1": 0.1, "link_2": 0.1}, 1.0)
    cert = certificate.certify(law, {"link_1": loops[0], "link_2": loops[1]}, 0.0025)
    entry = cert.entries[0]
    np.testing.assert_allclose(entry.contraction,
                               np.abs(1 - 0.1 * loops[0].frequency_response(entry.freqs_hz)))


@pytest.mark.parametrize("call, message", [
    (lambda: certificate.certify(FilterPairLaw.de_luca_paesano_ulivi({"a": 0.5}), {"b": 1.0},
                                 0.01), "'b'"),
    (lambda: certificate.certify(FilterPairLaw.de_luca_paesano_ulivi(0.5), 1.0, 0.01), "joints"),
    (lambda: certificate.certify_filters("j", 1.0, 0.5, 1.0, 0.01, margin=1.5), "margin"),
    (lambda: certificate.certify_filters("j", 1.0, 0.5, 1.0, -0.01), "sample_period"),
    (lambda: certificate.certify_filters("j", 1.0, 0.5, 1.0, 0.01, freqs_hz=[-1.0]), ">= 0"),
    (lambda: certificate.certify_filters("j", 1.0, 0.5, 1.0, 0.01, n_samples=0), "n_samples"),
    (lambda: certificate.frequency_grid(0.01, 1), "n_points"),
    (lambda: certificate.AmplitudePhaseWindow.around(1.0, [1.0], (2.0, 1.0)), "lower limit"),
    (lambda: certificate.certify_filters("j", 1.0, 0.5, 1.0, 0.01, freqs_hz=[1.0, 2.0],
                                         window=certificate.AmplitudePhaseWindow.around(
                                             1.0, [1.0, 3.0])), "grid"),
])
def test_bad_input_is_refused_with_a_named_problem(call, message):
    with pytest.raises(ILCInputError, match=message):
        call()


def test_a_per_joint_plant_mapping_without_a_joint_is_refused_naming_it():
    law = FilterPairLaw.de_luca_paesano_ulivi(0.25, 1.0)
    joints = ["joint_2", "joint_3"]
    with pytest.raises(ILCInputError, match=r"joint\(s\) \['joint_3'\].*\['joint_2'\]"):
        certificate.certify(law, {"joint_2": loop_1989("joint_2")}, 0.02, joints=joints)
    # the same through an update's divergence guard
    trial_values = np.zeros((20, 2))
    trial = make_trial(trial_values, trial_values, names=joints, feedback_effort=trial_values)
    with pytest.raises(ILCInputError, match="joint_3"):
        law.update(trial, make_memory(trial_values, names=joints),
                   plants={"joint_2": loop_1989("joint_2")})


def test_the_legitimate_plant_forms_still_certify_every_joint_against_its_own_models():
    law = FilterPairLaw.de_luca_paesano_ulivi(0.25, 1.0)
    joints = ["joint_2", "joint_3"]
    freqs = np.linspace(0.0, 20.0, 11)

    def models(plants, joints=joints):
        cert = certificate.certify(law, plants, 0.02, joints=joints, freqs_hz=freqs)
        return [(entry.name, entry.model, entry.max_contraction) for entry in cert.entries]

    def peak(model):
        return float(certificate.contraction(1.0, 0.25, model, freqs, 0.02).max())

    one = loop_1989("joint_2")
    assert models(one) == [("joint_2", "model", peak(one)), ("joint_3", "model", peak(one))]
    model_set = {"nominal": one, "delayed": loop_1989("joint_2", 0.0016)}
    assert [entry[:2] for entry in models(model_set)] == [(joint, name) for joint in joints
                                                          for name in model_set]
    own = {joint: loop_1989(joint) for joint in joints}
    assert models(own) == [(joint, "model", peak(own[joint])) for joint in joints]
    named = {joint: {"nominal": loop_1989(joint)} for joint in joints}
    assert models(named) == [(joint, "nominal", peak(own[joint])) for joint in joints]
    # a robot-wide mapping: the joints the law does not learn are not used
    assert models({**own, "joint_1": one}) == models(own)
    assert models(own, joints=None) == models(own)


def test_the_verdict_enum_is_the_verdict_strings_the_reports_and_json_carry():
    assert tuple(Verdict) == VERDICTS
    assert Verdict.MAY_DIVERGE == "may_diverge"
    assert json.dumps(Verdict.MAY_DIVERGE) == '"may_diverge"'
