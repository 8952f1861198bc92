"""The engine's loops on a noisy arm (noise.*): what they record, how the noise enters, the
scenario keys, and the noisy 1989 variant over 40 trials."""

import json
import pathlib

import numpy as np
import pytest

from ilc_core import simulation as sim
from ilc_core.cli import main
from ilc_core.control import JointPD
from ilc_core.models import Arm1989, Arm1989Parameters, TwoLinkArm1988
from ilc_core.scenario import load_scenario
from ilc_core.trajectories import quintic_point_to_point
from ilc_core.trial import ILCInputError, Memory
from ilc_formats.parameter_files import ParameterError
from ilc_formats.trial_noise import NoiseSpec

ROOT = pathlib.Path(__file__).resolve().parents[3]
NOISY_1989 = ROOT / "params" / "deluca_paesano_ulivi_1989_noisy.yaml"
NOISY_TWO_LINK = ROOT / "params" / "oh_bien_suh_1988_two_link_noisy.yaml"
CLEAN_1989 = ROOT / "params" / "deluca_paesano_ulivi_1989.yaml"
POSITION_LSB, VELOCITY_LSB = 2 * np.pi / 2 ** 16, 1 / 2 ** 11
ADDITIVE = NoiseSpec(seed=3, position_std=(POSITION_LSB,), velocity_std=(VELOCITY_LSB,),
                     disturbance_std=(12.0, 6.0), disturbance_band_hz=(0.1, 1.0),
                     start_std=(1.745e-4,))
QUANTISED = NoiseSpec(seed=3, position_std=(POSITION_LSB,), velocity_std=(VELOCITY_LSB,),
                      position_resolution=POSITION_LSB, velocity_resolution=VELOCITY_LSB,
                      disturbance_std=(12.0, 6.0), disturbance_band_hz=(0.1, 1.0))


def short_1989_reference():
    """A 1 s quintic move on the 1989 arm's 400 us grid (the stepwise loop runs 2,500 steps)."""
    return quintic_point_to_point(("joint2", "joint3"), [-0.5, 0.3], [0.2, -0.4], 0.8, 1.0,
                                  400e-6)


def some_memory(reference, injection="effort", seed=0):
    rng = np.random.default_rng(seed)
    values = np.cumsum(rng.normal(0.0, 0.5, (reference.n_samples, reference.n_joints)), axis=0)
    return Memory(reference.joint_names, reference.sample_period, values, injection=injection)


def test_a_noisy_trial_is_reproducible_and_differs_from_trial_to_trial():
    reference = short_1989_reference()
    loop = sim.Arm1989Loop(noise=QUANTISED)
    first = sim.simulate_trial(loop, reference, trial_index=4)
    again = sim.simulate_trial(loop, reference, trial_index=4)
    other = sim.simulate_trial(loop, reference, trial_index=5)
    np.testing.assert_array_equal(first.position, again.position)
    np.testing.assert_array_equal(first.velocity, again.velocity)
    assert np.sqrt(np.mean((first.position - other.position) ** 2)) > 1e-4
    # the older seed argument does not move noise.*: it draws from (noise.seed, trial_index)
    np.testing.assert_array_equal(
        first.position, sim.simulate_trial(loop, reference, seed=99, trial_index=4).position)


def test_without_noise_the_loops_run_exactly_as_before():
    reference = short_1989_reference()
    memory = some_memory(reference)
    plain = sim.simulate_trial_record(sim.Arm1989Loop(), reference, memory, trial_index=2)
    silent = sim.simulate_trial_record(sim.Arm1989Loop(noise=NoiseSpec()), reference, memory,
                                       trial_index=2)
    for name in ("position", "velocity", "command", "feedback_effort", "acceleration"):
        np.testing.assert_array_equal(getattr(plain.trial, name), getattr(silent.trial, name))
    np.testing.assert_array_equal(plain.states, silent.states)
    clean = load_scenario([CLEAN_1989])
    assert clean.plant.noise is None and clean.plant.loop.noise is None


def test_the_linear_path_and_the_stepwise_path_agree_with_additive_noise():
    reference = short_1989_reference()
    memory = some_memory(reference)
    linear_loop = sim.Arm1989Loop(noise=ADDITIVE)
    assert linear_loop.linear
    stepwise_loop = sim.Arm1989Loop(noise=ADDITIVE)
    stepwise_loop.linear = False   # the per-sample loop that quantisation and friction need
    fast = sim.simulate_trial_record(linear_loop, reference, memory, trial_index=7)
    slow = sim.simulate_trial_record(stepwise_loop, reference, memory, trial_index=7)
    moved = np.abs(fast.trial.position - reference.position).max()
    assert moved > 1e-3   # the noise and the memory move the arm: the comparison is not empty
    # rounding only (lfilter against the per-sample recursion): 1e-5 of a resolver count
    np.testing.assert_allclose(fast.trial.position, slow.trial.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.trial.velocity, slow.trial.velocity, rtol=0, atol=1e-8)
    np.testing.assert_allclose(fast.trial.feedback_effort, slow.trial.feedback_effort, rtol=0,
                               atol=1e-5)
    np.testing.assert_allclose(fast.trial.acceleration, slow.trial.acceleration, rtol=0,
                               atol=1e-6)
    np.testing.assert_allclose(fast.states, slow.states, rtol=0, atol=1e-9)


