"""Issue 22 on the engine: norm-optimal ILC on the 1989 arm whose true J and D differ from Table 1
(plant.perturbation: J x [1.3, 0.75], D x [0.8, 1.25]), learning through the stated (nominal)
model and through the model ``ilc identify`` returns from two recorded trials.

The true loop is the engine's own: the arm's exact zero-order-hold step closed by the sampled PD
(``sampled_loop``, checked against the simulation). The monotone-convergence certificate is
|1 - K P| < 1 at every frequency (K the law's long-trial gain q G* / (q |G|^2 + r), G its model,
P the true loop). Where the loop has no gain (towards Nyquist, where the hold's zero sits)
K P is ~1e-19 and |1 - K P| rounds to 1 whatever the model; the tests therefore also check the
same condition in a form without that cancellation: |1 - x| < 1 <=> Re(1/x) > 1/2 (x = K P),
which for r -> 0 is the model-inverse condition Re(G/P) > 1/2, and r only adds to it where
Re(G P*) > 0.
"""

import numpy as np
import pytest
import scipy.signal

from ilc_core import certificate, lifted, systems
from ilc_core.cli import main
from ilc_core.scenario import load_scenario
from ilc_core.scenario.analysis import scenario_grid
from ilc_core.scenario.learning_run import run_learning
from ilc_core.trial import Memory
from learning_cases import SCENARIO_1989 as SCENARIO_PATH, SHORT, simulated, write_bag

SCENARIO_1989 = str(SCENARIO_PATH)
PERTURBED = ["plant.perturbation.inertia_scale=[1.3, 0.75]",
             "plant.perturbation.damping_scale=[0.8, 1.25]"]
NOMINAL_LAW = ["law.type=norm_optimal", "law.model=nominal"]
EXCITE = ["excitation.kind=multisine", "excitation.trials=[2]"]
RELATIVE_R = (1e-4, 1e-2, 1.0)
# a 0.2 s quintic (501 samples): the dense lifted map's SVD in seconds
SHORTER = SHORT + ["reference.move_time=0.15", "reference.duration=0.2"]


def sampled_loop(arm, index, period) -> systems.DiscreteTransferFunction:
    """The engine's loop from the effort memory to the position: the exact ZOH step of
    J q'' + D q' = u closed by the PD computed at each sample and held."""
    phi, gamma = arm.discretize(period)
    gains = np.array([arm.parameters.kp[index], arm.parameters.kd[index]])
    closed = phi[index] - np.outer(gamma[index], gains)
    num, den = scipy.signal.ss2tf(closed, gamma[index][:, None], np.array([[1.0, 0.0]]),
                                  np.zeros((1, 1)))
    return systems.DiscreteTransferFunction(num[0], den, period)


def true_loops(scenario) -> dict:
    plant = scenario.plant
    return {joint: sampled_loop(plant.loop.arm, index, plant.sample_period)
            for index, joint in enumerate(plant.joint_names)}


def rms_ratios(run) -> np.ndarray:
    """RMS error of each trial over trial 1's, shape (trials, joints)."""
    first = np.array(list(run.summaries[0].rms.values()))
    return np.array([list(summary.rms.values()) for summary in run.summaries]) / first


def monotone_terms(scenario, loops) -> dict:
    """Per joint, on the scenario's certificate grid: (min of 2 Re(x) - |x|^2, min Re(1/x)), x =
    K P the law's gain times the true loop; both > 0 and > 1/2 <=> |1 - x| < 1 everywhere."""
    period = scenario.plant.sample_period
    freqs = scenario_grid(scenario).freqs_hz
    terms = {}
    for joint, loop in loops.items():
        gain = scenario.law.contraction_terms(joint).learning_filter
        x = gain.frequency_response(freqs, period) * systems.frequency_response(loop, freqs,
                                                                                period)
        terms[joint] = (float(np.min(2.0 * x.real - np.abs(x) ** 2)),
                        float(np.min((1.0 / x).real)))
    return terms


