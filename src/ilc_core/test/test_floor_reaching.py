"""Reaching the noise floor (floor.strategy, ilc_core.laws.floor_reaching): fixed_gain is the law
as configured; decreasing_gain, average and stop_at_floor bring the last trials nearer the floor
of the non-repeating part alone than the fixed gain, each as its schedule says; the wrapper is
certified as the law it wraps, keeps its schedule through a state round trip and a learner's
store, and `ilc simulate` takes the key.

Fast tests use a plant whose repeating error is fully learnable and whose floor is known exactly:
e_k = r - v_k + n_k (white n_k), learned by u+ = u + 0.8 e (a = 0.2): the fixed gain keeps the
memory's noise variance 0.8^2 / (1 - 0.2^2) = 2/3 of the noise's, so it sits sqrt(5/3) = 1.29x
above the floor RMS(n_k). The slow tests run the noisy 1989 arm for 40 trials."""

import dataclasses
import pathlib

import numpy as np
import pytest

from learning_cases import PARAMS, short_1989
from ilc_core import laws
from ilc_core.cli import main
from ilc_core.laws.floor_reaching import (FloorReaching, FloorSettings, FloorStrategy,
                                          floor_reaching, unwrapped)
from ilc_core.learning import Action, GuardSettings, LearningSession
from ilc_core.scenario import load_scenario
from ilc_core.scenario.analysis import analyze
from ilc_core.scenario.learning_run import run_learning
from ilc_core.simulation import simulate_trial
from ilc_core.trial import Memory, TrialData
from ilc_formats.parameter_files import ParameterError

NOISY_1989 = PARAMS / "deluca_paesano_ulivi_1989_noisy.yaml"
# the noisy arm without quantisation: the engine's linear (fast) path, the same noise otherwise
UNQUANTISED = ["noise.position_resolution=0.0", "noise.velocity_resolution=0.0"]


# ------------------------------------------------------------------ a plant with a known floor
JOINTS = ("joint_a", "joint_b")
PERIOD, N_SAMPLES, SIGMA, GAIN = 0.01, 2000, 1.0, 0.8
TIME = np.arange(N_SAMPLES) * PERIOD
REPEATING = 10.0 * np.column_stack([np.sin(2 * np.pi * 0.3 * TIME),
                                    np.cos(2 * np.pi * 0.7 * TIME)])


def noise_of(trial_index: int) -> np.ndarray:
    return SIGMA * np.random.default_rng([7, trial_index]).standard_normal((N_SAMPLES, 2))


def synthetic_trial(memory: Memory, trial_index: int, repeating=REPEATING) -> TrialData:
    error = repeating - memory.values + noise_of(trial_index)
    reference = np.zeros((N_SAMPLES, 2))
    return TrialData(JOINTS, PERIOD, reference, reference - error, memory.values.copy(),
                     trial_index=trial_index)


def synthetic_law(strategy: str = "fixed_gain", **settings):
    inner = laws.FilterPairLaw.kavli(GAIN, 1.0, injection="effort")
    return floor_reaching(inner, FloorSettings(FloorStrategy(strategy), **settings))


@dataclasses.dataclass
class SyntheticRun:
    rms: np.ndarray          # (trials, joints)
    floor: np.ndarray        # (trials, joints): RMS of the trial's own noise, the floor
    memories: list           # the memory each trial played
    diagnostics: list

    def ratio(self, trials: slice) -> np.ndarray:
        return self.rms[trials].mean(axis=0) / self.floor[trials].mean(axis=0)


def run_synthetic(law, trials: int, first: int = 1, memory=None, change_at=None) -> SyntheticRun:
    memory = memory or Memory.zeros(JOINTS, PERIOD, N_SAMPLES, trial_index=first)
    rms, floor, memories, diagnostics = [], [], [], []
    for k in range(first, first + trials):
        repeating = REPEATING if change_at is None or k < change_at else 1.5 * REPEATING
        trial = synthetic_trial(memory, k, repeating)
        rms.append(np.sqrt(np.mean(trial.error ** 2, axis=0)))
        floor.append(np.sqrt(np.mean(noise_of(k) ** 2, axis=0)))
        memories.append(memory)
        result = law.update(trial, memory)
        diagnostics.append(result.diagnostics)
        memory = result.memory
    return SyntheticRun(np.array(rms), np.array(floor), memories + [memory], diagnostics)


