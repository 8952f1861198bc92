"""Issue 13 end to end on the engine: the 1989 arm whose true J and D differ from Table 1 (the
simulation's plant.perturbation, which identification and design never see), with the paper's
16-bit resolver and 11-bit tachometer quantising what is measured. Two trials (plain, then the
paper's update plus a multisine) are recorded as bags; ilc identify recovers the loop within its
stated radius; ilc design's filters learn faster than the paper's alpha = 0.25 and are within the
margin on the true loop; a transmission mode the excitation never reaches is cut off by B."""

import numpy as np
import pytest

from ilc_core import certificate, systems
from ilc_core.cli import main
from ilc_core.models.transmission import TransmissionChain, TransmissionMode
from ilc_core.scenario import load_scenario
from ilc_core.scenario.learning_run import run_learning
from learning_cases import SCENARIO_1989 as SCENARIO_PATH

SCENARIO_1989 = str(SCENARIO_PATH)
PERTURBED = ["plant.perturbation.inertia_scale=[1.3, 0.75]",
             "plant.perturbation.damping_scale=[0.8, 1.25]"]
TRUE_ARM = PERTURBED + ["plant.quantisation.position=9.587379924285257e-05",
                        "plant.quantisation.velocity=0.00048828125"]
EXCITE = ["excitation.kind=multisine", "excitation.trials=[2]"]
# RMS trial 12 / trial 1, alpha = 0.25, the unperturbed arm (ilc simulate, docs/tuning.md)
PAPER_RATIO = 0.0528
HIDDEN_MODE = ["plant.unmodelled_modes.frequency_hz=[40.0]",
               "plant.unmodelled_modes.damping=[0.05]"]


def true_loop(scenario, index, modes=()):
    """The sampled loop w of the simulated (perturbed) arm: the continuous loop with the hold's
    half-sample delay (test_identification)."""
    arm = scenario.plant.loop.arm
    num, den = arm.closed_loop_transfer(index,
                                        transmission=TransmissionChain(tuple(modes))) if modes \
        else arm.closed_loop_transfer(index)
    return systems.TransferFunction(num, den, lead=-scenario.plant.sample_period / 2)


def tune(directory, arm=TRUE_ARM):
    """Record the two trials, identify, design: the paths of the identified and designed files."""
    truth = load_scenario([SCENARIO_1989], list(arm) + EXCITE)
    run_learning(truth, 2, record=directory / "bags")
    identified, designed = directory / "id.yaml", directory / "design.yaml"
    assert main(["identify", str(directory / "bags"), "--params", SCENARIO_1989, "--out",
                 str(identified)]) == 0
    assert main(["design", "--params", SCENARIO_1989, "--identified", str(identified), "--out",
                 str(designed)]) == 0
    return identified, designed


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    return tune(tmp_path_factory.mktemp("tuned"))


def test_two_trials_recover_the_true_loop_within_the_stated_radius(tuned):
    identified, _ = tuned
    truth = load_scenario([SCENARIO_1989], TRUE_ARM)
    loop = load_scenario([SCENARIO_1989, str(identified)]).plant.identified
    nominal = load_scenario([SCENARIO_1989]).plant
    for index, joint in enumerate(truth.plant.joint_names):
        found = loop.joints[joint]
        (low, high), = found.informed_bands()
        assert low <= 0.5 and high >= 19.5          # the band the multisine excites
        true_response = true_loop(truth, index).frequency_response(found.frequencies_hz)
        model = found.model().frequency_response(found.frequencies_hz)
        miss = np.abs(model - true_response) / np.abs(model)
        assert np.all(miss <= found.relative_radius)
        # and the radius says something: tighter than the datasheet model's own miss of
        # the true arm
        stated = nominal.certificate_models[joint]["nominal"].frequency_response(
            found.frequencies_hz)
        assert np.median(found.relative_radius) < np.median(np.abs(stated - true_response)
                                                            / np.abs(true_response))


