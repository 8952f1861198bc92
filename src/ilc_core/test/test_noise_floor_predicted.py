"""The predicted floor of the alpha/beta and L/B laws on a noisy loop (noise_floor.predicted):
it agrees with the error the law really settles at, `ilc simulate --json` carries it only for a
noisy scenario, and the run's plot draws it.

The measured floor is the quadratic mean of the trials' RMS after convergence
(sqrt(mean(rms^2))), the figure the prediction is: an expected mean square, rooted."""

import json

import numpy as np
import pytest

from ilc_core.cli import main
from ilc_core.noise_floor import PredictedFloor, predict_floor
from ilc_core.noise_floor.predicted import law_is_covered
from ilc_core.scenario import load_scenario
from ilc_core.scenario.learning_run import run_learning
from learning_cases import PARAMS, SHORT
from plot_legibility import watch_saved_figures

NOISY_1989 = PARAMS / "deluca_paesano_ulivi_1989_noisy.yaml"
KAVLI = PARAMS / "kavli_1992.yaml"
AGREEMENT = 0.20
# a 4 s move with a 2.5 s rest: long enough for the 1989 loop's 0.9 s pole to settle in a trial
# (on the 0.4 s SHORT trial a mode of the trial-to-trial map sits at 1: no finite floor)
MEDIUM = ["reference.type=quintic", "reference.unit=deg", "reference.start=[-10.0, -10.0]",
          "reference.final=[10.0, 5.0]", "reference.move_time=1.5", "reference.duration=4.0"]


def settled_rms(run, joint, first_trial):
    """The quadratic mean of the trials' RMS from ``first_trial`` on."""
    values = np.array([summary.rms[joint] for summary in run.summaries[first_trial - 1:]])
    return float(np.sqrt(np.mean(values ** 2)))


def test_noisy_1989_paper_law_settles_at_the_predicted_floor():
    """alpha = 0.25, beta = 1/(1 + 0.008 s), 40 trials of the noisy arm (quantised, stepwise):
    the predicted floor and the measured error over trials 25-40 agree within 20 % per joint."""
    scenario = load_scenario([NOISY_1989])
    run = run_learning(scenario, 40)
    assert isinstance(run.floor, PredictedFloor)
    for entry in run.floor.joints:
        measured = settled_rms(run, entry.joint, 25)
        assert abs(entry.predicted / measured - 1.0) < AGREEMENT, (entry, measured)
        # the law learns noise into the memory: the floor is above the non-repeating part alone,
        # and that one above the noise-free residual
        assert entry.predicted > entry.nonrepeating_alone > entry.repeating > 0.0
        assert entry.amplification == pytest.approx(entry.predicted / entry.nonrepeating_alone)
        # the settled trials are at the floor, the first one is not
        assert run.summaries[0].at_floor[entry.joint] is False
        at_floor = [summary.at_floor[entry.joint] for summary in run.summaries[24:]]
        assert sum(at_floor) >= 14
    report = run.to_dict()
    assert set(report["floor"]) == {"joint2", "joint3"}
    assert all(isinstance(value, float) for value in report["floor"].values())


def test_kavli_l_b_floor_matches_a_monte_carlo_run():
    """Kavli's L = B P^-1, B the 5 Hz low pass, on the servo with white resolver noise: the
    prediction (edges included: the inverse model learns the noise at a trial's ends tenfold)
    against 24 seeded runs of 30 trials, trials 16-30."""
    scenario = load_scenario([KAVLI], ["plant.noise_std=10.0"])
    floor = predict_floor(scenario).joints[0]
    rms = []
    for seed in range(24):
        scenario.seed = 1000 * seed
        run = run_learning(scenario, 30, predict=False)
        rms.extend(summary.rms["axis1"] for summary in run.summaries[15:])
    measured = float(np.sqrt(np.mean(np.square(rms))))
    assert abs(floor.predicted / measured - 1.0) < AGREEMENT, (floor, measured)
    # here the learned noise is most of the floor: the law amplifies the noise several fold
    assert floor.learned_noise > floor.nonrepeating and floor.amplification > 2.0
    # and the per-bin (circular) figure misses the edges: the reason the trial is used
    assert floor.learned_noise_per_bin < 0.5 * floor.learned_noise


def test_simulate_json_has_the_floor_only_for_a_noisy_scenario(capsys):
    medium = [item for text in MEDIUM for item in ("--set", text)]
    status = main(["simulate", str(NOISY_1989), "--trials", "3", "--json", *medium])
    captured = capsys.readouterr()
    assert status == 0
    report = json.loads(captured.out)
    assert set(report["floor"]) == {"joint2", "joint3"}
    assert all(value > 0.0 for value in report["floor"].values())
    detail = report["floor_detail"]["joints"]["joint2"]
    assert detail["predicted"] == report["floor"]["joint2"]
    assert detail["nonrepeating_alone"] <= detail["predicted"]
    for trial in report["trials"]:
        assert set(trial["at_floor"]) == {"joint2", "joint3"}
    assert "joint2: predicted floor" in captured.err and "rad RMS" in captured.err

    status = main(["simulate", str(PARAMS / "deluca_paesano_ulivi_1989.yaml"), "--trials", "2",
                   "--json", *medium])
    report = json.loads(capsys.readouterr().out)
    assert status == 0
    assert "floor" not in report and "floor_detail" not in report
    assert all("at_floor" not in trial for trial in report["trials"])


def test_a_short_trial_whose_memory_noise_does_not_settle_has_no_finite_floor():
    """The 0.4 s trial: the 1989 loop's 0.9 s pole leaves a constant memory almost unanswered
    within the trial, so beta ~ 1 keeps it: a mode of the trial-to-trial map at 1, in which the
    learned noise random-walks. The floor says inf (JSON null) and no trial is at it."""
    run = run_learning(load_scenario([NOISY_1989], SHORT), 2)
    joint2 = run.floor.joints[0]
    assert joint2.joint == "joint2" and joint2.predicted == float("inf")
    assert np.isfinite(joint2.nonrepeating_alone)
    assert not any(summary.at_floor["joint2"] for summary in run.summaries)


def test_a_law_the_formula_does_not_cover_has_no_floor():
    scenario = load_scenario([NOISY_1989], [*SHORT, "law.type=arimoto", "law.p_gain=100.0"])
    assert not law_is_covered(scenario.law)
    run = run_learning(scenario, 2)
    assert run.floor is None and "floor" not in run.to_dict()


def test_the_plot_draws_the_floor_per_joint_with_its_unit(monkeypatch, tmp_path):
    from ilc_core.scenario import plots
    checked = watch_saved_figures(monkeypatch)
    drawn = {}
    save = plots._save

    def keep(figure, path):
        drawn["labels"] = [line.get_label() for line in figure.axes[0].get_lines()]
        return save(figure, path)

    monkeypatch.setattr(plots, "_save", keep)
    run = run_learning(load_scenario([NOISY_1989], MEDIUM), 3)
    path = plots.plot_learning(run, tmp_path / "floor.png")
    assert checked[path] == []
    for entry in run.floor.joints:
        assert np.isfinite(entry.predicted)
        assert (f"{entry.joint} predicted floor {entry.predicted:.3g} rad RMS"
                in drawn["labels"])
        assert (f"{entry.joint} non-repeating alone {entry.nonrepeating_alone:.3g} rad RMS"
                in drawn["labels"])
