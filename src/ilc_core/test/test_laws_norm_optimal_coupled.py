"""Norm-optimal ILC with the joints' cross terms: the two-link arm's linearised MIMO loop, the
banded state-space solve against a dense one, the law on the engine against the same law per
joint, and its lifted MIMO certificate."""

import pathlib

import numpy as np
import pytest

from ilc_core import certificate as certificates
from ilc_core.laws import NormOptimalCoupled
from ilc_core.laws import norm_optimal_coupled_certificate as coupled_certificate
from ilc_core.laws.norm_optimal_state_space import StateSpaceNormOptimal, lifted_norm
from ilc_core.models.two_link_1988 import (MODELED_PARAMETERS, TRUE_PARAMETERS,
                                           TwoLinkArm1988)
from ilc_core.models.two_link_linearised import _accelerations, linearise_torque_loop
from ilc_core.scenario import load_scenario
from ilc_core.scenario.learning_run import run_learning
from ilc_core.scenarios import scenario
from ilc_core.simulation import simulate_trial
from ilc_core.trajectories import oh_1988_two_link_reference
from ilc_core.trial import ILCInputError, Memory, TrialData

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
TWO_LINK = PARAMS / "oh_bien_suh_1988_two_link.yaml"
# the PD of params/controller_oh_1988.yaml (the robot's), N m/rad and N m s/rad
PD = ["controller.kp=[300.0, 100.0]", "controller.kd=[28.0, 6.0]"]
SHORT_PERIOD = 1.0 / 299.0      # the 1 s reference in 300 samples: dense matrices stay small


@pytest.fixture(scope="module")
def short_models():
    """The modelled and the true arm's open loop (tau = tau^N + u), 300 samples."""
    reference = oh_1988_two_link_reference(SHORT_PERIOD)
    return (linearise_torque_loop(TwoLinkArm1988(MODELED_PARAMETERS), reference,
                                  description="modeled"),
            linearise_torque_loop(TwoLinkArm1988(TRUE_PARAMETERS), reference,
                                  description="true"))


@pytest.mark.parametrize("coriolis", ["derived", "as_printed"])
def test_complex_capable_dynamics_are_the_arms(coriolis):
    arm = TwoLinkArm1988(TRUE_PARAMETERS, coriolis)
    rng = np.random.default_rng(3)
    scales = np.array([1.0, 2.0, 10.0])[:, None, None]
    theta, theta_dot, torque = rng.normal(size=(3, 50, 2)) * scales
    np.testing.assert_allclose(_accelerations(arm, theta, theta_dot, torque),
                               arm.forward_dynamics(theta, theta_dot, torque), rtol=1e-13,
                               atol=1e-12)


def test_linearisation_predicts_the_engine_to_first_order_with_cross_terms():
    # nominal 'true': the arm follows the reference (up to the RK4 step), the linearisation's
    # operating point
    loop = scenario("oh1988_two_link", nominal="true")
    arm = TwoLinkArm1988(TRUE_PARAMETERS)
    model = linearise_torque_loop(arm, loop.reference)
    base = simulate_trial(loop.loop, loop.reference, loop.zero_memory())
    time = loop.reference.time
    probe = np.stack([np.sin(2 * np.pi * 2 * time), np.cos(2 * np.pi * 3 * time)], axis=1)
    residuals = []
    for amplitude in (1e-2, 1e-3):
        memory = Memory(loop.reference.joint_names, loop.reference.sample_period,
                        amplitude * probe)
        response = simulate_trial(loop.loop, loop.reference, memory).position - base.position
        residual = np.abs(response - model.apply(amplitude * probe)).max()
        residuals.append(residual)
        assert residual < 1e-2 * np.abs(response).max()
    # the residual is second order: 10x less input, ~100x less residual (measured 100.1)
    assert 80.0 < residuals[0] / residuals[1] < 120.0
    # the cross terms are of the size of the diagonal ones (the inertia couples the links)
    lifted = model.lifted_matrix()
    n = model.n_samples
    blocks = {(i, j): np.linalg.norm(lifted[i * n:(i + 1) * n, j * n:(j + 1) * n])
              for i in range(2) for j in range(2)}
    assert blocks[0, 1] > 0.3 * blocks[0, 0] and blocks[1, 0] > 0.3 * blocks[0, 0]


