"""The measured noise floor (ilc_core.noise_floor.estimate) on synthetic trials: a known repeating
error plus known coloured noise, so that what the estimate should find is known exactly."""

import io

import numpy as np
import pytest
from scipy import signal

from ilc_core.noise_floor import FloorEstimate, FloorEstimator
from ilc_core.trial import ILCInputError

JOINTS = ("shoulder", "elbow")
SAMPLE_PERIOD = 0.002
N_SAMPLES = 2000                      # 4 s trials
NOISE_RMS = np.array([2e-3, 5e-4])    # rad, per joint
NOISE_CUTOFF_HZ = 5.0                 # the noise is white through a 2nd-order low-pass
TIME = np.arange(N_SAMPLES) * SAMPLE_PERIOD
REPEATING = np.stack([1e-2 * np.sin(2 * np.pi * 1.3 * TIME),
                      4e-3 * np.cos(2 * np.pi * 0.7 * TIME)], axis=1)
REPEATING_RMS = np.sqrt(np.mean(np.square(REPEATING), axis=0))
FILTER = signal.butter(2, NOISE_CUTOFF_HZ, fs=1.0 / SAMPLE_PERIOD)


def _filter_power_gain() -> float:
    """The low-pass's output variance for unit white input (sum of its squared impulse
    response)."""
    impulse = np.zeros(20000)
    impulse[0] = 1.0
    return float(np.sum(np.square(signal.lfilter(*FILTER, impulse))))


GAIN = np.sqrt(_filter_power_gain())


def noise(rng) -> np.ndarray:
    """One trial's coloured noise, RMS NOISE_RMS per joint (the filter run in first)."""
    white = rng.standard_normal((N_SAMPLES + 1000, len(JOINTS)))
    return signal.lfilter(*FILTER, white, axis=0)[1000:] / GAIN * NOISE_RMS


def band_rms_true(bands) -> np.ndarray:
    """(n_bands, n_joints) the noise's true RMS in each band, from the filter's response."""
    frequencies, response = signal.freqz(*FILTER, worN=200000, fs=1.0 / SAMPLE_PERIOD)
    # one-sided density of unit-variance-scaled noise: 2 |H|^2 dt / GAIN^2
    density = 2.0 * np.square(np.abs(response)) * SAMPLE_PERIOD / GAIN ** 2
    step = frequencies[1] - frequencies[0]
    out = []
    for low, high in bands:
        inside = (frequencies >= low) & (frequencies < high)
        out.append(np.sqrt(np.sum(density[inside]) * step) * NOISE_RMS)
    return np.array(out)


def run(trials, seed=0, settle=2, window=10, learning=False, tell_effect=True):
    """An estimator fed ``trials`` trials; with ``learning`` the repeating part shrinks by half a
    trial on top of the noise (a memory still converging), its change given when
    ``tell_effect``."""
    rng = np.random.default_rng(seed)
    estimator = FloorEstimator(JOINTS, SAMPLE_PERIOD, settle_trials=settle, window=window)
    transient = np.stack([3e-2 * np.sin(2 * np.pi * 0.4 * TIME)] * 2, axis=1)
    previous = None
    for k in range(trials):
        repeating = REPEATING + (transient * 0.5 ** k if learning else 0.0)
        effect = None if previous is None or not tell_effect else repeating - previous
        estimator.add_trial(repeating + noise(rng), effect)
        previous = repeating
    return estimator


def test_none_until_a_pair_after_settling():
    rng = np.random.default_rng(1)
    estimator = FloorEstimator(JOINTS, SAMPLE_PERIOD, settle_trials=3, window=10)
    for _ in range(4):
        estimator.add_trial(REPEATING + noise(rng))
        assert estimator.estimate() is None
    estimator.add_trial(REPEATING + noise(rng))
    assert estimator.estimate().trials_used == 2


