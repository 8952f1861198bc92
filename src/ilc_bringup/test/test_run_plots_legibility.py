"""The pictures of a learning run (`ilc run`'s plots/: error per trial, error along the trial,
memory against feedback, certificate) read at a glance, for an effort memory (1989) and a
position-reference memory (1992, its memory in rad on an axis of its own beside the feedback's
N m): rendered to PNG with Agg, every text inside the figure, every axis with its unit
(plot_legibility, in src/ilc_core/test)."""

import dataclasses
import pathlib

import pytest

from ilc_bringup.run_plots import plot_run
from ilc_core.learning import GuardSettings, LearningSession
from ilc_core.scenario import load_scenario
from ilc_core.scenario.learning_run import run_learning
from learning_cases import PARAMS, SCENARIO_1989, SHORT
from plot_legibility import watch_saved_figures

PLOTS = ("trials.png", "error_along_trial.png", "memory_vs_feedback.png", "certificate.png")


@dataclasses.dataclass(frozen=True)
class RunDirectories:
    """What plot_run reads of a run's plan: where the bags are and where the plots go."""

    directory: pathlib.Path

    @property
    def trial_directory(self) -> pathlib.Path:
        return self.directory / "trials"

    @property
    def plot_directory(self) -> pathlib.Path:
        return self.directory / "plots"


@pytest.mark.parametrize("files, overrides, trials", [
    ([SCENARIO_1989], SHORT, 3),
    ([PARAMS / "deluca_ulivi_1992.yaml"], [], 2)], ids=["effort_1989", "reference_1992"])
def test_every_plot_of_a_run_is_legible_with_its_units(files, overrides, trials, tmp_path,
                                                       monkeypatch):
    scenario = load_scenario(files, overrides)
    plan = RunDirectories(tmp_path / "run")
    run_learning(scenario, trials, record=plan.trial_directory)
    session = LearningSession(load_scenario(files, overrides), tmp_path / "store",
                              GuardSettings.from_parameters(scenario.parameters))
    reports = [session.learn_bag(bag) for bag in sorted(plan.trial_directory.iterdir())]
    assert [report.action.value for report in reports] == ["updated"] * trials
    checked = watch_saved_figures(monkeypatch)
    written = plot_run(plan, scenario, reports)
    assert [path.name for path in written] == list(PLOTS)
    for path in written:
        assert path.stat().st_size > 10_000
        assert checked[path] == [], path.name
