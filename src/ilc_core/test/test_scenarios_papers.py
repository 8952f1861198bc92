"""The four papers' headline analyses and learning runs, through their parameter files.

Every number asserted here is computed by the engine from the papers' own tables and
equations; where a paper prints a result the text cannot produce, the test asserts what
can be derived and docs/papers.md says where and why the paper differs.
"""

import pathlib

import numpy as np
import pytest

from ilc_core.scenario import load_scenario
from ilc_core.scenario.analysis import analyze
from ilc_core.scenario.learning_run import run_learning

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"


def scenario(*names, overrides=()):
    return load_scenario([PARAMS / name for name in names], overrides)


def entries_by_model(analysis, joint=None):
    return {entry.model: entry for entry in analysis.entries if joint is None
            or entry.name == joint}


def rms(run, joint):
    return np.array([summary.rms[joint] for summary in run.summaries])


def max_abs(run, joint):
    return np.array([summary.max_abs[joint] for summary in run.summaries])


# --- De Luca, Paesano, Ulivi 1989 ---------------------------------------------------------
def test_1989_alpha_beta_certificate_on_the_table_1_loops():
    analysis = analyze(scenario("deluca_paesano_ulivi_1989.yaml"))
    # inside the unit circle, no margin to spare; the peaks refined between grid points (the
    # 0.625 Hz grid printed 0.925 at 4.375 Hz and 0.916 at 5.0 Hz)
    expected = {"joint2": (0.925159, 4.60568), "joint3": (0.916085, 4.86367)}
    for entry in analysis.entries:
        peak, peak_hz = expected[entry.name]
        assert entry.max_contraction == pytest.approx(peak, abs=1e-6)
        assert entry.max_contraction_hz == pytest.approx(peak_hz, abs=1e-5)
        assert entry.bands_above_1 == []
        # alpha = 0.25 leaves |1 - 0.25 w| = 0.75 at low frequency: above Kavli's 0.707
        # up to beta's corner
        assert (entry.bands_above_margin[0][0] == 0.0
                and 18.7 < entry.bands_above_margin[0][1] < 18.95)
        # the lifted test of the whole 9 s trial (22,501 samples): beta runs causally from a past
        # held at the trial's first sample, so the memory's sample 0 is kept whatever is learned
        # (spectral radius exactly 1, marginal) and feeds beta's 8 ms transient (sigma_max 3.34)
        assert entry.n_samples == 22501
        assert entry.lifted_spectral_radius == pytest.approx(1.0, abs=1e-12)
        assert 3.3 < entry.lifted_max_singular_value < 3.4
    # converges (not monotonically in the lifted 2-norm: the first sample)
    assert analysis.verdict == "converges"


def test_1989_error_falls_every_trial_over_twelve_trials():
    run = run_learning(scenario("deluca_paesano_ulivi_1989.yaml"))
    assert len(run.summaries) == 12
    for joint in ("joint2", "joint3"):
        errors = rms(run, joint)
        assert np.all(np.diff(errors) < 0), f"{joint} RMS error did not fall every trial: {errors}"
        assert errors[-1] / errors[0] < 0.1
        # the geometric rate matches the certificate's low-frequency contraction |1 -
        # 0.25 w| ~ 0.75
        assert 0.6 < errors[6] / errors[5] < 0.8
    # the memory has taken over the feedback effort (Figs. 9-10)
    last = run.kept_trials[12]
    assert np.abs(last.feedback_effort).max() < 0.2 * np.abs(last.feedforward).max()


def test_1989_beta_one_is_not_certified_once_a_small_delay_is_unmodelled():
    analysis = analyze(scenario("deluca_paesano_ulivi_1989.yaml",
                                "variants/deluca_1989_beta_one.yaml"))
    assert analysis.verdict == "may_diverge"
    for joint in ("joint2", "joint3"):
        models = entries_by_model(analysis, joint)
        assert models["nominal"].bands_above_1 == []  # the rigid loop alone: fine
        assert models["nominal"].max_contraction > 0.999                  # ... but with no margin
        delayed = models["nominal with 1.6 ms delay"]
        assert delayed.bands_above_1 and 5.0 < delayed.bands_above_1[0][0] < 20.0
        assert 1.0 < delayed.max_contraction < 1.01  # slow growth, as observed
    # and the paper's beta pulls the same delayed loop back inside
    filtered = analyze(scenario("deluca_paesano_ulivi_1989.yaml",
                                overrides=["certificate.unmodelled_delay=0.0016"]))
    # the marginal first sample of the lifted test, as above
    assert filtered.verdict == "converges"
    assert max(entry.max_contraction for entry in filtered.entries) < 0.95