def lifted_sigma_max(scenario, loops) -> dict:
    """Per joint: sigma_max (>= the spectral radius) of the dense trial map I - K P at the
    scenario's (short) trial length, K the law's exact lifted gain, P the true loop's lifted
    matrix."""
    plant = scenario.plant
    n, period = plant.reference.n_samples, plant.sample_period
    sigma = {}
    for joint, loop in loops.items():
        gain = scenario.law.contraction_terms(joint).learning_filter
        trial_map = np.eye(n) - gain.apply(np.eye(n), period) @ lifted.plant_lifted_matrix(
            loop, n, period)
        sigma[joint] = float(np.linalg.norm(trial_map, 2))
    return sigma


@pytest.fixture(scope="module")
def truth():
    return load_scenario([SCENARIO_1989], PERTURBED + NOMINAL_LAW)


def record_held(directory, truth):
    """A plain trial and one playing the multisine alone (the memory held at zero): the pair
    differs by the excitation only."""
    excited_arm = load_scenario([SCENARIO_1989], PERTURBED + NOMINAL_LAW + EXCITE)
    plant = excited_arm.plant
    n, period = plant.reference.n_samples, plant.sample_period
    plain = Memory(plant.joint_names, period, np.zeros((n, len(plant.joint_names))))
    excited = Memory(plant.joint_names, period,
                     excited_arm.excitation.excitation.signal(n, period, len(plant.joint_names)))
    for index, memory in ((1, plain), (2, excited)):
        write_bag(directory, simulated(truth, memory, index), memory)


def record_as_tuning_does(directory, truth):
    """docs/tuning.md's two trials (``ilc simulate --trials 2 --set excitation.kind=multisine
    --record``): plain, then the paper's first update plus the multisine."""
    run_learning(load_scenario([SCENARIO_1989], PERTURBED + EXCITE), 2, record=directory)


RECORDINGS = {"held_memory": record_held, "tuning_md": record_as_tuning_does}


@pytest.fixture(scope="module", params=sorted(RECORDINGS))
def identified(request, tmp_path_factory, truth):
    """The loop ``ilc identify`` (with norm-optimal's learned signal, the position) finds from two
    trials recorded on the perturbed arm. Held memory: informed 0.5-20 Hz on both joints, ARX(2,
    2). As docs/tuning.md records (the paper's update in the excitation trial, a non-periodic input
    whose leakage the 2 s Welch segments cannot separate): joint2 informed 8.5-20 Hz only, ARX(4,
    2); with norm-optimal's own first update in it instead, joint2 is informed nowhere. Trial 1 of
    a learning run from zero memory is the plain trial again; the excitation trial comes on
    top."""
    directory = tmp_path_factory.mktemp(request.param)
    RECORDINGS[request.param](directory / "bags", truth)
    path = directory / "id.yaml"
    assert main(["identify", str(directory / "bags"), "--params", SCENARIO_1989, "--set",
                 "law.type=norm_optimal", "--out", str(path)]) == 0
    return path


def identified_scenario(path, *overrides):
    return load_scenario([SCENARIO_1989, str(path)],
                         PERTURBED + ["law.type=norm_optimal", "law.model=identified",
                                      *overrides])


def test_the_sampled_loop_is_the_engines_perturbed_arm(truth):
    plant = truth.plant
    n = plant.reference.n_samples
    memory = np.cumsum(np.random.default_rng(0).standard_normal((n, 2)), axis=0)
    rest = simulated(truth, Memory(plant.joint_names, plant.sample_period, np.zeros((n, 2))), 1)
    moved = simulated(truth, Memory(plant.joint_names, plant.sample_period, memory), 1)
    for index, (joint, loop) in enumerate(true_loops(truth).items()):
        response = moved.position[:, index] - rest.position[:, index]
        predicted = scipy.signal.lfilter(loop.num, loop.den, memory[:, index])
        # lfilter's rounding through the poles near z = 1 (lifted_operator): ~1e-8 measured
        assert np.max(np.abs(response - predicted)) < 1e-6 * np.max(np.abs(response)), joint


def test_the_nominal_model_on_the_perturbed_arm_reaches_a_hundredth_on_trial_3(truth):
    ratios = rms_ratios(run_learning(truth, 6))
    # measured: joint2 1, 0.0128, 0.0044, 0.0028, 0.0021, 0.0017;
    #           joint3 1, 0.0203, 0.00100, 0.00044, 0.00035, 0.00030
    assert np.all(np.diff(ratios, axis=0) < 0)
    assert np.all(ratios[2] < 0.01) and np.all(ratios[1] > 0.01)
    assert np.all(ratios[5] < 0.002)


