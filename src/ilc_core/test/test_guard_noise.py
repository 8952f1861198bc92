"""The divergence guard on a noisy arm: a rise within the measured noise is no growth, a real
divergence in the same noise still is (guard.growth_spreads, ilc_core.learning.guard).

The trials are the noisy 1989 scenario's (params/deluca_paesano_ulivi_1989_noisy.yaml: sensor
noise and 16/11-bit quantisation, a 0.1-1 Hz disturbance torque and a start-pose error that
differ in every trial) on a 1.2 s quintic, which the paper's law (alpha 0.25, beta) learns
monotonically without noise; with the noise the error norm then swings between about 0.003 and
0.0075 rad from trial to trial at the same memory."""

import pytest

from ilc_core.learning import Action, GuardSettings, LearningSession
from ilc_core.learning.floor_tracking import FloorRecord
from ilc_core.learning.store import BestMemory
from ilc_core.scenario import load_scenario
from ilc_formats.parameter_files import ParameterError, Parameters
from learning_cases import PARAMS, SHORT, simulated

NOISY_1989 = PARAMS / "deluca_paesano_ulivi_1989_noisy.yaml"
SLOW = [*SHORT, "reference.move_time=1.0", "reference.duration=1.2"]
TIGHT = 1.02   # a growth_tolerance well inside the noise: 2 % above the best


def noisy_scenario(*overrides):
    return load_scenario([NOISY_1989], [*SLOW, *overrides])


def learn(directory, guard, trials, retune_at=None, retune_overrides=()):
    """Every trial's report: trial k simulated with the memory the session serves for it."""
    scenario = noisy_scenario()
    session = LearningSession(scenario, directory, guard)
    reports = []
    for k in range(1, trials + 1):
        if k == retune_at:
            session.retune(noisy_scenario(*retune_overrides))
        served = session.memory_for(k)
        reports.append(session.learn_trial(simulated(scenario, served.memory, k), served.memory))
    return reports


def rollbacks(reports):
    return [report.trial_index for report in reports if report.action is Action.ROLLED_BACK]


@pytest.mark.slow
def test_no_rollback_on_noise_where_the_ratio_alone_rolls_back(tmp_path):
    trials = 30
    spread_rule = learn(tmp_path / "spreads", GuardSettings(growth_tolerance=TIGHT), trials)
    assert rollbacks(spread_rule) == []
    assert all(report.action is Action.UPDATED for report in spread_rule)
    # the rises the ratio alone calls growth are there: trials above 1.02 x the best so far
    best, rises = float("inf"), 0
    for report in spread_rule:
        rises += report.error_norm > TIGHT * best
        best = min(best, report.error_norm)
    assert rises >= 8
    # the estimate is there from the 5th trial on, and most trials are at the floor
    assert all(report.floor is None for report in spread_rule[:4])
    assert all(report.floor is not None for report in spread_rule[4:])
    last = spread_rule[-10:]
    assert sum(all(report.at_floor) for report in last) >= 7
    spread = last[-1].floor.error_norm_spread
    assert 2e-4 < spread < 5e-3
    assert last[-1].floor.floor_norm == pytest.approx(
        sum(report.error_norm for report in last) / len(last), rel=0.35)
    # the same noise, the ratio alone (growth_spreads 0): rolls back again and again
    ratio_only_guard = GuardSettings(growth_tolerance=TIGHT, growth_spreads=0.0)
    ratio_only = learn(tmp_path / "ratio", ratio_only_guard, trials)
    assert len(rollbacks(ratio_only)) >= 10
    assert "spread" not in ratio_only[rollbacks(ratio_only)[0] - 1].reason


@pytest.mark.slow
def test_a_real_divergence_in_the_same_noise_is_rolled_back(tmp_path):
    # alpha 4: the certificate says may diverge (contraction 3 at 0 Hz); learned all the same
    guard = GuardSettings(growth_tolerance=TIGHT, allow_may_diverge=True)
    reports = learn(tmp_path, guard, 22, retune_at=16, retune_overrides=["law.alpha.value=4"])
    assert rollbacks(reports[:15]) == []
    assert reports[14].floor is not None   # the guard judges with a measured spread
    rolled = rollbacks(reports)
    assert rolled and 16 <= rolled[0] <= 18, [(r.trial_index, r.error_norm) for r in reports]
    reason = reports[rolled[0] - 1].reason
    assert "measured non-repeating spread" in reason
    assert reports[rolled[0] - 2].certificate.verdict == "may_diverge"


def floor_record(spread, floor_norm):
    return FloorRecord(trials_used=10, floor_rms=(floor_norm, floor_norm),
                       repeating_rms=(0.0, 0.0), nonrepeating_rms=(floor_norm, floor_norm),
                       nonrepeating_rms_low=(0.0, 0.0), nonrepeating_rms_high=(1.0, 1.0),
                       at_floor_rms=(1.0, 1.0), bands_hz=((0.0, 1.0),),
                       nonrepeating_band_rms=((floor_norm, floor_norm),),
                       error_norm_spread=spread)


def test_the_rule():
    guard = GuardSettings(growth_tolerance=1.1, growth_spreads=3.0)
    best = BestMemory(4, 4, 1.0, floor_norm=1.2, spread=0.1)
    assert guard.growth(1.05, best, None) == (False, "")       # within the ratio
    assert guard.growth(1.45, best, None)[0] is False          # within 1.2 + 3 x 0.1
    grows, why = guard.growth(1.55, best, None)
    assert grows and "3 x the measured non-repeating spread 0.1" in why
    # the spread as measured when the best trial was learned, not the estimate now
    assert guard.growth(1.55, best, floor_record(1.0, 1.0))[0] is True
    # a best from before the first estimate: the estimate before the trial
    early = BestMemory(2, 2, 1.0)
    assert guard.growth(1.25, early, floor_record(0.1, 1.0))[0] is False
    assert guard.growth(1.35, early, floor_record(0.1, 1.0))[0] is True
    assert guard.growth(1.15, early, None)[0] is True           # no estimate: the ratio alone
    off = GuardSettings(growth_tolerance=1.1, growth_spreads=0.0)
    assert off.growth(1.15, best, floor_record(0.1, 1.0))[0] is True
    assert guard.growth(5.0, None, None) == (False, "")          # no best yet


def test_growth_spreads_is_a_parameter():
    def settings(value):
        return GuardSettings.from_parameters(Parameters({"guard.growth_spreads": value}, "test"))
    assert settings(4.5).growth_spreads == 4.5
    assert GuardSettings.from_parameters(Parameters({}, "test")).growth_spreads == 3.0
    with pytest.raises(ParameterError, match="growth_spreads"):
        settings(-1.0)
