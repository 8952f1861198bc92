"""noise.* on the simulated arm (trial_noise_source.py): the engine's realisation of trial k, a new
one at every reset, reproducible, and nothing at all when every part is 0."""

import numpy as np
import pytest

from ilc_formats.trial_noise import NoiseSpec
from sim_bridge.disturbances import Disturbances, ExternalTorque
from sim_bridge.errors import SimulatorInputError
from sim_bridge.parameters import options_from_parameters
from sim_bridge.physics import ArmSimulator

START = {"joint2": -1.2, "joint3": -1.0}
COMMAND = {"joint2": 20.0, "joint3": -10.0}
NOISE = NoiseSpec(seed=7, position_std=(1e-4, 2e-4), velocity_std=(1e-3,),
                  disturbance_std=(4.0, 2.0), start_std=(1e-3,))


def arm(noise=NoiseSpec(), first_trial=1, **options):
    return ArmSimulator("deluca_1989", noise=noise, first_trial=first_trial, **options)


def trial(sim, steps=120, trial_index=None):
    """(measured rows, true rows) of one trial from START: position then velocity per joint."""
    measured, true = [], []
    state = sim.reset(START, trial_index=trial_index)
    for step in range(steps + 1):
        exact = sim.state(measured=False)
        measured.append(np.concatenate([state.positions, state.velocities]))
        true.append(np.concatenate([exact.positions, exact.velocities]))
        if step < steps:
            sim.set_efforts(COMMAND)
            state = sim.step()
    return np.array(measured), np.array(true)


def test_without_noise_every_trial_is_bit_identical_and_as_before():
    with arm() as sim, ArmSimulator("deluca_1989") as before:
        first, second = trial(sim), trial(sim)
        old = trial(before)
    assert first[0].tobytes() == second[0].tobytes() == old[0].tobytes()
    assert np.array_equal(first[0], first[1])  # measured = true


def test_each_reset_starts_the_next_trial_reproducibly_from_the_seed():
    with arm(NOISE) as sim:
        trials = [trial(sim) for _ in range(3)]
    with arm(NOISE) as again:
        repeated = [trial(again) for _ in range(3)]
    with arm(NOISE) as named:
        second = trial(named, trial_index=2)
    for (measured, _), (measured_again, _) in zip(trials, repeated):
        assert measured.tobytes() == measured_again.tobytes()
    assert not np.array_equal(trials[0][0], trials[1][0])
    assert not np.array_equal(trials[0][1], trials[1][1])  # the true motion differs too
    assert second[0].tobytes() == trials[1][0].tobytes()   # the 2nd reset is trial 2


def test_first_trial_shifts_the_count_as_a_resumed_run_needs():
    with arm(NOISE, first_trial=5) as resumed, arm(NOISE) as fresh:
        fifth = trial(resumed)
        named = trial(fresh, trial_index=5)
    assert fifth[0].tobytes() == named[0].tobytes()


def test_the_realisation_is_the_specs_start_offset_measurement_and_disturbance():
    trial_index = 3
    with arm(NOISE) as sim:
        measured, true = trial(sim, trial_index=trial_index)
    # the same draws as the engine's, in the same order: the start, then one row per sample
    expected = NOISE.for_trial(trial_index, ("joint2", "joint3"))
    np.testing.assert_array_equal(true[0, :2], np.array(list(START.values()))
                                  + expected.start_offset)
    position, velocity = expected.measure(true[:, :2], true[:, 2:])
    np.testing.assert_array_equal(measured, np.hstack([position, velocity]))
    # the disturbance acts as an external torque d(t) at every physics step would
    external = ExternalTorque(enabled=True, function=lambda t: expected.disturbance(t))
    offset = NoiseSpec(seed=NOISE.seed, start_std=NOISE.start_std)  # the same start, no torque
    with arm(offset, disturbances=Disturbances(external_torque=external)) as reference:
        _, true_reference = trial(reference, trial_index=trial_index)
    np.testing.assert_allclose(true, true_reference, rtol=0, atol=1e-12)
    with arm(offset) as undisturbed:
        _, true_undisturbed = trial(undisturbed, trial_index=trial_index)
    assert np.abs(true - true_undisturbed).max() > 1e-6


def test_quantisation_rounds_the_measurement_to_the_resolution():
    step = 2 * np.pi / 2 ** 16
    with arm(NoiseSpec(position_resolution=step, velocity_resolution=1 / 2 ** 11)) as sim:
        measured, true = trial(sim, steps=40)
    np.testing.assert_allclose(measured[:, :2] / step, np.round(measured[:, :2] / step),
                               atol=1e-6)
    assert np.abs(measured[:, :2] - true[:, :2]).max() <= step / 2 + 1e-12
    with arm(NoiseSpec(position_resolution=step)) as same:  # quantisation alone repeats
        first, second = trial(same, steps=40), trial(same, steps=40)
    assert first[0].tobytes() == second[0].tobytes()


def test_noise_keys_come_from_the_parameters_and_bad_ones_are_refused():
    options, _ = options_from_parameters({"robot": "deluca_1989", "noise.seed": 4,
                                          "noise.position_std": [1e-4, 2e-4],
                                          "noise.disturbance_band_hz": [0.5, 3.0],
                                          "trial.first_index": 9})
    assert options.noise == NoiseSpec(seed=4, position_std=(1e-4, 2e-4),
                                      disturbance_band_hz=(0.5, 3.0))
    assert options.first_trial == 9
    with pytest.raises(SimulatorInputError, match="noise.start_std"):
        options_from_parameters({"robot": "deluca_1989", "noise.start_std": -1.0})
    with pytest.raises(SimulatorInputError, match="noise.velocity_noise"):
        options_from_parameters({"robot": "deluca_1989", "noise.velocity_noise": 1.0})
    with pytest.raises(SimulatorInputError, match="3 values, the robot 2 joints"):
        arm(NoiseSpec(position_std=(1e-4, 1e-4, 1e-4)))
    with pytest.raises(SimulatorInputError, match="trial.first_index"):
        arm(NOISE, first_trial=0)