def test_recovers_both_parts_within_the_interval():
    estimate = run(12)
    assert isinstance(estimate.estimate(), FloorEstimate)
    estimate = estimate.estimate()
    assert estimate.trials_used == 10
    low, high = estimate.nonrepeating_rms_interval
    assert np.all(low <= NOISE_RMS) and np.all(NOISE_RMS <= high), (low, high)
    assert np.allclose(estimate.nonrepeating_rms, NOISE_RMS, rtol=0.15)
    low, high = estimate.repeating_rms_interval
    assert np.all(low <= REPEATING_RMS) and np.all(REPEATING_RMS <= high), (low, high)
    assert np.allclose(estimate.floor_rms,
                       np.sqrt(REPEATING_RMS ** 2 + NOISE_RMS ** 2), rtol=0.05)
    # per band: the true band RMS within the band's interval wherever the noise has power
    truth = band_rms_true(estimate.bands_hz)
    low, high = estimate.nonrepeating_band_rms_interval
    strong = truth > 0.05 * NOISE_RMS
    assert np.count_nonzero(strong) >= 4
    assert np.all((low <= truth) | ~strong) and np.all((truth <= high) | ~strong)
    # the bands' powers add up to the whole
    assert np.allclose(np.sqrt(np.sum(np.square(estimate.nonrepeating_band_rms), axis=0)),
                       estimate.nonrepeating_rms, rtol=0.05)


def test_default_bands_are_octaves_down_from_nyquist():
    bands = run(5).estimate().bands_hz
    nyquist = 0.5 / SAMPLE_PERIOD
    assert bands[-1] == (nyquist / 2, nyquist) and bands[0][0] == 0.0
    assert all(np.isclose(high, 2 * low) for low, high in bands[1:])
    assert all(previous[1] == band[0] for previous, band in zip(bands, bands[1:]))


def test_a_memory_still_learning_is_taken_out_by_its_effect():
    told = run(12, learning=True, settle=0, window=12).estimate()
    low, high = told.nonrepeating_rms_interval
    assert np.all(low <= NOISE_RMS) and np.all(NOISE_RMS <= high)
    # not told: the memory's change reads as noise
    untold = run(12, learning=True, settle=0, window=12, tell_effect=False).estimate()
    assert np.all(untold.nonrepeating_rms > 1.5 * NOISE_RMS)


def test_a_trial_whose_error_still_falls_is_not_at_the_floor():
    """While the error still falls the newest differences point the same way: the trial is not
    at the floor (more trials will still help), whatever the window's mean says."""
    estimator = run(4, learning=True, settle=0, window=6, tell_effect=False)
    estimate = estimator.estimate()
    newest = np.sqrt(np.mean(np.square(estimator.state()["adjusted_errors"][-1]), axis=0))
    assert not np.any(estimate.settled) and not np.any(estimate.at_floor(newest))
    settled = run(12, seed=2).estimate()   # at the floor: settled, the band below the floor
    assert np.all(settled.settled) and np.all(settled.below_floor_rms < settled.floor_rms)


def test_the_interval_shrinks_with_trials():
    widths = []
    for trials in (3, 6, 12, 24):
        estimate = run(trials, seed=5, settle=0, window=trials).estimate()
        low, high = estimate.nonrepeating_rms_interval
        widths.append((high - low) / estimate.nonrepeating_rms)
    widths = np.array(widths)
    assert np.all(np.diff(widths, axis=0) < 0), widths
    assert np.all(widths[-1] < 0.5 * widths[0])


def test_at_floor_and_the_spread_of_one_trial():
    estimate = run(12, seed=2).estimate()
    rng = np.random.default_rng(42)
    at = [estimate.at_floor(np.sqrt(np.mean(np.square(REPEATING + noise(rng)), axis=0)))
          for _ in range(40)]
    assert np.mean(at) > 0.8                           # one-sided 95 % per joint
    assert not np.any(estimate.at_floor(1.5 * REPEATING_RMS))
    # the spread a trial's mean square has: as measured over many fresh trials
    mean_squares = [np.mean(np.square(REPEATING + noise(rng)), axis=0) for _ in range(200)]
    assert np.allclose(estimate.trial_mean_square_std, np.std(mean_squares, axis=0), rtol=0.3)
    assert 0.0 < estimate.error_norm_spread() < 0.1 * np.sqrt(np.mean(REPEATING_RMS ** 2))
    as_dict = estimate.to_dict()
    assert as_dict["trials_used"] == 10 and len(as_dict["floor_rms"]) == 2
    low, _ = estimate.nonrepeating_rms_interval
    assert as_dict["nonrepeating_rms_interval"][0] == low.tolist()


