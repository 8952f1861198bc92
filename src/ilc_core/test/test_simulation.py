"""Closed-loop trials of the papers' scenarios against independent computations."""

import numpy as np
import pytest
from scipy import signal

from ilc_core import scenarios, simulation as sim
from ilc_core.models import Arm1989, Arm1989Parameters, LTV1988, TwoLinkArm1988
from ilc_core.trajectories import quintic_point_to_point
from ilc_core.trial import ILCInputError, Memory


def memory_for(scenario, values, trial_index=1):
    ref = scenario.reference
    return Memory(ref.joint_names, ref.sample_period, values, trial_index=trial_index,
                  injection=scenario.loop.injection)


def lsim_closed_loop(arm, ref):
    """q(t) from scipy.signal.lsim of w(s) (eq. 16), in deviations from the start."""
    out = np.empty_like(ref.position)
    for j in range(arm.n_joints):
        _, y, _ = signal.lsim(arm.closed_loop_transfer(j), ref.position[:, j] - ref.position[0, j],
                              ref.time)
        out[:, j] = y + ref.position[0, j]
    return out


# --- 1989 ---------------------------------------------------------------------------
def test_1989_continuous_pd_matches_lsim_of_w_tightly():
    scenario = scenarios.scenario("deluca1989", feedback_timing="continuous")
    trial = sim.simulate_trial(scenario.loop, scenario.reference)
    np.testing.assert_allclose(
        trial.position, lsim_closed_loop(scenario.loop.arm, scenario.reference), atol=5e-8, rtol=0)


def test_1989_sampled_pd_matches_dlsim_exactly_and_lsim_to_sampling_accuracy():
    scenario = scenarios.scenario("deluca1989")
    ref, arm = scenario.reference, scenario.loop.arm
    trial = sim.simulate_trial(scenario.loop, ref)  # 22,500 steps (its pace: bench/bench_core.py)
    p = arm.parameters
    for j in range(2):
        a = np.array([[0, 1], [0, -arm.damping[j] / arm.inertia[j]]])
        b = np.array([[0], [1 / arm.inertia[j]]])
        ad, bd, *_ = signal.cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), ref.sample_period)
        gain = np.array([[p.kp[j], p.kd[j]]])
        # u = K (r - x) is state feedback plus the input [q_d, qdot_d] through K
        closed = signal.dlti(ad - bd @ gain, bd @ gain, np.eye(2), np.zeros((2, 2)),
                             dt=ref.sample_period)
        _, y, _ = signal.dlsim(closed, np.column_stack([ref.position[:, j], ref.velocity[:, j]]),
                               x0=[ref.position[0, j], 0.0])
        np.testing.assert_allclose(trial.position[:, j], y[:, 0], atol=1e-9)
        np.testing.assert_allclose(trial.velocity[:, j], y[:, 1], atol=1e-8)
    # a 400 us sampled PD is within ~2e-4 of the continuous w(s) response, relative to the error
    difference = np.abs(trial.position - lsim_closed_loop(arm, ref)).max(axis=0)
    assert np.all(difference < 2e-4 * np.abs(trial.error).max(axis=0))


def test_1989_records_feedback_and_command_consistently():
    scenario = scenarios.scenario("deluca1989")
    ref = scenario.reference
    rng = np.random.default_rng(0)
    values = rng.normal(0, 5.0, (ref.n_samples, 2))
    trial = sim.simulate_trial(scenario.loop, ref, memory_for(scenario, values, trial_index=4))
    p = scenario.loop.arm.parameters
    np.testing.assert_allclose(trial.feedback_effort, p.kp * trial.error
                               + p.kd * (ref.velocity - trial.velocity), atol=1e-9)
    np.testing.assert_allclose(trial.command, trial.feedback_effort + values, atol=1e-12)
    np.testing.assert_array_equal(trial.feedforward, values)
    assert trial.trial_index == 4 and trial.injection == "effort"
    np.testing.assert_allclose(trial.acceleration,
                               (trial.command - p.damping * trial.velocity) / p.inertia)