def mode_overrides(frequency_hz, in_plant=False):
    sections = ("certificate", "plant") if in_plant else ("certificate",)
    return [override for section in sections for override in (
        f"{section}.unmodelled_modes.frequency_hz=[{frequency_hz}]",
        f"{section}.unmodelled_modes.damping=[0.05]")]


def test_1989_transmission_modes_in_the_model_set():
    """A compliant drive the Table 1 model lacks, H = w^2/(s^2 + 0.1 w s + w^2) inside the PD loop.
    With beta only joint 3's 30 Hz mode pokes out of the circle, in a 0.11 Hz band (narrower than
    a step of the old 0.625 Hz grid); with beta = 1 every mode does, from ~22-33 Hz to Nyquist."""
    expected = {  # (beta, mode Hz): {joint: (peak, at Hz)}
        ("beta", 30): {"joint2": (0.924403, 4.5804), "joint3": (1.004546, 30.1265)},
        ("beta", 40): {"joint2": (0.924890, 4.5953), "joint3": (0.915626, 4.8492)},
        ("beta", 60): {"joint2": (0.925174, 4.6042), "joint3": (0.916024, 4.8610)},
        ("one", 30): {"joint2": (1.375112, 29.9682), "joint3": (1.558611, 29.9719)},
        ("one", 40): {"joint2": (1.204744, 39.9426), "joint3": (1.269030, 39.9463)},
        ("one", 60): {"joint2": (1.107285, 59.8921), "joint3": (1.132082, 59.8959)},
    }
    for (beta, frequency), peaks in expected.items():
        files = ("deluca_paesano_ulivi_1989.yaml",) + (("variants/deluca_1989_beta_one.yaml",)
                                                       if beta == "one" else ())
        analysis = analyze(scenario(*files, overrides=mode_overrides(f"{frequency}.0")
                                    + ["certificate.unmodelled_delay=0.0"]), lifted=False)
        for joint, (peak, peak_hz) in peaks.items():
            entry = entries_by_model(analysis,
                                     joint)[f"nominal with {frequency} Hz mode (zeta 0.05)"]
            assert entry.max_contraction == pytest.approx(peak, abs=2e-6), (beta, frequency, joint)
            assert entry.max_contraction_hz == pytest.approx(peak_hz,
                                                             abs=2e-4), (beta, frequency, joint)
            assert (entry.verdict == "may_diverge") == (peak > 1.0)
    band = entries_by_model(analyze(scenario("deluca_paesano_ulivi_1989.yaml",
                                             overrides=mode_overrides("30.0")), lifted=False),
                            "joint3")["nominal with 30 Hz mode (zeta 0.05)"].bands_above_1
    assert len(band) == 1 and 30.06 < band[0][0] < band[0][1] < 30.19


@pytest.mark.slow
def test_1989_simulated_compliant_drive_shows_what_the_certificate_predicts():
    """The numpy arm with the 30 Hz mode in its drives: beta = 1 diverges after ~18 trials, the
    error growing by the certificate's peak per trial; with beta it learns as the rigid arm
    does."""
    one = run_learning(
        scenario("deluca_paesano_ulivi_1989.yaml", "variants/deluca_1989_beta_one.yaml",
                 overrides=mode_overrides("30.0", in_plant=True) + ["scenario.trials=26"]))
    errors = rms(one, "joint3")
    assert 15 <= int(np.argmin(errors)) <= 20 and errors[-1] > 10 * errors.min()
    # certificate: 1.559 per trial
    assert (errors[-1] / errors[-6]) ** 0.2 == pytest.approx(1.56, abs=0.08)
    with_beta = run_learning(scenario("deluca_paesano_ulivi_1989.yaml",
                                      overrides=mode_overrides("30.0", in_plant=True)
                                      + ["scenario.trials=26"]))
    rigid = run_learning(scenario("deluca_paesano_ulivi_1989.yaml",
                                  overrides=["scenario.trials=26"]))
    for joint in ("joint2", "joint3"):
        np.testing.assert_allclose(rms(with_beta, joint), rms(rigid, joint), rtol=0.01)