def test_the_recorded_state_is_the_measured_one_and_the_start_is_offset():
    reference = short_1989_reference()
    record = sim.simulate_trial_record(sim.Arm1989Loop(noise=ADDITIVE), reference, trial_index=3)
    realisation = ADDITIVE.for_trial(3, reference.joint_names)
    position_noise, velocity_noise = realisation.draw_sensor_noise(reference.n_samples)
    true_position, true_velocity = record.states[:-1, :2], record.states[:-1, 2:]
    np.testing.assert_allclose(record.trial.position - true_position, position_noise, rtol=0,
                               atol=1e-15)
    np.testing.assert_allclose(record.trial.velocity - true_velocity, velocity_noise, rtol=0,
                               atol=1e-15)
    np.testing.assert_array_equal(record.states[0, :2],
                                  reference.position[0] + realisation.start_offset)
    # the PD acted on the measured values
    pd = sim.Arm1989Loop().pd
    np.testing.assert_allclose(
        record.trial.feedback_effort,
        pd.kp * (reference.position - record.trial.position)
        + pd.kd * (reference.velocity - record.trial.velocity), rtol=1e-12, atol=1e-9)


def test_the_disturbance_adds_to_the_effort_at_the_joint():
    """A disturbance alone moves the arm as the same torque played as feedforward would, and the
    recorded command (what was commanded) does not hold it."""
    reference = short_1989_reference()
    spec = NoiseSpec(seed=2, disturbance_std=(12.0, 6.0), disturbance_band_hz=(0.1, 1.0))
    disturbed = sim.simulate_trial_record(sim.Arm1989Loop(noise=spec), reference, trial_index=1)
    torque = spec.for_trial(1, reference.joint_names).disturbance(reference.time)
    as_memory = sim.simulate_trial_record(
        sim.Arm1989Loop(), reference,
        Memory(reference.joint_names, reference.sample_period, torque), trial_index=1)
    np.testing.assert_allclose(disturbed.trial.position, as_memory.trial.position, rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(disturbed.trial.command + torque, as_memory.trial.command,
                               rtol=0, atol=1e-9)
    assert np.abs(disturbed.trial.position - reference.position).max() > 1e-3


def test_quantised_readings_are_on_the_converters_grid():
    reference = short_1989_reference()
    trial = sim.simulate_trial(sim.Arm1989Loop(noise=QUANTISED), reference, trial_index=2)
    for values, step in ((trial.position, POSITION_LSB), (trial.velocity, VELOCITY_LSB)):
        counts = values / step
        np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
    assert np.unique(np.round(trial.position[:, 0] / POSITION_LSB)).size > 100


def test_the_torque_loop_records_and_feeds_back_the_measured_state():
    arm = TwoLinkArm1988()
    reference = quintic_point_to_point(arm.joint_names, [0.0, -0.8], [0.3, -0.5], 0.8, 1.0,
                                       0.001)
    pd = JointPD([300.0, 100.0], [28.0, 6.0], joint_names=arm.joint_names)
    nominal = (lambda ref: arm.inverse_dynamics(ref.position, ref.velocity, ref.acceleration))
    spec = NoiseSpec(seed=4, position_std=(POSITION_LSB,), velocity_std=(VELOCITY_LSB,),
                     position_resolution=POSITION_LSB, disturbance_std=(0.5, 0.11),
                     disturbance_band_hz=(0.5, 5.0), start_std=(1.745e-4,))
    loop = sim.TorqueLoop(arm, nominal=nominal, pd=pd, noise=spec)
    record = sim.simulate_trial_record(loop, reference, trial_index=6)
    again = sim.simulate_trial_record(loop, reference, trial_index=6)
    other = sim.simulate_trial_record(loop, reference, trial_index=7)
    np.testing.assert_array_equal(record.trial.position, again.trial.position)
    assert not np.allclose(record.trial.position, other.trial.position, rtol=0, atol=1e-5)
    counts = record.trial.position / POSITION_LSB
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
    true_position = record.states[:-1, :2]
    assert 0.0 < np.abs(record.trial.position - true_position).max() < 6 * POSITION_LSB
    np.testing.assert_allclose(
        record.trial.feedback_effort,
        pd.kp * (reference.position - record.trial.position)
        + pd.kd * (reference.velocity - record.trial.velocity), rtol=1e-12, atol=1e-9)
    offset = spec.for_trial(6, arm.joint_names).start_offset
    np.testing.assert_array_equal(record.states[0, :2], reference.position[0] + offset)
    clean = sim.simulate_trial_record(sim.TorqueLoop(arm, nominal=nominal, pd=pd), reference)
    assert np.abs(record.states[:, :2] - clean.states[:, :2]).max() > 1e-4


def test_noise_keys_build_the_loops_and_bad_combinations_are_refused():
    scenario = load_scenario([NOISY_1989])
    assert scenario.trials == 40 and scenario.robot == "deluca_1989"
    assert scenario.plant.noise == scenario.plant.loop.noise
    assert scenario.plant.noise.quantised
    assert scenario.plant.noise.disturbance_std == (12.0, 6.0)
    two_link = load_scenario([NOISY_TWO_LINK])
    assert two_link.plant.loop.noise is two_link.plant.noise and two_link.plant.noise.enabled
    with pytest.raises(ParameterError, match="plant.initial_jitter and noise.start_std"):
        load_scenario([NOISY_1989], ["plant.initial_jitter=0.001"])
    with pytest.raises(ParameterError, match="plant.quantisation.position and "
                                             "noise.position_resolution"):
        load_scenario([NOISY_1989], ["plant.quantisation.position=0.0001"])
    with pytest.raises(ParameterError, match=r"noise\.disturbance_std has 3 values"):
        load_scenario([NOISY_1989], ["noise.disturbance_std=[1.0, 2.0, 3.0]"])
    with pytest.raises(ParameterError, match=r"noise\.loudness"):
        load_scenario([NOISY_1989], ["noise.loudness=1.0"])
    with pytest.raises(ParameterError, match="geared_arm_1989 and two_link_1988"):
        load_scenario([ROOT / "params" / "kavli_1992.yaml"], ["noise.position_std=[0.001]"])
    with pytest.raises(ILCInputError, match="sampled PD"):
        sim.Arm1989Loop(feedback_timing="continuous", noise=ADDITIVE)
    with pytest.raises(ILCInputError, match="initial_jitter and noise.start_std"):
        sim.Arm1989Loop(initial_jitter=1e-3, noise=ADDITIVE)
    quantised_arm = Arm1989(Arm1989Parameters(position_resolution=POSITION_LSB))
    with pytest.raises(ILCInputError, match="noise.position_resolution"):
        sim.Arm1989Loop(quantised_arm, noise=QUANTISED)
    # the older keys alone keep working: the arm's own quantisation under white noise
    trial = sim.simulate_trial(sim.Arm1989Loop(quantised_arm, noise=ADDITIVE),
                               short_1989_reference(), trial_index=1)
    counts = trial.position / POSITION_LSB
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)