def test_1989_stepwise_path_equals_the_lti_path():
    scenario = scenarios.scenario("deluca1989")
    ref = scenario.reference
    values = 20 * np.sin(np.outer(ref.time, [1.0, 2.0]))
    fast = sim.simulate_trial_record(scenario.loop, ref, memory_for(scenario, values))
    scenario.loop.linear = False
    slow = sim.simulate_trial_record(scenario.loop, ref, memory_for(scenario, values))
    np.testing.assert_allclose(slow.trial.position, fast.trial.position, atol=1e-9)
    np.testing.assert_allclose(slow.states, fast.states, atol=1e-8)


def test_1989_inverse_dynamics_memory_removes_the_error():
    scenario = scenarios.scenario("deluca1989")
    ref, arm = scenario.reference, scenario.loop.arm
    baseline = np.abs(sim.simulate_trial(scenario.loop, ref).error).max()
    ideal = memory_for(scenario, arm.inverse_dynamics(ref.acceleration, ref.velocity))
    residual = np.abs(sim.simulate_trial(scenario.loop, ref, ideal).error).max()
    # left: the acceleration steps of the trapezoid fall between samples (~1.6e-5 rad)
    assert residual < 2e-4 * baseline
    # with a smooth reference and the analog loop the same memory is exact up to the linear
    # interpolation of the torque between samples: |error| ~ T^2/8 max|d2v/dt2| / K_P ~ 6e-8 rad
    smooth = quintic_point_to_point(("joint2", "joint3"), [-1.0, 0.5], [0.5, -0.5], 2.0, 3.0,
                                    400e-6)
    loop = sim.Arm1989Loop(feedback_timing="continuous")
    untaught = np.abs(sim.simulate_trial(loop, smooth).error).max()
    trial = sim.simulate_trial(loop, smooth, Memory(smooth.joint_names, smooth.sample_period,
                                                    arm.inverse_dynamics(smooth.acceleration,
                                                                         smooth.velocity)))
    assert np.abs(trial.error).max() < 1e-7 and np.abs(trial.error).max() < 1e-5 * untaught


def test_1989_nonlinear_options_and_seeded_reset_jitter():
    params = Arm1989Parameters(coulomb_friction=(15.0, 8.0), static_friction=(25.0, 12.0),
                               residual_gravity=(40.0, 10.0), effort_limit=(400.0, 400.0))
    loop = sim.Arm1989Loop(Arm1989(params), initial_jitter=1e-3)
    ref = scenarios.scenario("deluca1989").reference
    first = sim.simulate_trial_record(loop, ref, seed=7)
    again = sim.simulate_trial_record(loop, ref, seed=7)
    other = sim.simulate_trial_record(loop, ref, seed=8)
    np.testing.assert_array_equal(first.trial.position, again.trial.position)
    assert not np.allclose(first.trial.position, other.trial.position)
    assert np.all(np.abs(first.trial.command) <= 400.0 + 1e-12)
    assert first.saturated.shape == (ref.n_samples, 2)


def test_the_extra_logged_state_carries_the_last_command():
    scenario = scenarios.scenario("deluca1989")
    ref = scenario.reference
    values = np.zeros((ref.n_samples, 2))
    base = sim.simulate_trial_record(scenario.loop, ref, memory_for(scenario, values))
    values[-1] = 100.0
    kicked = sim.simulate_trial_record(scenario.loop, ref, memory_for(scenario, values))
    assert base.states.shape == (ref.n_samples + 1, 4)
    np.testing.assert_allclose(kicked.trial.position, base.trial.position, atol=1e-12)
    assert np.all(kicked.states[-1, 2:] > base.states[-1, 2:])
    phi, gamma = scenario.loop.arm.discretize()
    np.testing.assert_allclose(kicked.states[-1, 2:] - base.states[-1, 2:], gamma[:, 1] * 100.0,
                               rtol=1e-6)


