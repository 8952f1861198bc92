"""Every plot of the ``ilc`` command reads at a glance: rendered to PNG with matplotlib's Agg
backend, no title, suptitle, label, annotation or legend entry lies outside the figure, no two
titles lie over each other, and every axis names its unit (plot_legibility). The certificate's
summary, several hundred characters long, is wrapped instead of cut at both edges; the memory of
a position-reference law is drawn in rad on its own axis beside the feedback's N m."""

import random

import matplotlib
import pytest

from ilc_core.cli import main
from ilc_core.identification import LearnedSignal
from ilc_core.identification.plots import loop_unit
from ilc_core.scenario import load_scenario
from ilc_core.scenario.learning_run import run_learning
from ilc_core.scenario.plots import _pyplot, wrapped
from ilc_core.trial_bag.mutations import mutate, unseal_bag
from learning_cases import PARAMS, SCENARIO_1989, SHORT, short_1989
from plot_legibility import legibility_problems, watch_saved_figures

P1989 = str(SCENARIO_1989)
SHORT_SETS = [item for text in SHORT for item in ("--set", text)]
# 2 s trials with a multisine on trial 2: enough for ilc design to find a certified design
IDENTIFIABLE = ["reference.type=quintic", "reference.unit=deg", "reference.start=[-10.0, -10.0]",
                "reference.final=[10.0, 5.0]", "reference.move_time=1.0",
                "reference.duration=2.0"]
IDENTIFIABLE_SETS = [item for text in IDENTIFIABLE for item in ("--set", text)]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("plots")
    run_learning(short_1989(), 2, record=root / "short")
    mutate(root / "short" / "trial_0002", root / "nan" / "trial_0002", "nan_inf",
           random.Random(3))
    unseal_bag(root / "nan" / "trial_0002")
    run_learning(load_scenario([P1989], IDENTIFIABLE + ["excitation.kind=multisine",
                                                        "excitation.trials=[2]"]),
                 2, record=root / "excited")
    return root


def assert_legible(checked, path):
    assert matplotlib.get_backend().lower() == "agg"
    assert path in checked, f"{path} was not saved through Figure.savefig"
    assert path.stat().st_size > 10_000
    assert checked[path] == []


def test_the_checker_finds_a_cut_title_and_an_axis_without_unit(tmp_path):
    figure, axes = _pyplot().subplots(figsize=(6, 3))
    figure.suptitle("a certificate summary " * 20)
    axes.set(xlabel="frequency (Hz)", ylabel="|beta - alpha w|")
    problems = legibility_problems(figure)
    assert any("runs off the figure" in problem for problem in problems)
    assert any("y label '|beta - alpha w|' names no unit" in problem for problem in problems)


def test_wrapped_lines_fit_their_width_and_keep_every_word():
    text = "converges: spectral radius 1 (marginal): " * 12
    lines = wrapped(text, width_inches=6.0, points=9).splitlines()
    assert len(lines) > 1 and max(map(len, lines)) <= int(6.0 * 72 / (0.55 * 9))
    assert " ".join(lines).split() == text.split()


def test_the_simulate_plot_of_an_effort_memory(tmp_path, monkeypatch):
    checked, plot = watch_saved_figures(monkeypatch), tmp_path / "simulate.png"
    assert main(["simulate", P1989, *SHORT_SETS, "--trials", "3", "--plot", str(plot)]) == 0
    assert_legible(checked, plot)


def test_the_simulate_plot_of_a_position_reference_memory(tmp_path, monkeypatch):
    checked, plot = watch_saved_figures(monkeypatch), tmp_path / "simulate_1992.png"
    assert main(["simulate", str(PARAMS / "deluca_ulivi_1992.yaml"), "--trials", "2",
                 "--plot", str(plot)]) == 0
    assert_legible(checked, plot)


@pytest.mark.parametrize("scenario", ["deluca_paesano_ulivi_1989.yaml", "kavli_1992.yaml",
                                      "oh_bien_suh_1988_ltv.yaml"])
def test_the_certificate_plot_wraps_its_summary(scenario, tmp_path, monkeypatch):
    checked, plot = watch_saved_figures(monkeypatch), tmp_path / "certificate.png"
    assert main(["analyze", str(PARAMS / scenario), "--plot", str(plot)]) == 0
    assert_legible(checked, plot)


@pytest.mark.parametrize("bags, status", [(["short/trial_0001", "nan/trial_0002"], 3),
                                          (["nan/trial_0002"], 4)],
                         ids=["one_rejected", "none_learned"])
def test_the_learn_plot_with_rejected_bags(bags, status, recorded, tmp_path, monkeypatch):
    checked, plot = watch_saved_figures(monkeypatch), tmp_path / "learn.png"
    assert main(["learn", *(str(recorded / bag) for bag in bags), "--params", P1989,
                 *SHORT_SETS, "--store", str(tmp_path / "store"), "--plot", str(plot)]) == status
    assert_legible(checked, plot)


def test_the_identify_and_design_plots(recorded, tmp_path, monkeypatch):
    checked = watch_saved_figures(monkeypatch)
    identified, designed = tmp_path / "id.yaml", tmp_path / "design.yaml"
    assert main(["identify", str(recorded / "excited"), "--params", P1989, *IDENTIFIABLE_SETS,
                 "--segment", "1.0", "--out", str(identified),
                 "--plot", str(tmp_path / "identify.png")]) == 0
    assert_legible(checked, tmp_path / "identify.png")
    assert main(["design", "--params", P1989, *IDENTIFIABLE_SETS, "--identified",
                 str(identified), "--out", str(designed),
                 "--plot", str(tmp_path / "design.png")]) == 0
    assert_legible(checked, tmp_path / "design.png")


def test_the_identified_loops_unit_is_its_signal_per_the_memorys():
    assert loop_unit(LearnedSignal.FEEDBACK_EFFORT) == "dimensionless"      # -u' per N m
    assert loop_unit(LearnedSignal.POSITION) == "dimensionless"             # q per reference
    assert loop_unit(LearnedSignal.POSITION, "effort") == "rad / N m"       # Kavli on an iiwa
    assert loop_unit(LearnedSignal.FEEDBACK_EFFORT, "position_reference") == "N m / rad"
    assert loop_unit(LearnedSignal.POSITION, None, "resolver units") == "dimensionless"