def test_the_design_learns_faster_than_the_paper_and_is_within_the_margin_on_the_true_loop(tuned):
    _, designed = tuned
    scenario = load_scenario([str(designed)], TRUE_ARM)
    run = run_learning(scenario, 8)
    first = np.array(list(run.summaries[0].rms.values()))
    ratios = np.array([np.array(list(summary.rms.values())) / first for summary in run.summaries])
    # the paper's ratio after 12 trials, reached here by trial 6 of the designed run (+1
    # excitation trial)
    reached = 1 + int(np.argmax(np.all(ratios <= PAPER_RATIO, axis=1)))
    assert np.all(ratios[reached - 1] <= PAPER_RATIO) and reached + 1 < 12
    # the speed goal: 100x within 8 trials counting the excitation trial (trial 1 is the
    # plain trial; docs/tuning.md gives the trial it is reached on)
    hundredfold = 1 + int(np.argmax(np.all(ratios <= 0.01, axis=1)))
    assert np.all(ratios[hundredfold - 1] <= 0.01) and hundredfold + 1 <= 8
    verdict = certificate.certify(scenario.law,
                                  {joint: true_loop(scenario, index)
                                   for index, joint in enumerate(scenario.plant.joint_names)},
                                  scenario.plant.sample_period, margin=scenario.margin)
    assert all(entry.max_contraction <= scenario.margin for entry in verdict.entries)


def test_a_mode_the_excitation_never_reaches_is_cut_off_by_the_memory_filter(tmp_path):
    # (the engine simulates modes on the linear arm: no quantisation, so the input's level, not the
    # coherence, is what ends the informed band)
    identified, designed = tune(tmp_path, PERTURBED + HIDDEN_MODE)
    loop = load_scenario([SCENARIO_1989, str(identified)]).plant.identified
    for found in loop.joints.values():
        # the data say nothing at 40 Hz
        assert max(high for _, high in found.informed_bands()) < 30.0
    scenario = load_scenario([str(designed)], PERTURBED + HIDDEN_MODE)
    mode = TransmissionMode(40.0, 0.05)
    for index, joint in enumerate(scenario.plant.joint_names):
        design_cutoff = scenario.parameters.numbers(f"law.beta.{joint}.den")
        assert len(design_cutoff) == 3
        entries = certificate.certify(scenario.law, {joint: true_loop(scenario, index, (mode,))},
                                      scenario.plant.sample_period, joints=[joint],
                                      margin=scenario.margin).entries
        assert all(entry.max_contraction < 1.0 for entry in entries)
        terms = scenario.law.contraction_terms(joint)
        memory = np.abs(systems.frequency_response(terms.memory_filter, np.array([40.0]),
                                                   scenario.plant.sample_period))
        assert memory[0] < 0.05  # B forgets at the mode: it is not learned through


def test_each_form_is_designed_within_the_margin_and_the_plot_is_written(tuned, tmp_path):
    identified, _ = tuned
    for form in ("lead", "inverse"):
        out = tmp_path / f"{form}.yaml"
        assert main(["design", "--params", SCENARIO_1989, "--identified", str(identified), "--out",
                     str(out), "--form", form, "--plot", str(tmp_path / f"{form}.png")]) == 0
        scenario = load_scenario([str(out)], TRUE_ARM)
        stage = "law.alpha.joint2.inverse.type" if form == "inverse" else "law.alpha.joint2.lead"
        assert scenario.parameters.section("").has(stage)
        assert (tmp_path / f"{form}.png").stat().st_size > 20_000
        verdict = certificate.certify(scenario.law,
                                      {joint: true_loop(scenario, index)
                                       for index, joint in enumerate(scenario.plant.joint_names)},
                                      scenario.plant.sample_period, margin=scenario.margin)
        assert all(entry.max_contraction <= scenario.margin for entry in verdict.entries)
        assert "certificate: converges" in out.read_text()


def test_design_refuses_what_it_cannot_design(tuned, tmp_path, capsys):
    identified, _ = tuned
    status = main(["design", "--params", SCENARIO_1989, "--identified", SCENARIO_1989, "--out",
                   str(tmp_path / "d.yaml")])
    assert status == 2 and "no plant.identified section" in capsys.readouterr().err
    status = main(["design", "--params", SCENARIO_1989, "--identified", str(identified), "--out",
                   str(tmp_path / "d.yaml"), "--law", "kavli"])
    err = capsys.readouterr().err
    assert status == 2 and "learns from position" in err and not (tmp_path / "d.yaml").exists()