# --- Kavli ----------------------------------------------------------------------------------
@pytest.mark.parametrize("position", ["centred", "retracted", "extended"])
def test_kavli_inverse_offset_reproduces_d_and_zero_memory_is_p_times_d(position):
    scenario = scenarios.scenario("kavli1992", arm_position=position)
    ref, servo = scenario.reference, scenario.loop.servo
    d = ref.position[:, 0]
    zero = sim.simulate_trial(scenario.loop, ref)
    b, a = servo.transfer()
    rest = signal.lfilter_zi(b, a) * d[0] / servo.dc_gain
    np.testing.assert_allclose(zero.position[:, 0], signal.lfilter(b, a, d, zi=rest)[0], atol=1e-8)
    assert zero.feedback_effort is None and zero.injection == "position_reference"
    offset = servo.inverse_reference(d) - d
    trial = sim.simulate_trial(scenario.loop, ref, memory_for(scenario, offset[:, None]))
    assert np.abs(trial.error).max() < 1e-6
    np.testing.assert_allclose(trial.command[:, 0], d + offset)


def test_kavli_program_interpolation_and_seeded_noise():
    scenario = scenarios.scenario("kavli1992", program_period=0.05, noise_std=2.0)
    ref = scenario.reference
    offset = np.random.default_rng(1).normal(0, 50, (ref.n_samples, 1))
    one = sim.simulate_trial(scenario.loop, ref, memory_for(scenario, offset), seed=3)
    two = sim.simulate_trial(scenario.loop, ref, memory_for(scenario, offset), seed=3)
    three = sim.simulate_trial(scenario.loop, ref, memory_for(scenario, offset), seed=4)
    np.testing.assert_array_equal(one.position, two.position)
    assert not np.array_equal(one.position, three.position)
    played = one.command[:, 0]
    # knots every 5 samples keep d + u; in between it is the straight line
    np.testing.assert_allclose(played[::5], (ref.position[:, 0] + offset[:, 0])[::5])
    np.testing.assert_allclose(played[1:5], np.interp([1, 2, 3, 4], [0, 5], played[[0, 5]]))
    np.testing.assert_allclose(one.feedforward[:, 0], played - ref.position[:, 0])


# --- De Luca & Ulivi 1992 -------------------------------------------------------------------
def test_elastic_first_trial_error_is_the_motor_pd_lag():
    scenario = scenarios.scenario("deluca_ulivi1992")
    ref = scenario.reference
    trial = sim.simulate_trial(scenario.loop, ref)
    peak = np.abs(trial.error).max(axis=0)
    fine = sim.simulate_trial(sim.ElasticArmLoop(integrator="rk4", substeps=8), ref)
    np.testing.assert_allclose(peak, np.abs(fine.error).max(axis=0), rtol=0.02)
    # quasi-static estimate: -K_D thetadot is balanced by K_P (theta_d - theta), lag ~
    # K_D/K_P * max speed
    p = scenario.loop.arm.parameters
    lag = np.array(p.kd) / np.array(p.kp) * np.abs(ref.velocity).max(axis=0)
    assert np.all((peak > 0.7 * lag) & (peak < 1.5 * lag))
    assert trial.injection == "position_reference"
    np.testing.assert_allclose(trial.command, ref.position)


def test_elastic_nominal_torque_tracks_the_quintic():
    base = scenarios.scenario("deluca_ulivi1992")
    ref, arm = base.reference, base.loop.arm
    nominal = arm.nominal_motion(ref)
    pd = arm.motor_pd()
    pd_on_nominal = pd.feedback_series(ref.position, nominal.motor_position,
                                       nominal.motor_velocity)
    start = np.concatenate([ref.position[0], nominal.motor_position[0], ref.velocity[0],
                            nominal.motor_velocity[0]])
    loop = sim.ElasticArmLoop(injection="effort", initial_state=start)
    memory = Memory(ref.joint_names, ref.sample_period, nominal.effort - pd_on_nominal)
    trial = sim.simulate_trial(loop, ref, memory)
    error = np.abs(trial.error)
    first = np.abs(sim.simulate_trial(base.loop, ref).error).max()
    assert error.max() < 2e-3 and error.max() < 0.02 * first
    assert error[ref.time <= 1.0].max() < 5e-4  # during the move; the rest is the corner at t_f
    np.testing.assert_allclose(trial.feedback_effort + trial.feedforward, trial.command)


