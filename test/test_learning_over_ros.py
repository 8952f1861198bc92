"""The learner in its own process, learning over DDS from the PyBullet arm's trials (the simulator
and the controller composed in one process): the error falls every trial, the memory each trial
played is the stored one bit for bit, and a learner killed between two trials and restarted
goes on exactly as if nothing had happened."""

import json
import pathlib
import signal
import subprocess

import numpy as np
import pytest

from ilc_bringup.processes import Children
from ilc_bringup.run_plan import plan_run
from ilc_core.learning import Action, MemoryStore
from ilc_core.learning.admission import identity_of
from ilc_core.trial_bag import read_trial_bag
from ilc_test_support import PARAMS, wait_until


def learned(store_directory):
    try:
        return json.loads(
            (pathlib.Path(store_directory) / "store.json").read_text())["state"]["learned"]
    except (OSError, ValueError, KeyError):
        return []


def run_processes(directory, scenario_files, trials, env, overrides=(), kill_learner_after=None):
    """The run's processes (composed layout) until the learner has learned ``trials`` trials; with
    ``kill_learner_after`` = k, SIGKILL the learner once trial k is learned and start it again."""
    files = scenario_files if isinstance(scenario_files, list) else [scenario_files]
    plan, scenario = plan_run(directory, files, overrides, trials, "composed", [PARAMS])
    plan.write()
    learner, composed = plan.processes()
    with Children(plan.log_directory, env) as children:
        children.start(learner)
        children.start(composed)
        if kill_learner_after:
            wait_until(lambda: len(learned(plan.store_directory)) >= kill_learner_after, 300,
                       "the trials before the kill", processes=list(children.running.values()))
            children.running.pop("learner").send_signal(signal.SIGKILL)
            children.start(learner)  # the same executable, the same store: it resumes
        wait_until(lambda: len(learned(plan.store_directory)) >= trials, 600,
                   f"{trials} learned trials", processes=list(children.running.values()))
    return plan, scenario


@pytest.mark.slow
def test_a_learning_loop_over_dds_on_the_1989_arm(ros_env, tmp_path):
    """Eight 9 s trials of Fig. 5 with alpha = 0.5 (the paper's 0.25 needs twelve for the same)."""
    plan, scenario = run_processes(tmp_path / "run", PARAMS / "deluca_paesano_ulivi_1989.yaml", 8,
                                   ros_env, overrides=["law.alpha.value=0.5"])
    store = MemoryStore(plan.store_directory, identity_of(scenario))
    reports = store.reports()
    assert [r.action for r in reports] == [Action.UPDATED] * 8
    for joint in scenario.plant.joint_names:
        rms = [r.rms()[joint] for r in reports]
        assert rms[-1] < 0.1 * rms[0], rms
        assert all(later < earlier for earlier, later in zip(rms, rms[1:])), rms  # never grows
    for k in range(1, 9):  # what each trial played is the stored memory, bit for bit
        played = read_trial_bag(plan.trial_directory / f"trial_{k:04d}").memory
        stored = store.memory(store.state.memory_for[k])
        assert played.trial_index == stored.trial_index
        np.testing.assert_array_equal(played.values, stored.values)


@pytest.mark.slow
def test_a_learner_killed_between_two_trials_resumes_as_if_nothing_happened(ros_env, tmp_path):
    """Oh-Bien-Suh's two-link arm: its recursive least squares must resume from the store too."""
    scenario_file = PARAMS / "oh_bien_suh_1988_two_link.yaml"
    straight, scenario = run_processes(tmp_path / "straight", scenario_file, 6, ros_env)
    killed, _ = run_processes(tmp_path / "killed", scenario_file, 6, ros_env, kill_learner_after=3)
    identity = identity_of(scenario)
    a, b = (MemoryStore(straight.store_directory, identity),
            MemoryStore(killed.store_directory, identity))
    assert [r.rms() for r in a.reports()] == [r.rms() for r in b.reports()]
    for k in range(1, 7):
        np.testing.assert_array_equal(a.memory(a.state.memory_for[k]).values,
                                      b.memory(b.state.memory_for[k]).values)
    np.testing.assert_array_equal(a.memory(a.state.memory_in_force).values,
                                  b.memory(b.state.memory_in_force).values)
    log = (killed.log_directory / "learner.log").read_text()
    assert "next trial 4, 3 learned" in log  # the restarted learner said where it resumed


@pytest.mark.slow
def test_a_law_that_may_diverge_is_narrowed_before_it_learns_over_ros(ros_env, tmp_path):
    """beta = 1 with a 1.6 ms delay in the model set (the 1989 paper's slow growth): the
    certificate flags it before the first update, and the learner learns with a narrower band
    instead."""
    plan, scenario = run_processes(tmp_path / "run",
                                   [PARAMS / "deluca_paesano_ulivi_1989.yaml",
                                    PARAMS / "variants" / "deluca_1989_beta_one.yaml"],
                                   3, ros_env)
    reports = MemoryStore(plan.store_directory, identity_of(scenario)).reports()
    assert "may diverge" in reports[0].reason and "narrowed" in reports[0].reason
    assert all(r.certificate.verdict != "may_diverge" for r in reports)
    assert all(r.action == Action.UPDATED for r in reports)
    assert reports[-1].error_norm < reports[0].error_norm


@pytest.mark.slow
def test_ilc_learn_over_the_bags_of_a_ros_run_gives_the_nodes_memories_bit_for_bit(ros_env,
                                                                                   tmp_path):
    plan, scenario = run_processes(tmp_path / "run", PARAMS / "oh_bien_suh_1988_two_link.yaml", 4,
                                   ros_env)
    offline = tmp_path / "offline_store"
    result = subprocess.run(["ilc", "learn", str(plan.trial_directory),
                             "--params", str(plan.params_directory / "learner.yaml"),
                             "--store", str(offline), "--json"],
                            env=ros_env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert [t["action"] for t in json.loads(result.stdout)["trials"]] == ["updated"] * 4
    identity = identity_of(scenario)
    node, laptop = MemoryStore(plan.store_directory, identity), MemoryStore(offline, identity)
    assert laptop.state.memory_for == node.state.memory_for
    for memory_id in node.state.memories:
        np.testing.assert_array_equal(laptop.memory(memory_id).values,
                                      node.memory(memory_id).values)