def actions(run: SyntheticRun) -> str:
    return "".join(entry["floor_action"][0] for entry in run.diagnostics)


# ------------------------------------------------------------------ parameters
def test_fixed_gain_is_the_law_as_configured_bit_for_bit():
    plain, fixed = short_1989(), short_1989("floor.strategy=fixed_gain")
    assert type(fixed.law) is type(plain.law) is laws.FilterPairLaw
    np.testing.assert_array_equal(run_learning(fixed, 3).final_memory.values,
                                  run_learning(plain, 3).final_memory.values)
    wrapped = short_1989("floor.strategy=average", "floor.average_trials=3",
                         "floor.gain_decay_trials=2")
    assert isinstance(wrapped.law, FloorReaching) and isinstance(wrapped.law, laws.StatefulLaw)
    assert wrapped.law.settings.average_trials == 3
    assert wrapped.law.name == plain.law.name and wrapped.law.injection == plain.law.injection
    assert unwrapped(wrapped.law) is wrapped.law.inner


@pytest.mark.parametrize("override, words", [
    ("floor.strategy=faster", "floor.strategy"),
    ("floor.average_trials=1", "floor.average_trials"),
    ("floor.gain_decay_trials=0.0", "floor.gain_decay_trials"),
    ("floor.resume_trials=2.5", "floor.resume_trials"),
    ("floor.stratgy=average", "floor.stratgy"),
])
def test_floor_keys_are_checked_and_named(override, words):
    with pytest.raises(ParameterError, match=words):
        short_1989(override)


def test_the_wrapper_is_certified_as_the_law_it_wraps():
    plain = analyze(short_1989(), lifted=False).to_dict()
    wrapped = analyze(short_1989("floor.strategy=decreasing_gain"), lifted=False).to_dict()
    assert wrapped["verdict"] == plain["verdict"]
    assert [entry["max_contraction"] for entry in wrapped["joints"]] == [
        entry["max_contraction"] for entry in plain["joints"]]


def test_without_noise_the_floor_is_never_reached_and_the_law_is_unchanged():
    """Noise-free, the proposed changes decay geometrically (each the last one scaled): never
    'at the floor', so every strategy learns exactly as the fixed gain."""
    plain = run_learning(short_1989(), 8).final_memory.values
    for strategy in ("decreasing_gain", "average", "stop_at_floor"):
        scenario = short_1989(f"floor.strategy={strategy}", "floor.settle_trials=1")
        np.testing.assert_array_equal(run_learning(scenario, 8).final_memory.values, plain)


# ------------------------------------------------------------------ strategies, known floor
@pytest.fixture(scope="module")
def synthetic_runs():
    return {strategy: run_synthetic(synthetic_law(strategy), 60)
            for strategy in ("fixed_gain", "decreasing_gain", "average", "stop_at_floor")}


def test_each_strategy_on_a_plant_with_a_known_floor(synthetic_runs):
    last = slice(40, 60)
    ratios = {strategy: run.ratio(last) for strategy, run in synthetic_runs.items()}
    print("\nstrategy         RMS / floor (trials 41-60), per joint")
    for strategy, ratio in ratios.items():
        print(f"{strategy:16s} {ratio.round(3).tolist()}")
    expected_fixed = np.sqrt(1.0 + GAIN ** 2 / (1.0 - (1.0 - GAIN) ** 2))
    np.testing.assert_allclose(ratios["fixed_gain"], expected_fixed, rtol=0.05)
    assert np.all(ratios["decreasing_gain"] < 1.06)
    # averaging 4 trials: the memory's noise variance falls by 4, sqrt(1 + 2/3 / 4) = 1.08
    assert np.all(ratios["average"] < 1.13)
    # stopping freezes one draw of the memory's fluctuation: no better on average, no creep
    assert np.all(ratios["stop_at_floor"] < ratios["fixed_gain"] * 1.12)