def test_elastic_reference_offset_is_a_shift_of_the_link_reference():
    scenario = scenarios.scenario("deluca_ulivi1992")
    ref = scenario.reference
    mu = 0.05 * np.sin(np.outer(ref.time, [3.0, 5.0]))
    shifted = type(ref)(ref.joint_names, ref.sample_period, ref.position + mu, ref.velocity,
                        ref.acceleration)
    with_memory = sim.simulate_trial(scenario.loop, ref, memory_for(scenario, mu))
    direct = sim.simulate_trial(scenario.loop, shifted)
    np.testing.assert_allclose(with_memory.position, direct.position, atol=1e-12)
    np.testing.assert_allclose(with_memory.feedback_effort, direct.feedback_effort, atol=1e-9)


# --- Oh, Bien & Suh 1988 ----------------------------------------------------------------------
def test_two_link_true_inverse_dynamics_tracks_and_modeled_does_not():
    exact = scenarios.scenario("oh1988_two_link", nominal="true")
    trial = sim.simulate_trial(exact.loop, exact.reference)
    assert np.abs(trial.error).max() < 1e-5
    modeled = scenarios.scenario("oh1988_two_link", nominal="modeled")
    baseline = sim.simulate_trial(modeled.loop, modeled.reference)
    assert np.abs(baseline.error).max() > 0.1  # what the learning has to remove
    true_arm = TwoLinkArm1988()
    ref = modeled.reference
    # the missing torque, played as the memory, restores exact tracking
    missing = true_arm.inverse_dynamics(ref.position, ref.velocity,
                                        ref.acceleration) - baseline.command
    repaired = sim.simulate_trial(modeled.loop, ref, memory_for(modeled, missing))
    assert np.abs(repaired.error).max() < 1e-5
    np.testing.assert_allclose(repaired.acceleration, ref.acceleration, atol=1e-3)


def test_ltv_example_exact_input_and_zero_input():
    scenario = scenarios.scenario("oh1988_example1")
    ref = scenario.reference
    assert sim.simulate_trial(scenario.loop, ref).position.max() == 0.0
    u = LTV1988().input_for_state_trajectory(ref.time, ref.position[:, 0], ref.velocity[:, 0],
                                             ref.acceleration[:, 0])
    trial = sim.simulate_trial(scenario.loop, ref, memory_for(scenario, u[:, None]))
    assert np.abs(trial.error).max() < 1e-5
    assert np.abs(trial.velocity - trial.reference_velocity).max() < 1e-5


# --- the contract -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", scenarios.SCENARIO_NAMES)
def test_every_scenario_runs_and_returns_a_trial_on_the_reference_grid(name):
    scenario = scenarios.scenario(name)
    trial = sim.simulate_trial(scenario.loop, scenario.reference, scenario.zero_memory())
    assert trial.joint_names == scenario.reference.joint_names
    assert trial.n_samples == scenario.reference.n_samples
    assert trial.sample_period == scenario.reference.sample_period
    assert trial.injection == scenario.loop.injection


def test_mismatched_memories_are_refused():
    scenario = scenarios.scenario("deluca_ulivi1992")
    ref = scenario.reference
    cases = [
        (Memory(ref.joint_names, ref.sample_period, np.zeros((ref.n_samples, 2)),
                injection="effort"), "injected"),
        (Memory(ref.joint_names, ref.sample_period, np.zeros((10, 2)),
                injection="position_reference"), "samples"),
        (Memory(("a", "b"), ref.sample_period, np.zeros((ref.n_samples, 2)),
                injection="position_reference"), "joints"),
        (Memory(ref.joint_names, 0.001, np.zeros((ref.n_samples, 2)),
                injection="position_reference"), "period"),
    ]
    for memory, message in cases:
        with pytest.raises(ILCInputError, match=message):
            sim.simulate_trial(scenario.loop, ref, memory)
    with pytest.raises(ILCInputError, match="unknown scenario"):
        scenarios.scenario("nope")
    with pytest.raises(ILCInputError, match="deluca1989"):
        scenarios.scenario("deluca1989", colour="red")
    with pytest.raises(ILCInputError, match="joints"):
        sim.simulate_trial(sim.Arm1989Loop(), ref)