# --- Kavli 1992 --------------------------------------------------------------------------
def test_kavli_5hz_criterion_for_the_three_arm_positions():
    analysis = analyze(scenario("kavli_1992.yaml"))
    models = entries_by_model(analysis)
    assert analysis.verdict in ("converges", "converges_monotonically")
    # L = B P_centred^-1 cancels that model exactly
    assert models["centred"].max_contraction < 1e-9
    for name in ("retracted", "extended"):
        assert models[name].max_contraction < 0.71 and models[name].bands_above_1 == []
    corners = [entry for model, entry in models.items() if model.startswith("window corner")]
    assert len(corners) == 4 and all(entry.max_contraction < 1.0 for entry in corners)
    worst = max(corners, key=lambda entry: entry.max_contraction)
    assert worst.model == "window corner (max gain, min phase)"   # the corner the paper names
    assert 0.69 < worst.max_contraction < 0.71                    # touches the 1/sqrt(2) margin
    # the finite 3 s trial converges too (the inverse model holds its last output, see filters.FIR)
    for name in ("centred", "retracted", "extended"):
        assert models[name].lifted_spectral_radius < 1.0


def test_kavli_predicted_converged_error_on_the_extended_arm():
    analysis = analyze(scenario("kavli_1992.yaml")).to_dict()
    extended = next(entry for entry in analysis["joints"] if entry["model"] == "extended")
    assert extended["residual_below_1pct_up_to_hz"] >= 0.25     # "less than 1 % ... below 0.25 Hz"
    # the paper: "above 4 Hz ... more than 50 %"
    assert 4.0 < extended["residual_above_half_from_hz"] < 5.0


def test_kavli_learning_converges_in_a_few_cycles_to_about_one_percent():
    for position in ("centred", "retracted", "extended"):
        run = run_learning(scenario("kavli_1992.yaml",
                                    overrides=[f"plant.simulated_model={position}"]))
        errors = max_abs(run, "axis1")
        # ~1 % of the initial error by the 4th trial
        assert errors[3] / errors[0] < 0.015, position
        assert errors[-1] / errors[0] < 0.015, position         # ... and no oscillation builds up
        assert abs(errors[-1] - errors[4]) < 0.1 * errors[4], position


def test_kavli_naive_end_of_record_makes_the_convergent_iteration_diverge():
    naive = ["law.learning_filter.inverse_model.end=pad"]
    analysis = analyze(scenario("kavli_1992.yaml", overrides=naive))
    extended = entries_by_model(analysis)["extended"]
    assert extended.bands_above_1 == [] and extended.lifted_spectral_radius > 2.0
    assert analysis.verdict == "may_diverge"
    errors = max_abs(run_learning(scenario("kavli_1992.yaml",
                                           overrides=naive + ["scenario.trials=6"])), "axis1")
    assert errors[-1] > 10 * errors[0]


def test_kavli_6hz_filters_fail_where_5hz_survive_an_unmodelled_delay():
    six = analyze(scenario("kavli_1992.yaml", "variants/kavli_1992_6hz.yaml"))
    # the three models alone do not show it
    assert all(entry.bands_above_1 == [] for entry in six.entries)
    five_delayed = analyze(scenario("kavli_1992.yaml",
                                    "variants/kavli_1992_unmodelled_delay.yaml"))
    assert all(entry.bands_above_1 == [] for entry in five_delayed.entries)
    six_delayed = analyze(scenario("kavli_1992.yaml", "variants/kavli_1992_6hz.yaml",
                                   "variants/kavli_1992_unmodelled_delay.yaml"))
    assert six_delayed.verdict == "may_diverge"
    band = entries_by_model(six_delayed)["extended with 20 ms delay"].bands_above_1
    assert band and 3.5 < band[0][0] < 4.5 and 4.5 < band[0][1] < 5.5

    converging = max_abs(run_learning(scenario("kavli_1992.yaml",
                                               "variants/kavli_1992_unmodelled_delay.yaml")),
                         "axis1")
    assert converging[-1] < 1.05 * converging[5]
    growing_run = run_learning(scenario("kavli_1992.yaml", "variants/kavli_1992_6hz.yaml",
                                        "variants/kavli_1992_unmodelled_delay.yaml"))
    growing = max_abs(growing_run, "axis1")
    assert growing[-1] > 1.5 * growing[3:8].min()        # oscillations build up after a few cycles
    error = growing_run.errors[-1][:, 0]
    spectrum = np.abs(np.fft.rfft(error - error.mean()))
    dominant_hz = np.fft.rfftfreq(error.size, 0.01)[np.argmax(spectrum)]
    # ... at the frequency the certificate flags
    assert band[0][0] - 0.5 < dominant_hz < band[0][1] + 0.5