def test_decreasing_gain_scales_the_change_by_its_schedule(synthetic_runs):
    run = synthetic_runs["decreasing_gain"]
    reached = actions(run).index("s")
    assert 2 <= reached <= 12 and set(actions(run)[reached:]) <= {"s"}
    law = synthetic_law("decreasing_gain")
    for j, k in enumerate(range(reached, 60), start=1):
        entry = run.diagnostics[k]
        assert entry["floor_gain"] == pytest.approx(1.0 / (1.0 + j / 5.0))   # the default
        played, learned = run.memories[k], run.memories[k + 1]
        trial = synthetic_trial(played, k + 1)
        proposal, _ = law.inner._next_values(trial, played)
        np.testing.assert_allclose(learned.values - played.values,
                                   entry["floor_gain"] * (proposal - played.values), atol=1e-12)


def test_average_learns_once_from_the_mean_of_trials_at_one_memory(synthetic_runs):
    run = synthetic_runs["average"]
    pattern = actions(run)
    reached = min(pattern.index("h"), pattern.index("a"))
    assert pattern[reached:reached + 8] in ("hhhahhha", "hhahhhah", "hahhhahh", "ahhhahhh")
    averaged = [k for k, entry in enumerate(run.diagnostics)
                if entry["floor_action"] == "averaged"]
    for k in averaged:
        played = run.memories[k]
        for j in range(k - 3, k):  # the three trials before played this very memory
            np.testing.assert_array_equal(run.memories[j].values, played.values)
        mean_error = np.mean([synthetic_trial(played, j + 1).error for j in range(k - 3, k + 1)],
                             axis=0)
        np.testing.assert_allclose(run.memories[k + 1].values,
                                   played.values + GAIN * mean_error, atol=1e-12)


def test_stop_at_floor_holds_and_resumes_when_the_error_rises():
    law = synthetic_law("stop_at_floor")
    run = run_synthetic(law, 45, change_at=30)
    pattern = actions(run)
    reached = pattern.index("h")
    assert reached <= 12
    held = [k for k in range(reached, 29)]
    assert set(pattern[reached:29]) == {"h"}
    for k in held:
        np.testing.assert_array_equal(run.memories[k + 1].values, run.memories[reached].values)
    # the repeating error changes at trial 30: the third trial above the floor (32) is learned
    # from, and the law learns until it is at the floor again, where it holds once more
    assert pattern[29:31] == "hh" and pattern[31:33] == "ll" and pattern[-5:] == "hhhhh"
    assert np.all(run.rms[29] > 3.0 * run.floor[29])
    assert np.all(run.ratio(slice(40, 45)) < 1.5)


def test_decreasing_gain_restarts_its_schedule_when_the_error_rises():
    run = run_synthetic(synthetic_law("decreasing_gain"), 45, change_at=30)
    gains = [entry["floor_gain"] for entry in run.diagnostics]
    assert gains[28] < 0.25 and gains[30] < gains[28]   # trials 30, 31: above it, still scaled
    assert gains[31] == 1.0 and run.diagnostics[31]["floor_action"] == "learned"   # trial 32
    assert np.all(run.ratio(slice(40, 45)) < 1.5)


