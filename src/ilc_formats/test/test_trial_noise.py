"""The seeded non-repeating parts of a trial (ilc_formats.trial_noise)."""

import numpy as np
import pytest

from ilc_formats.errors import ILCInputError
from ilc_formats.trial_noise import COMPONENT_SPACING_HZ, NoiseSpec

JOINTS = ("joint2", "joint3")


def _disturbed(std=(0.5, 2.0), band=(0.2, 5.0), seed=3) -> NoiseSpec:
    return NoiseSpec(seed=seed, disturbance_std=std, disturbance_band_hz=band)


def test_no_keys_is_off_and_round_trips_through_flat_keys():
    assert not NoiseSpec().enabled
    assert not NoiseSpec.from_flat({"plant.model": "geared_arm_1989"}).enabled
    spec = NoiseSpec(seed=4, position_std=(1e-4, 2e-4), velocity_resolution=1 / 2 ** 11,
                     disturbance_std=(0.1,), disturbance_band_hz=(0.5, 4.0), start_std=(1e-4,))
    assert spec.enabled and spec.quantised
    flat = spec.to_flat()
    assert flat["noise.position_std"] == [1e-4, 2e-4] and flat["noise.seed"] == 4
    assert NoiseSpec.from_flat(flat) == spec
    assert NoiseSpec.from_flat(spec.to_flat("sim.noise."), prefix="sim.noise.") == spec


def test_disturbance_std_is_as_given_over_time_and_over_trials():
    spec = _disturbed()
    times = np.arange(0.0, 400.0, 0.01)   # 400 s: some 2 B T = 3800 degrees of freedom
    over_time = spec.for_trial(0, JOINTS).disturbance(times).std(axis=0)
    np.testing.assert_allclose(over_time, [0.5, 2.0], rtol=0.06)
    at_fixed_times = np.array([spec.for_trial(k, JOINTS).disturbance(np.array([0.0, 1.3]))
                               for k in range(400)])          # (trials, times, joints)
    np.testing.assert_allclose(at_fixed_times.std(axis=0), [[0.5, 2.0]] * 2, rtol=0.12)
    assert abs(at_fixed_times.mean(axis=0)).max() < 4 * 2.0 / np.sqrt(400)


def test_disturbance_spectrum_lies_in_its_band():
    spec = _disturbed(std=(1.0,), band=(1.0, 3.0))
    period = 0.01
    times = np.arange(0.0, 200.0, period)
    signal = spec.for_trial(5, ("j",)).disturbance(times)[:, 0]
    window = np.hanning(times.size)
    power = np.abs(np.fft.rfft(signal * window)) ** 2
    frequency = np.fft.rfftfreq(times.size, period)
    inside = (frequency >= 1.0 - 0.05) & (frequency <= 3.0 + 0.05)
    assert power[~inside].sum() / power.sum() < 1e-3
    # and flat inside: each half of the band carries about half the power
    lower = (frequency >= 1.0) & (frequency < 2.0)
    upper = (frequency >= 2.0) & (frequency <= 3.0)
    assert 0.8 < power[lower].sum() / power[upper].sum() < 1.25


def test_components_are_spaced_densely_and_do_not_repeat_within_a_trial():
    trial = _disturbed(band=(0.2, 5.0)).for_trial(0, JOINTS)
    assert trial.frequencies_hz.size == round(4.8 / COMPONENT_SPACING_HZ)
    assert np.all((trial.frequencies_hz >= 0.2) & (trial.frequencies_hz <= 5.0))
    # a grid of spacing df would repeat after 1 / df = 100 s; the jitter inside each bin breaks it
    repeat = 1.0 / COMPONENT_SPACING_HZ
    times = np.linspace(0.0, 3.0, 300)
    first, later = trial.disturbance(times), trial.disturbance(times + repeat)
    assert np.abs(first - later).max() > 0.3


