"""The learner's measured noise floor (ilc_core.learning.floor_tracking): in every report, in the
store (a restarted learner keeps it), in `ilc learn --json`; a rollback measures it afresh."""

import json

import numpy as np
import pytest

from ilc_core import cli
from ilc_core.learning import Action, LearningSession, MemoryStore
from ilc_core.learning.admission import identity_of
from ilc_core.scenario import load_scenario
from ilc_core.scenario.learning_run import run_learning
from learning_cases import PARAMS, SHORT, simulated

NOISY_1989 = PARAMS / "deluca_paesano_ulivi_1989_noisy.yaml"
SETS = [*SHORT, "reference.move_time=1.0", "reference.duration=1.2"]


def noisy():
    return load_scenario([NOISY_1989], SETS)


def play(session, scenario, trials):
    reports = []
    for k in trials:
        served = session.memory_for(k)
        reports.append(session.learn_trial(simulated(scenario, served.memory, k), served.memory))
    return reports


def test_reports_carry_the_floor_and_a_restarted_learner_keeps_it(tmp_path):
    scenario = noisy()
    session = LearningSession(scenario, tmp_path)
    reports = play(session, scenario, range(1, 13))
    assert [report.floor is None for report in reports] == [True] * 4 + [False] * 8
    assert all(report.at_floor == () for report in reports[:4])
    # trial 5 of this 1.2 s motion is still far below the mean of the window: not at the floor
    assert reports[4].at_floor == (False, False)
    last = reports[-1]
    assert last.floor.trials_used == 9 and len(last.at_floor) == 2
    assert np.all(np.asarray(last.floor.nonrepeating_rms_low) <= last.floor.nonrepeating_rms)
    assert np.allclose(np.square(last.floor.floor_rms),
                       np.square(last.floor.repeating_rms)
                       + np.square(last.floor.nonrepeating_rms))
    # the store's report and state: as the session has them
    store = MemoryStore(tmp_path, identity_of(scenario), create=False)
    assert store.report(12).floor == last.floor and store.report(12).at_floor == last.at_floor
    assert store.state.floor_state == "after_0012.npz"
    # only the state in force is kept: each is megabytes on a long trial, and no history
    assert [path.name for path in (tmp_path / "floor_state").iterdir()] == ["after_0012.npz"]
    # a learner started again goes on with the same estimate, as if it had never stopped
    again = LearningSession(noisy(), tmp_path)
    assert again.floor.record == last.floor
    on = play(session, scenario, [13])[0]
    restarted = LearningSession(noisy(), tmp_path / "other")
    play(restarted, scenario, range(1, 13))
    restarted = LearningSession(noisy(), tmp_path / "other")
    assert play(restarted, scenario, [13])[0].floor == on.floor


def test_a_dry_run_and_a_rejected_trial_leave_the_estimate(tmp_path):
    scenario = noisy()
    session = LearningSession(scenario, tmp_path)
    play(session, scenario, range(1, 11))
    before = session.floor.record
    assert before is not None
    served = session.memory_for(11)
    dry = session.learn_trial(simulated(scenario, served.memory, 11), served.memory,
                              dry_run=True)
    assert dry.floor is not None and dry.floor != before
    assert session.floor.record == before
    wrong = simulated(scenario, served.memory, 11)
    rejected = session.learn_trial(
        type(wrong)(**{**wrong.__dict__, "sample_period": 0.001}), served.memory)
    assert rejected.action is Action.REJECTED and rejected.floor is None
    assert session.floor.record == before


def test_a_rollback_measures_the_floor_afresh(tmp_path):
    scenario = noisy()
    session = LearningSession(scenario, tmp_path)
    play(session, scenario, range(1, 11))
    assert session.floor.record is not None
    session.rollback(2)
    assert session.floor.record is None and session.floor.estimator.trials_seen == 0
    assert MemoryStore(tmp_path, identity_of(scenario), create=False).floor_state() is not None
    assert LearningSession(noisy(), tmp_path).floor.record is None


@pytest.fixture(scope="module")
def noisy_bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("noisy_bags")
    run_learning(noisy(), 12, record=root, predict=False)
    return root


def test_ilc_learn_json_carries_the_estimate(noisy_bags, tmp_path, capsys):
    sets = [item for text in SETS for item in ("--set", text)]
    status = cli.main(["learn", str(noisy_bags), "--params", str(NOISY_1989), *sets,
                       "--store", str(tmp_path / "store"), "--json"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    result = json.loads(captured.out)
    trials = result["trials"]
    assert [trial["floor"] is None for trial in trials] == [True] * 4 + [False] * 8
    floor = trials[-1]["floor"]
    assert floor["trials_used"] >= 3 and set(floor["floor_rms"]) == {"joint2", "joint3"}
    for joint in ("joint2", "joint3"):
        low, high = floor["nonrepeating_rms_interval"][joint]
        assert 0.0 < low <= floor["nonrepeating_rms"][joint] <= high
        assert len(floor["nonrepeating_band_rms"][joint]) == len(floor["bands_hz"])
    assert set(trials[-1]["at_floor"]) == {"joint2", "joint3"}
    assert result["floor"] == floor
    assert "floor: joint2" in captured.err   # the text lines say it too


def test_the_plot_of_the_reports_draws_the_estimated_floor(tmp_path):
    from ilc_core.learning.plots import plot_reports
    scenario = noisy()
    reports = play(LearningSession(scenario, tmp_path / "store"), scenario, range(1, 13))
    written = plot_reports(reports, scenario.plant.joint_names, tmp_path / "trials.png")
    assert written.is_file() and written.stat().st_size > 0
    # each joint's estimated floor, from the first trial that has one
    drawn = _floor_lines(reports, scenario.plant.joint_names)
    assert sorted(drawn) == sorted(scenario.plant.joint_names)
    for index, joint in enumerate(scenario.plant.joint_names):
        trials, values = drawn[joint]
        estimated = [report for report in reports if report.floor is not None]
        assert trials == [report.trial_index for report in estimated] and len(trials) >= 3
        assert values == [report.floor.floor_rms[index] for report in estimated]


def _floor_lines(reports, joints):
    """The floor lines plot_reports draws on the RMS axes, read back before the figure is saved."""
    from unittest import mock

    from ilc_core.learning import plots
    captured = {}

    def keep(figure, path):
        for line in figure.axes[0].get_lines():
            label = line.get_label()
            if label.endswith(" floor (estimated)"):
                captured[label.split(" ")[0]] = ([int(x) for x in line.get_xdata()],
                                                 [float(y) for y in line.get_ydata()])
        return path
    with mock.patch.object(plots, "_save", keep):
        plots.plot_reports(reports, joints, "unused.png")
    return captured