@pytest.mark.parametrize("relative_r", [1e-2, 1e-6])
def test_banded_state_space_solve_is_the_dense_one_to_1e_9(short_models, relative_r):
    model = short_models[0]
    lifted = model.lifted_matrix()
    n = model.n_samples
    assert lifted_norm(model) == pytest.approx(np.linalg.norm(lifted, 2), rel=1e-6)
    rng = np.random.default_rng(7)
    q = np.array([1.0, 2.5])
    r = relative_r * lifted_norm(model) ** 2 * np.array([1.0, 0.5])
    solver = StateSpaceNormOptimal(model, np.tile(q, (n, 1)), np.tile(r, (n, 1)))
    q_lifted, r_lifted = np.repeat(q, n), np.repeat(r, n)
    gain = np.linalg.solve(lifted.T @ (q_lifted[:, None] * lifted) + np.diag(r_lifted),
                           lifted.T * q_lifted)
    error = rng.normal(size=(n, 2))
    dense = (gain @ error.T.ravel()).reshape(2, n).T
    banded = solver.gain(error)
    assert np.linalg.norm(banded - dense) < 1e-9 * np.linalg.norm(dense)
    series = rng.normal(size=(n, 2))
    dense_transpose = (gain.T @ series.T.ravel()).reshape(2, n).T
    assert (np.linalg.norm(solver.gain_transpose(series) - dense_transpose)
            < 1e-9 * np.linalg.norm(dense_transpose))


def test_per_joint_coupling_is_the_dense_block_diagonal_solve(short_models):
    model = short_models[0]
    lifted, n = model.lifted_matrix(), model.n_samples
    law = NormOptimalCoupled(model, 1.0, 0.05, coupling="per_joint")
    error = np.random.default_rng(11).normal(size=(n, 2))
    for joint in range(2):
        block = lifted[joint * n:(joint + 1) * n, joint * n:(joint + 1) * n]
        dense = np.linalg.solve(block.T @ block + 0.05 * np.eye(n), block.T @ error[:, joint])
        change = law.gain(error)[:, joint]
        assert np.linalg.norm(change - dense) < 1e-9 * np.linalg.norm(dense)


def _per_trial_rms(overrides, coupling, trials):
    loaded = load_scenario([TWO_LINK], ["law.type=norm_optimal_coupled",
                                        f"law.coupling={coupling}"] + overrides)
    assert loaded.law.coupling == coupling
    run = run_learning(loaded, trials=trials)
    return np.array([np.sqrt(np.mean(np.square(list(summary.rms.values()))))
                     for summary in run.summaries])


def test_coupled_beats_per_joint_on_the_two_link_arm():
    # params/oh_bien_suh_1988_two_link.yaml as it is (tau = tau^N(modelled) + u, no PD), both
    # laws on the modelled arm's linearisation, same q = 1 and r = 1e-6 ||G||_2^2. Measured
    # RMS over both joints, trials 1..5:
    #   coupled    0.3291 0.1472 0.0522 0.0119 0.0027
    #   per joint  0.3291 0.1005 0.0799 0.0359 0.0249
    # Trial 2 is the per-joint law's (the first trial's 0.44 rad error on joint 2 is far from
    # the reference the model is linearised along); from trial 3 the coupled one is ahead, by
    # 10x at trial 5.
    overrides = ["law.relative_r=1.0e-6"]
    coupled = _per_trial_rms(overrides, "coupled", 5)
    per_joint = _per_trial_rms(overrides, "per_joint", 5)
    ratio = coupled / per_joint
    assert ratio[2] < 0.8 and ratio[3] < 0.5 and ratio[4] < 0.2, ratio
    assert coupled[4] < 0.01 * coupled[0]


def test_coupled_beats_per_joint_on_the_pd_loop():
    # the same arm closed by the robot's joint PD (params/controller_oh_1988.yaml's gains):
    # trial 1's error is 2 mrad, the linearisation holds from the start. Measured RMS:
    #   coupled    2.12e-3 1.55e-5 1.2e-6 ...   per joint  2.12e-3 1.26e-4 2.8e-5 ...
    overrides = PD + ["law.relative_r=1.0e-6"]
    coupled = _per_trial_rms(overrides, "coupled", 3)
    per_joint = _per_trial_rms(overrides, "per_joint", 3)
    ratio = coupled / per_joint
    assert ratio[1] < 0.2 and ratio[2] < 0.1, ratio


@pytest.fixture(scope="module")
def short_pd_models():
    """The modelled and the true arm closed by the robot's PD, 300 samples."""
    reference = oh_1988_two_link_reference(SHORT_PERIOD)
    return tuple(linearise_torque_loop(TwoLinkArm1988(parameters), reference, [300.0, 100.0],
                                       [28.0, 6.0], description=name)
                 for parameters, name in ((MODELED_PARAMETERS, "modeled PD loop"),
                                          (TRUE_PARAMETERS, "true PD loop")))