def _nonrepeating_rms(scenario, memory, first_trial, pairs):
    """RMS of (e_k - e_{k-1}) / sqrt 2 over ``pairs`` pairs of trials at one fixed memory."""
    plant = scenario.plant
    squares = []
    for pair in range(pairs):
        a, b = (sim.simulate_trial(plant.loop, plant.reference, memory,
                                   trial_index=first_trial + 2 * pair + offset).error
                for offset in (0, 1))
        squares.append(np.mean(((b - a) / np.sqrt(2)) ** 2, axis=0))
    return np.sqrt(np.mean(squares, axis=0))


@pytest.mark.slow
def test_the_noisy_1989_variant_runs_40_trials_and_sits_at_a_noise_floor(capsys):
    """``ilc simulate`` on the noisy variant: the non-repeating part of a trial's error is 1.5-4x
    the noise-free converged residual (~0.0018, 0.0015 rad: the floor is set by the noise), and
    the last trials' RMS sits above that residual, at the noise's level."""
    status = main(["simulate", str(NOISY_1989), "--trials", "40", "--json"])
    out = capsys.readouterr().out
    assert status == 0
    report = json.loads(out)
    rms = np.array([[trial["rms"][joint] for joint in ("joint2", "joint3")]
                    for trial in report["trials"]])
    assert rms.shape == (40, 2)
    last = np.sqrt(np.mean(rms[-10:] ** 2, axis=0))
    clean_residual = np.array([0.0018, 0.0015])
    scenario = load_scenario([NOISY_1989])
    zero = Memory.zeros(scenario.plant.joint_names, scenario.plant.sample_period,
                        scenario.plant.reference.n_samples)
    nonrepeating = _nonrepeating_rms(scenario, zero, 1000, 3)
    with capsys.disabled():
        print(f"\nnoisy 1989: last-10 RMS {last}, non-repeating RMS {nonrepeating}, "
              f"non-repeating / clean residual {nonrepeating / clean_residual}")
    assert np.all(nonrepeating > 1.5 * clean_residual)
    assert np.all(nonrepeating < 4.0 * clean_residual)
    assert np.all(last > 1.5 * clean_residual) and np.all(last < 4.0 * nonrepeating)