def test_reproducible_from_seed_and_trial_and_different_across_trials():
    spec = NoiseSpec(seed=7, position_std=(1e-3,), velocity_std=(1e-2,), disturbance_std=(1.0,),
                     start_std=(1e-4,))
    times = np.linspace(0.0, 2.0, 50)
    zeros = np.zeros((50, 2))
    one, again, other = (spec.for_trial(k, JOINTS) for k in (3, 3, 4))
    np.testing.assert_array_equal(one.start_offset, again.start_offset)
    np.testing.assert_array_equal(one.disturbance(times), again.disturbance(times))
    np.testing.assert_array_equal(one.measure(zeros, zeros)[0], again.measure(zeros, zeros)[0])
    assert not np.allclose(one.start_offset, other.start_offset)
    assert not np.allclose(one.disturbance(times), other.disturbance(times))
    other_seed = NoiseSpec(seed=8, disturbance_std=(1.0,)).for_trial(3, JOINTS)
    assert not np.allclose(one.disturbance(times), other_seed.disturbance(times))
    # the disturbance is evaluable at any time: one sample at a time equals the batch
    np.testing.assert_allclose(np.array([one.disturbance(t) for t in times]),
                               one.disturbance(times), rtol=0, atol=1e-12)


def test_measurement_rows_are_drawn_in_call_order_and_quantised_on_the_grid():
    resolution, velocity_resolution = 2 * np.pi / 2 ** 16, 1 / 2 ** 11
    spec = NoiseSpec(seed=1, position_std=(resolution,), velocity_std=(velocity_resolution,),
                     position_resolution=resolution, velocity_resolution=velocity_resolution)
    rng = np.random.default_rng(0)
    position, velocity = rng.normal(size=(30, 2)), rng.normal(size=(30, 2))
    batch = spec.for_trial(2, JOINTS).measure(position, velocity)
    stepwise_trial = spec.for_trial(2, JOINTS)
    rows = [stepwise_trial.measure(p, v) for p, v in zip(position, velocity)]
    np.testing.assert_array_equal(batch[0], np.array([row[0] for row in rows]))
    np.testing.assert_array_equal(batch[1], np.array([row[1] for row in rows]))
    levels = batch[0] / resolution
    np.testing.assert_allclose(levels, np.round(levels), atol=1e-6)
    velocity_levels = batch[1] / velocity_resolution
    np.testing.assert_allclose(velocity_levels, np.round(velocity_levels), atol=1e-6)
    assert 0.0 < np.abs(batch[0] - position).max() < 5 * resolution


def test_white_sensor_noise_has_its_std_and_the_start_offset_its_own():
    spec = NoiseSpec(seed=2, position_std=(1e-3, 2e-3), velocity_std=(0.1,),
                     start_std=(1e-4, 3e-4))
    zeros = np.zeros((20000, 2))
    position, velocity = spec.for_trial(0, JOINTS).measure(zeros, zeros)
    np.testing.assert_allclose(position.std(axis=0), [1e-3, 2e-3], rtol=0.03)
    np.testing.assert_allclose(velocity.std(axis=0), [0.1, 0.1], rtol=0.03)
    starts = np.array([spec.for_trial(k, JOINTS).start_offset for k in range(2000)])
    np.testing.assert_allclose(starts.std(axis=0), [1e-4, 3e-4], rtol=0.08)


def test_a_part_switched_on_does_not_shift_the_others_realisation():
    base = NoiseSpec(seed=5, disturbance_std=(1.0,))
    more = NoiseSpec(seed=5, disturbance_std=(1.0,), start_std=(1e-3,), position_std=(1e-3,))
    times = np.linspace(0.0, 1.0, 20)
    np.testing.assert_array_equal(base.for_trial(1, JOINTS).disturbance(times),
                                  more.for_trial(1, JOINTS).disturbance(times))


@pytest.mark.parametrize("key, value", [
    ("noise.position_std", -1e-3), ("noise.velocity_std", "loud"), ("noise.seed", -1),
    ("noise.seed", 1.5), ("noise.disturbance_band_hz", [5.0, 1.0]),
    ("noise.disturbance_band_hz", [1.0]), ("noise.position_resolution", float("nan")),
    ("noise.start_std", []), ("noise.loudness", 1.0), ("noise.disturbance_std", True)])
def test_bad_keys_are_refused_naming_the_key(key, value):
    with pytest.raises(ILCInputError, match=key.replace(".", r"\.")):
        NoiseSpec.from_flat({key: value})


def test_per_joint_values_must_match_the_joints():
    spec = NoiseSpec(position_std=(1e-3, 1e-3, 1e-3))
    with pytest.raises(ILCInputError, match="noise.position_std has 3 values"):
        spec.for_trial(0, JOINTS)
    with pytest.raises(ILCInputError, match="trial_index"):
        NoiseSpec().for_trial(-1, JOINTS)