def test_certificate_matrix_is_the_dense_lifted_one(short_models):
    model, true = short_models
    law = NormOptimalCoupled(model, {"joint1": 1.0, "joint2": 4.0}, None, relative_r=1e-2)
    n = model.n_samples
    lifted, lifted_true = model.lifted_matrix(), true.lifted_matrix()
    q, r = np.repeat(law.q, n), np.repeat(law.r, n)
    gain = np.linalg.solve(lifted.T @ (q[:, None] * lifted) + np.diag(r), lifted.T * q)
    dense = np.sqrt(q)[:, None] * (np.eye(2 * n) - lifted_true @ gain) / np.sqrt(q)
    # reorder joint-major (j N + t) to time-major (t 2 + j) and drop sample 0 (no input
    # reaches it)
    order = (np.arange(2)[None, :] * n + np.arange(n)[:, None]).ravel()[2:]
    matrix = coupled_certificate.contraction_matrix(law, true)
    assert np.abs(matrix - dense[np.ix_(order, order)]).max() < 1e-9 * np.abs(dense).max()


def test_coupled_certificate_is_monotone_where_the_per_joint_one_is_not(short_pd_models):
    model, true = short_pd_models
    memory = Memory(model.joint_names, model.sample_period, np.zeros((model.n_samples, 2)),
                    trial_index=1)
    error = np.random.default_rng(5).normal(size=(model.n_samples, 2)) * 1e-3
    trial = TrialData(model.joint_names, model.sample_period, np.zeros((model.n_samples, 2)),
                      -error, np.zeros((model.n_samples, 2)), trial_index=1)
    # measured on the true PD loop, relative_r 1e-6: coupled sigma_max 0.9942 (rho 0.9942);
    # per joint sigma_max 1.962, rho 0.9855
    verdicts = {}
    for coupling in ("coupled", "per_joint"):
        law = NormOptimalCoupled(model, 1.0, None, coupling, relative_r=1e-6)
        result = law.update(trial, memory, plants=true)
        entry = result.certificate.entries[0]
        verdicts[coupling] = (result.certificate.verdict, entry.max_contraction,
                              entry.spectral_radius)
        np.testing.assert_allclose(result.memory.values, law.gain(error), rtol=1e-12)
    assert verdicts["coupled"][0] == "converges_monotonically" and verdicts["coupled"][1] < 0.999
    assert verdicts["per_joint"][0] == "converges", verdicts
    assert verdicts["per_joint"][1] > 1.5 and verdicts["per_joint"][2] < 0.999
    # the per-joint frequency certificate cannot take the MIMO law: refused with the reason
    with pytest.raises(ILCInputError, match="multivariable"):
        certificates.certify(law, {joint: 1.0 for joint in model.joint_names},
                             model.sample_period, joints=model.joint_names)


def test_refusals(short_models):
    model = short_models[0]
    with pytest.raises(ILCInputError, match="coupling"):
        NormOptimalCoupled(model, coupling="diagonal")
    with pytest.raises(ILCInputError, match="r_weight"):
        NormOptimalCoupled(model, 1.0, {"joint1": 1.0})
    law = NormOptimalCoupled(model, 1.0, 1.0)
    short = Memory(model.joint_names, model.sample_period, np.zeros((10, 2)), trial_index=1)
    trial = TrialData(model.joint_names, model.sample_period, np.zeros((10, 2)),
                      np.zeros((10, 2)), np.zeros((10, 2)), trial_index=1)
    with pytest.raises(ILCInputError, match="samples"):
        law.update(trial, short)
    with pytest.raises(Exception, match="two-link"):
        load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"],
                      ["law.type=norm_optimal_coupled"])


@pytest.mark.slow
def test_ilc_analyze_and_the_learner_certify_the_coupled_law_on_the_true_loop(tmp_path):
    """`ilc analyze` (and so the learner, which certifies through it) runs the lifted MIMO test
    on the true arm's linearisation at the scenario's 1,001 samples, and plots its singular
    values."""
    from ilc_core.learning.records import CertificateRecord
    from ilc_core.scenario.analysis import analyze
    from ilc_core.scenario.plots import plot_analysis
    loaded = load_scenario([TWO_LINK], ["law.type=norm_optimal_coupled",
                                        "law.relative_r=1.0e-6"] + PD)
    analysis = analyze(loaded)
    entry = analysis.entries[0]
    # with the robot's PD the coupled law contracts monotonically in the Q-norm
    assert analysis.verdict == "converges_monotonically" and entry.max_contraction < 1.0
    assert entry.singular_values.size == 2 * (loaded.plant.reference.n_samples - 1)
    record = CertificateRecord.from_analysis(analysis, loaded.margin)
    assert record.verdict == "converges_monotonically"
    assert record.joints[0].lifted_max_singular_value == pytest.approx(entry.max_contraction)
    assert plot_analysis(analysis, tmp_path / "certificate.png").stat().st_size > 10_000