# --- De Luca & Ulivi 1992 ----------------------------------------------------------------
def test_1992_filters_on_the_linearised_elastic_loops():
    analysis = analyze(scenario("deluca_ulivi_1992.yaml"))
    for entry in analysis.entries:
        # the finite 1.5 s trial converges ...
        assert entry.lifted_spectral_radius < 1.0
        # ... but the frequency test fails at the lightly damped second elastic mode (~139 rad/s)
        assert len(entry.bands_above_1) == 1
        low, high = entry.bands_above_1[0]
        assert 20.0 < low < high < 24.0
        assert entry.max_contraction > 5.0
    assert analysis.verdict == "may_diverge"


def test_1992_learning_on_the_position_reference():
    run = run_learning(scenario("deluca_ulivi_1992.yaml"))
    for joint in ("joint1", "joint2"):
        errors = max_abs(run, joint)
        assert errors[8] < 0.5 * errors[0]       # "halved in just 9 trials"
        assert errors[17] < 0.2 * errors[0]      # reduced several times by trial 18
        assert errors[-1] < 0.1 * errors[0]      # trial 51
        # first trial, motor PD + reference only (the paper prints 0.5)
        assert 0.1 < errors[0] < 0.2


# --- Oh, Bien, Suh 1988 --------------------------------------------------------------------
def test_1988_example_1_proposed_method_against_arimoto():
    proposed = run_learning(scenario("oh_bien_suh_1988_ltv.yaml"))
    # five iterations
    assert proposed.trials_to_tolerance is not None and proposed.trials_to_tolerance <= 6
    gamma_1 = run_learning(scenario("oh_bien_suh_1988_ltv.yaml",
                                    "variants/oh_1988_ltv_arimoto_gamma1.yaml"))
    gamma_2 = run_learning(scenario("oh_bien_suh_1988_ltv.yaml",
                                    "variants/oh_1988_ltv_arimoto_gamma2.yaml"))
    for arimoto in (gamma_1, gamma_2):
        assert arimoto.trials_to_tolerance is None  # neither meets 0.005 in ten iterations
    final = {name: run.summaries[-1].max_abs_state for name, run in
             (("proposed", proposed), ("gamma_1", gamma_1), ("gamma_2", gamma_2))}
    assert final["proposed"] < final["gamma_1"] < final["gamma_2"]

    certificates = {name: analyze(scenario(*files)) for name, files in (
        ("proposed", ("oh_bien_suh_1988_ltv.yaml",)),
        ("gamma_1", ("oh_bien_suh_1988_ltv.yaml", "variants/oh_1988_ltv_arimoto_gamma1.yaml")),
        ("gamma_2", ("oh_bien_suh_1988_ltv.yaml", "variants/oh_1988_ltv_arimoto_gamma2.yaml")))}
    assert certificates["gamma_1"].entries[0].rho.max() == pytest.approx(0.0)   # I - C B Gamma = 0
    # |1 - 2| = 1: no contraction
    assert certificates["gamma_2"].entries[0].rho.max() == pytest.approx(1.0)
    # B~_0 = B / 2, same
    assert certificates["proposed"].entries[0].rho.max() == pytest.approx(1.0)
    assert (certificates["gamma_1"].verdict == "converges"
            and certificates["gamma_2"].verdict == "may_diverge")


def test_1988_example_2_two_link_arm_reaches_one_degree():
    setup = scenario("oh_bien_suh_1988_two_link.yaml")
    run = run_learning(setup)
    first = run.summaries[0]
    assert max(first.max_abs.values()) > 1.0  # modelled tau^N alone misses by more than a radian
    assert run.trials_to_tolerance is not None and run.trials_to_tolerance <= 20
    assert max(run.summaries[-1].max_abs.values()) < 0.017
    certificate = analyze(setup)
    assert certificate.verdict == "converges"
    assert 0.1 < certificate.entries[0].rho.max() < 0.3   # the modelled inertia is ~20 % off