# ------------------------------------------------------------------ state
def _saved(law):
    """The state as a store writes and reads it back (numpy .npz, no pickles)."""
    import io
    buffer = io.BytesIO()
    np.savez(buffer, **law.state())
    buffer.seek(0)
    with np.load(buffer, allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


@pytest.mark.parametrize("strategy", ["decreasing_gain", "average", "stop_at_floor"])
def test_the_schedule_survives_a_state_round_trip(strategy):
    law = synthetic_law(strategy, average_trials=3)
    before = run_synthetic(law, 22)
    straight = run_synthetic(law, 8, first=23, memory=before.memories[-1])
    resumed_law = synthetic_law(strategy, average_trials=3)
    run_synthetic(resumed_law, 22)
    state = _saved(resumed_law)
    fresh = synthetic_law(strategy, average_trials=3)
    fresh.load_state(state)
    resumed = run_synthetic(fresh, 8, first=23, memory=before.memories[-1])
    assert actions(resumed) == actions(straight)
    for a, b in zip(resumed.memories, straight.memories):
        np.testing.assert_array_equal(a.values, b.values)


def test_another_strategys_state_keeps_the_estimate_and_restarts_the_schedule():
    law = synthetic_law("average")
    run_synthetic(law, 20)
    other = synthetic_law("decreasing_gain")
    other.load_state(_saved(law))
    assert other.progress.estimator.trials_seen == 20 and not other.progress.reached
    other.reset()
    assert other.progress.estimator is None


# ------------------------------------------------------------------ the learner
def _learn_in_session(session, scenario, first, last):
    for k in range(first, last + 1):
        served = session.memory_for(k)
        plant = scenario.plant
        trial = simulate_trial(plant.loop, plant.reference, served.memory,
                               seed=scenario.seed + k, trial_index=k)
        report = session.learn_trial(trial, served.memory)
        assert report.action is Action.UPDATED, report.reason


@pytest.mark.slow
def test_a_learner_with_the_wrapped_law_resumes_from_its_store_as_the_engine_learns(tmp_path):
    """The learner's session with the averaging law, stopped and restarted from its store in the
    middle of an average: the memories are ilc simulate's, bit for bit."""
    overrides = [*UNQUANTISED, "floor.strategy=average", "floor.average_trials=3",
                 "floor.confirm_trials=1"]   # at the floor within the 18 trials
    engine_scenario = load_scenario([NOISY_1989], overrides)
    actions_of_engine = []
    update = engine_scenario.law.update

    def recording_update(trial, memory, **options):
        result = update(trial, memory, **options)
        actions_of_engine.append(result.diagnostics["floor_action"])
        return result
    engine_scenario.law.update = recording_update
    engine = run_learning(engine_scenario, 18)
    assert "averaged" in actions_of_engine, actions_of_engine
    stop = actions_of_engine.index("held") + 1   # the running sums hold this one trial
    scenario = load_scenario([NOISY_1989], overrides)
    # the guard kept out of it (its noise allowance is the guard's test): no rollback here
    guard = GuardSettings(growth_tolerance=100.0)
    _learn_in_session(LearningSession(scenario, tmp_path / "store", guard), scenario, 1, stop)
    restarted = load_scenario([NOISY_1989], overrides)   # a new process would do this
    session = LearningSession(restarted, tmp_path / "store", guard)
    progress = restarted.law.progress
    assert progress.reached and progress.average_count == 1
    assert session.store.law_state()["floor.strategy"] == np.array("average")
    _learn_in_session(session, restarted, stop + 1, 18)
    np.testing.assert_array_equal(session.memory_for(19).memory.values,
                                  engine.final_memory.values)
    reports = session.store.reports()
    assert [report.rms() for report in reports] == [summary.rms for summary in engine.summaries]


# ------------------------------------------------------------------ the noisy 1989 arm, 40 trials
LAST_TRIALS = range(31, 41)
STRATEGIES = ("fixed_gain", "decreasing_gain", "average", "stop_at_floor")
_NOISY_RUNS = {}


def rms_of(error):
    return np.sqrt(np.mean(np.square(error), axis=0))


@pytest.fixture(scope="module")
def noisy_1989_floor():
    """The floor of the non-repeating part alone on trials 31-40: the error of each of those
    trials (its own noise realisation) played at the converged mean memory, the noise-free law's
    fixed point after 100 trials; per joint the mean of their RMS."""
    parts = ("position_std", "velocity_std", "disturbance_std", "start_std")
    silent = [f"noise.{name}=[0.0]" for name in parts]
    converged = run_learning(load_scenario([NOISY_1989], [*silent, *UNQUANTISED]), 100)
    scenario = load_scenario([NOISY_1989])
    plant = scenario.plant
    errors = {k: simulate_trial(plant.loop, plant.reference, converged.final_memory,
                                trial_index=k).error for k in LAST_TRIALS}
    return {"errors": errors, "rms": np.mean([rms_of(e) for e in errors.values()], axis=0),
            "residual": np.array(list(converged.summaries[-1].rms.values()))}


def noisy_run(strategy):
    """40 trials of the noisy 1989 arm with ``strategy`` (cached: the fixed gain is every test's
    reference); the error of each trial."""
    if strategy not in _NOISY_RUNS:
        scenario = load_scenario([NOISY_1989], [f"floor.strategy={strategy}"])
        assert scenario.trials == 40
        _NOISY_RUNS[strategy] = run_learning(scenario).errors
    return _NOISY_RUNS[strategy]


def last_trials_rms(errors):
    return np.mean([rms_of(errors[k - 1]) for k in LAST_TRIALS], axis=0)


@pytest.mark.slow
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_on_the_noisy_1989_arm_each_strategy_against_the_floor(strategy, noisy_1989_floor):
    """Trials 31-40 of 40, alpha = 0.25 and the paper's beta: each strategy's RMS against the floor
    of the non-repeating part alone and against the fixed gain; every trial shares its noise
    realisation with the same trial of the other strategies and of the floor (noise.seed, k)."""
    floor = noisy_1989_floor["rms"]
    fixed, errors = noisy_run("fixed_gain"), noisy_run(strategy)
    ratio, fixed_ratio = last_trials_rms(errors) / floor, last_trials_rms(fixed) / floor
    # beyond noise: twice the standard error of the mean difference from the fixed gain over
    # the ten trials, each trial's difference relative to its own floor trial
    differences = np.array([(rms_of(errors[k - 1]) - rms_of(fixed[k - 1]))
                            / rms_of(noisy_1989_floor["errors"][k]) for k in LAST_TRIALS])
    allowance = 2.0 * differences.std(axis=0, ddof=1) / np.sqrt(len(LAST_TRIALS))
    print(f"\n{strategy:16s} RMS trials 31-40 {last_trials_rms(errors).round(6).tolist()} "
          f"rad, / floor {ratio.round(3).tolist()} (fixed gain {fixed_ratio.round(3).tolist()}; "
          f"floor {floor.round(6).tolist()} rad, noise-free residual "
          f"{noisy_1989_floor['residual'].round(6).tolist()} rad)")
    assert np.all(fixed_ratio > 1.03)   # the fixed gain sits above the floor
    assert np.all(differences.mean(axis=0) <= allowance), (strategy, differences.mean(axis=0))
    if strategy == "decreasing_gain":
        assert np.all(ratio <= 1.25)
        assert np.all(ratio < fixed_ratio)


# ------------------------------------------------------------------ ilc simulate
@pytest.mark.slow
def test_ilc_simulate_takes_the_floor_strategy(capsys, tmp_path):
    status = main(["simulate", str(NOISY_1989), "--set", "floor.strategy=decreasing_gain",
                   "--trials", "2"])
    out = capsys.readouterr().out
    assert status == 0 and "de_luca_paesano_ulivi" in out
    assert "    2  " in out
    assert pathlib.Path(NOISY_1989).is_file()


def test_the_guard_narrows_a_wrapped_law_inside_its_wrapper():
    """The guard's narrowing (learning/bandwidth.py) reaches through the wrapper: the narrowed
    law is the same strategy around the narrowed filter pair, sharing the wrapper's schedule."""
    from ilc_core import filters
    from ilc_core.learning import bandwidth
    scenario = load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"],
                             ["floor.strategy=decreasing_gain"])
    wrapped = scenario.law
    assert isinstance(wrapped, FloorReaching) and bandwidth.is_narrowable(wrapped)
    joints, period = scenario.plant.joint_names, scenario.plant.sample_period
    assert bandwidth.law_bandwidth_hz(wrapped, period, joints) == \
        bandwidth.law_bandwidth_hz(wrapped.inner, period, joints)
    narrow = bandwidth.narrowed(wrapped, 5.0)
    assert isinstance(narrow, FloorReaching) and narrow.progress is wrapped.progress
    assert narrow.settings == wrapped.settings
    plain = bandwidth.narrowed(wrapped.inner, 5.0)
    for joint in joints:
        terms, expected = narrow.contraction_terms(joint), plain.contraction_terms(joint)
        freqs = np.array([1.0, 5.0, 50.0])
        for name in ("memory_filter", "learning_filter"):
            np.testing.assert_allclose(
                filters.as_filter(getattr(terms, name)).frequency_response(freqs, period),
                filters.as_filter(getattr(expected, name)).frequency_response(freqs, period))
