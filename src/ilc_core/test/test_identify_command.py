"""`ilc identify` on trial bags of the 1989 arm: from a trial without memory and one with a
multisine memory it recovers w(jω) where the multisine excites it, says where the data inform the
loop, writes the plot; consecutive learning trials identify it too where the learning changed the
memory; bags that cannot identify anything are refused with the reason."""

import json

import numpy as np
import pytest

from ilc_core import systems
from ilc_core.cli import main
from ilc_core.trial import Memory
from learning_cases import SCENARIO_1989, simulated, write_bag
from ilc_core.scenario import load_scenario
from test_identification import multisine

LINES = np.arange(0.5, 20.0 + 1e-9, 0.5)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario([SCENARIO_1989])


def bag_of(directory, scenario, values, trial_index):
    plant = scenario.plant
    memory = Memory(plant.joint_names, plant.sample_period, values)
    return write_bag(directory, simulated(scenario, memory, trial_index), memory)


def identify(capsys, *arguments):
    status = main(["identify", *map(str, arguments)])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_a_multisine_trial_against_a_plain_one_recovers_w_where_it_excites(scenario, tmp_path,
                                                                           capsys):
    plant = scenario.plant
    n, period = plant.reference.n_samples, plant.sample_period
    excitation = np.column_stack([5.0 * multisine(n, period, LINES, seed) for seed in (1, 2)])
    bag_of(tmp_path / "bags", scenario, np.zeros((n, 2)), 1)
    bag_of(tmp_path / "bags", scenario, excitation, 2)
    status, out, err = identify(capsys, tmp_path / "bags", "--params", SCENARIO_1989, "--json",
                                "--plot", tmp_path / "identified.png")
    assert status == 0, err
    result = json.loads(out)
    assert result["signal"] == "feedback_effort" and result["pairs"] == [[1, 2]]
    assert (tmp_path / "identified.png").stat().st_size > 10_000
    for joint in plant.joint_names:
        found = result["joints"][joint]
        frequencies = np.array(found["frequencies_hz"])
        lines = np.isin(np.round(frequencies, 9), np.round(LINES, 9))
        coherence = np.array(found["coherence"])
        assert np.all(coherence[lines] > 0.95)
        assert any(low <= 0.5 and high >= 20.0 for low, high in found["informed_bands_hz"])
        nominal = plant.certificate_models[joint]["nominal"]
        truth = systems.TransferFunction(nominal.num, nominal.den,
                                         lead=-period / 2).frequency_response(frequencies[lines])
        magnitude = np.array(found["magnitude"])[lines]
        bound = 3.0 * np.array(found["relative_error"])[lines] + 0.01  # see test_identification
        assert np.all(np.abs(magnitude - np.abs(truth)) / np.abs(truth) < bound)
        # the fit follows H1 where informed
        assert found["arx"]["median_relative_deviation_from_h1"] < 0.02
    assert "informed" in err


def test_consecutive_learning_trials_identify_the_loop_where_learning_changed_the_memory(
        scenario, tmp_path, capsys):
    plant = scenario.plant
    memory = Memory(plant.joint_names, plant.sample_period,
                    np.zeros((plant.reference.n_samples, 2)))
    for k in (1, 2, 3):
        trial = simulated(scenario, memory, k)
        write_bag(tmp_path / "bags", trial, memory)
        memory = scenario.law.update(trial, memory).memory
    status, out, err = identify(capsys, tmp_path / "bags", "--params", SCENARIO_1989, "--json")
    assert status == 0, err
    result = json.loads(out)
    assert result["pairs"] == [[1, 2], [2, 3]]
    for joint in plant.joint_names:
        bands = result["joints"][joint]["informed_bands_hz"]
        # learning moves the memory at the reference's low frequencies
        assert bands and bands[0][0] <= 1.0


def test_bags_that_cannot_identify_the_loop_are_refused_with_the_reason(scenario, tmp_path,
                                                                        capsys):
    plant = scenario.plant
    n = plant.reference.n_samples
    zeros = np.zeros((n, 2))
    one = bag_of(tmp_path / "one", scenario, zeros, 1)
    status, _, err = identify(capsys, one, "--params", SCENARIO_1989)
    assert status == 2 and "at least two trials" in err and len(err.splitlines()) == 1
    bag_of(tmp_path / "same", scenario, zeros, 1)
    bag_of(tmp_path / "same", scenario, zeros, 2)
    status, _, err = identify(capsys, tmp_path / "same", "--params", SCENARIO_1989)
    assert status == 2 and "no memory change" in err
    status, _, err = identify(capsys, tmp_path / "same", "--params", SCENARIO_1989,
                              "--set", "reference.scale=1.1")
    assert status == 2 and "another reference" in err and "trial_0001" in err


def test_trials_shorter_than_the_segment_are_refused_naming_the_segment(scenario, tmp_path,
                                                                        capsys):
    plant = scenario.plant
    n = plant.reference.n_samples
    bag_of(tmp_path / "bags", scenario, np.zeros((n, 2)), 1)
    bag_of(tmp_path / "bags", scenario, np.full((n, 2), 1.0), 2)
    status, _, err = identify(capsys, tmp_path / "bags", "--params", SCENARIO_1989, "--segment",
                              20)
    assert status == 2 and "shorter than --segment 20 s" in err and len(err.splitlines()) == 1