def test_the_nominal_model_is_certified_monotone_on_the_true_loop_for_any_relative_r(truth):
    loops = true_loops(truth)
    verdict = certificate.certify(truth.law, loops, truth.plant.sample_period,
                                  freqs_hz=scenario_grid(truth).freqs_hz, margin=truth.margin)
    assert all(entry.verdict == certificate.Verdict.CONVERGES_MONOTONICALLY
               for entry in verdict.entries)
    assert all(entry.max_contraction < 1.0 for entry in verdict.entries)
    for relative_r in RELATIVE_R:
        scenario = load_scenario([SCENARIO_1989], PERTURBED + NOMINAL_LAW
                                 + [f"law.relative_r={relative_r}"])
        for joint, (slack, inverse) in monotone_terms(scenario, loops).items():
            # measured min Re(1/KP): joint2 0.964 / 0.993 / 2.0, joint3 0.850 / 1.01 / 2.0 at
            # relative_r 1e-4 / 0.01 / 1: above 1/2 with room, down to r -> 0 (Re(G/P) > 1/2)
            assert slack > 0.0 and inverse > 0.8, (relative_r, joint, slack, inverse)


def test_the_identified_model_reaches_a_hundredth_within_five_trials(identified):
    scenario = identified_scenario(identified)
    for joint in scenario.plant.joint_names:   # the law learns through the identified ARX
        model = scenario.law.gains.for_joint(joint).plant
        assert isinstance(model, systems.DiscreteTransferFunction)
        assert model.num.tolist() == [0.0, *scenario.plant.identified.joints[joint].b]
    ratios = rms_ratios(run_learning(scenario, 5))
    # measured: joint2 1, 0.0179, 0.0045, 0.0029, 0.0023; joint3 1, 0.0106, 0.00059, 0.00039,
    # 0.00031
    assert np.all(np.diff(ratios, axis=0) < 0)
    hundredfold = 1 + int(np.argmax(np.all(ratios < 0.01, axis=1)))
    assert np.all(ratios[hundredfold - 1] < 0.01)
    # trial 3 of the run; with the excitation trial on top, the arm's 4th trial: within 5 either
    # way the trials are counted
    assert hundredfold + 1 <= 5


def test_the_identified_model_is_certified_monotone_on_the_true_loop(identified, truth):
    loops = true_loops(truth)
    scenario = identified_scenario(identified)
    verdict = certificate.certify(scenario.law, loops, scenario.plant.sample_period,
                                  freqs_hz=scenario_grid(scenario).freqs_hz,
                                  margin=scenario.margin)
    # |1 - K P| rounds to 1 (not above) towards Nyquist, where K P ~ 1e-19: the frequency test
    # reads that as 'reaches 1'; the cancellation-free form below is what decides
    assert all(entry.max_contraction <= 1.0 for entry in verdict.entries)
    for relative_r in RELATIVE_R:
        terms = monotone_terms(identified_scenario(identified, f"law.relative_r={relative_r}"),
                               loops)
        for joint, (slack, inverse) in terms.items():
            # measured min Re(1/KP) = 1 + relative_r (at DC) for both joints and recordings: on
            # this noise-free arm the identified ARX is the true loop nearly exactly
            assert slack > 0.0 and inverse > 0.99, (relative_r, joint, slack, inverse)


def assert_no_trial_grows(scenario, what):
    assert scenario.plant.reference.n_samples == 501
    for joint, sigma in lifted_sigma_max(scenario, true_loops(scenario)).items():
        # sigma_max = 1 to rounding (measured 1.0): the directions the loop cannot move (towards
        # Nyquist) are left as they are, none grows
        assert sigma < 1.0 + 1e-9, (what, joint, sigma)


def test_the_lifted_map_of_the_nominal_model_on_a_short_trial_grows_no_trial():
    assert_no_trial_grows(load_scenario([SCENARIO_1989], PERTURBED + SHORTER + NOMINAL_LAW),
                          "nominal")


def test_the_lifted_map_of_the_identified_model_on_a_short_trial_grows_no_trial(identified):
    assert_no_trial_grows(load_scenario([SCENARIO_1989, str(identified)],
                                        PERTURBED + SHORTER + ["law.type=norm_optimal",
                                                               "law.model=identified"]),
                          "identified")