def test_state_round_trips_through_arrays():
    original = run(8, seed=3)
    buffer = io.BytesIO()
    np.savez(buffer, **original.state())
    buffer.seek(0)
    restored = FloorEstimator(JOINTS, SAMPLE_PERIOD, settle_trials=2, window=10)
    restored.load_state(dict(np.load(buffer)))
    assert restored.trials_seen == original.trials_seen
    a, b = original.estimate(), restored.estimate()
    assert a.to_dict() == b.to_dict()
    rng = np.random.default_rng(9)
    for _ in range(5):  # and both go on alike
        error = REPEATING + noise(rng)
        original.add_trial(error)
        restored.add_trial(error)
    assert original.estimate().to_dict() == restored.estimate().to_dict()
    # an empty estimator's state too
    empty = FloorEstimator(JOINTS, SAMPLE_PERIOD)
    other = FloorEstimator(JOINTS, SAMPLE_PERIOD)
    other.load_state(empty.state())
    assert other.estimate() is None and other.trials_seen == 0
    # a smaller window keeps the latest trials
    narrow = FloorEstimator(JOINTS, SAMPLE_PERIOD, settle_trials=2, window=4)
    narrow.load_state(original.state())
    assert narrow.estimate().trials_used == 4


@pytest.mark.parametrize("error, problem", [
    (np.full((N_SAMPLES, 2), np.nan), "not finite"),
    (np.zeros((N_SAMPLES, 3)), "shape"),
    (np.zeros(N_SAMPLES), "shape"),
    ("abc", "numbers"),
])
def test_bad_errors_are_refused(error, problem):
    estimator = FloorEstimator(JOINTS, SAMPLE_PERIOD, settle_trials=0)
    with pytest.raises(ILCInputError, match=problem):
        estimator.add_trial(error)
    assert estimator.trials_seen == 0


def test_other_bad_input_is_refused():
    estimator = FloorEstimator(JOINTS, SAMPLE_PERIOD, settle_trials=0)
    estimator.add_trial(np.zeros((N_SAMPLES, 2)))
    with pytest.raises(ILCInputError, match="samples"):
        estimator.add_trial(np.zeros((N_SAMPLES - 1, 2)))
    with pytest.raises(ILCInputError, match="memory_change_effect"):
        estimator.add_trial(np.zeros((N_SAMPLES, 2)), np.zeros((N_SAMPLES, 1)))
    with pytest.raises(ILCInputError, match="too short"):
        FloorEstimator(JOINTS, SAMPLE_PERIOD, settle_trials=0).add_trial(np.zeros((4, 2)))
    with pytest.raises(ILCInputError, match="joints"):
        FloorEstimator(("a", "b"), SAMPLE_PERIOD).load_state(estimator.state())
    with pytest.raises(ILCInputError, match="sample period"):
        FloorEstimator(JOINTS, 0.001).load_state(estimator.state())
    with pytest.raises(ILCInputError, match="lacks"):
        FloorEstimator(JOINTS, SAMPLE_PERIOD).load_state({})
    broken = dict(estimator.state(), pair_mean_square=np.zeros((3, 2)))
    with pytest.raises(ILCInputError, match="inconsistent"):
        FloorEstimator(JOINTS, SAMPLE_PERIOD).load_state(broken)
    with pytest.raises(ILCInputError, match="window"):
        FloorEstimator(JOINTS, SAMPLE_PERIOD, window=1)
    with pytest.raises(ILCInputError, match="settle_trials"):
        FloorEstimator(JOINTS, SAMPLE_PERIOD, settle_trials=-1)
    with pytest.raises(ILCInputError, match="band"):
        FloorEstimator(JOINTS, SAMPLE_PERIOD, bands_hz=[(5.0, 1.0)])
    with pytest.raises(ILCInputError, match="joint"):
        run(5).estimate().at_floor([1.0, 2.0, 3.0])
