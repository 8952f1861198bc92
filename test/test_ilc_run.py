"""`ilc run`, the main job: the simulator, the controller and the learner as installed
executables over DDS, each test on a ROS domain of its own. Short runs of every robot scenario
converge; the JSON has the fields of `ilc simulate` plus the learner's action and verdict; Ctrl-C
leaves no process and a consistent store that --resume finishes exactly as an uninterrupted run; a
dead learner is started again and the run learns what an uninterrupted one learns; another dead
child and a bad parameter file are said with a non-zero status."""

import json
import os
import pathlib
import signal
import subprocess

import numpy as np
import pytest

from ilc_core.learning import MemoryStore
from ilc_core.learning.admission import identity_of
from ilc_bringup.run_plan import learned_scenario
from ilc_test_support import PARAMS, wait_until

ROBOT_SCENARIOS = ["deluca_paesano_ulivi_1989", "oh_bien_suh_1988_two_link", "deluca_ulivi_1992",
                   "kavli_kuka_iiwa"]
# The KUKA's yaw axes hold still and are not learned: their small errors may grow with the others'
# motion (the scenario file says why); the arm's error norm falls.
NOT_LEARNED = {"kavli_kuka_iiwa": {"lbr_iiwa_joint_1", "lbr_iiwa_joint_3", "lbr_iiwa_joint_7"}}


def ilc(*arguments, env, timeout=600, **options):
    return subprocess.run(["ilc", *map(str, arguments)], env=env, capture_output=True, text=True,
                          timeout=timeout, **options)


def start_ilc(*arguments, env):
    return subprocess.Popen(["ilc", *map(str, arguments)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def learned(run_directory):
    try:
        return json.loads((pathlib.Path(run_directory) / "store" / "store.json").read_text())[
            "state"]["learned"]
    except (OSError, ValueError, KeyError):
        return []


def processes_of(run_directory):
    """Processes whose command line names the run directory (children of a run)."""
    found = []
    for entry in pathlib.Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and str(run_directory) in (entry / "cmdline").read_text():
                found.append(int(entry.name))
        except OSError:
            continue
    return found


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ROBOT_SCENARIOS)
def test_a_short_run_of_each_robot_scenario_converges(scenario, ros_env, tmp_path):
    result = ilc("run", PARAMS / f"{scenario}.yaml", "--trials", 3, "--out", tmp_path / "run",
                 "--json", env=ros_env)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert [t["trial"] for t in summary["trials"]] == [1, 2, 3]
    first, last = summary["trials"][0], summary["trials"][-1]
    for joint in set(summary["joints"]) - NOT_LEARNED.get(scenario, set()):
        assert last["rms"][joint] < first["rms"][joint], (joint, first, last)

    def norm(trial):
        return sum(value ** 2 for value in trial["rms"].values())

    # two updates: the slowest, De Luca-Ulivi's elastic arm, falls to 0.63 (the engine says the
    # same)
    assert norm(last) < 0.8 * norm(first)
    for key in ("scenario", "law", "joints", "unit", "sample_period", "n_samples", "tolerance",
                "trials_to_tolerance"):
        assert key in summary
    assert all(t["action"] in ("updated", "held") and t["verdict"] for t in summary["trials"])
    run = tmp_path / "run"
    assert sorted(p.name for p in (run / "trials").iterdir()) == ["trial_0001", "trial_0002",
                                                                  "trial_0003"]
    assert (run / "store" / "store.json").is_file() and (run / "summary.json").is_file()
    assert {p.name for p in (run / "plots").iterdir()} >= {"trials.png", "error_along_trial.png",
                                                           "memory_vs_feedback.png",
                                                           "certificate.png"}
    assert {p.name for p in (run / "logs").iterdir()} == {"learner.log", "sim_and_controller.log"}
    assert "[trial 3 of 3]" in result.stderr  # progress on stderr with --json
    assert not processes_of(run)
    # every layout against the engine: test_direct_port.py


def test_a_scenario_without_a_simulated_robot_points_to_ilc_simulate(ros_env, tmp_path):
    result = ilc("run", PARAMS / "kavli_1992.yaml", "--out", tmp_path / "run", env=ros_env)
    assert (result.returncode == 2 and "ilc simulate" in result.stderr
            and len(result.stderr.splitlines()) == 1)


def test_a_bad_parameter_file_exits_2_with_one_line(ros_env, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    plant: {model: no_such_model}\n")
    result = ilc("run", bad, "--out", tmp_path / "run", env=ros_env)
    assert (result.returncode == 2 and len(result.stderr.splitlines()) == 1
            and "no_such_model" in result.stderr)


@pytest.mark.slow
def test_ctrl_c_mid_run_stops_everything_and_resume_finishes_like_an_uninterrupted_run(
        ros_env, tmp_path):
    scenario = PARAMS / "oh_bien_suh_1988_two_link.yaml"
    straight = ilc("run", scenario, "--trials", 6, "--out", tmp_path / "straight", env=ros_env)
    assert straight.returncode == 0, straight.stderr
    run = tmp_path / "stopped"
    process = start_ilc("run", scenario, "--trials", 6, "--out", run, env=ros_env)
    wait_until(lambda: len(learned(run)) >= 2 or process.poll() is not None, 300,
               "two trials of the run")
    os.killpg(process.pid, signal.SIGINT)  # a terminal's Ctrl-C reaches the whole process group
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "trials completed" in stderr and f"--resume {run}" in stderr
    wait_until(lambda: not processes_of(run), 30, "no process of the run left")
    done = learned(run)
    assert 2 <= len(done) < 6
    identity = identity_of(learned_scenario(run))
    store = MemoryStore(run / "store", identity)  # consistent: it opens
    assert list(store.state.learned) == done
    resumed = ilc("run", "--resume", run, env=ros_env)
    assert resumed.returncode == 0, resumed.stderr
    assert learned(run) == [1, 2, 3, 4, 5, 6]
    final = MemoryStore(run / "store", identity)
    reference = MemoryStore(tmp_path / "straight" / "store", identity)
    np.testing.assert_array_equal(final.memory(final.state.memory_in_force).values,
                                  reference.memory(reference.state.memory_in_force).values)
    assert [r.rms() for r in final.reports()] == [r.rms() for r in reference.reports()]


@pytest.mark.slow
@pytest.mark.parametrize("victim, options", [("sim_and_controller", []),
                                             ("learner", ["--learner-restarts", 0])])
def test_a_child_that_dies_stops_the_run_naming_it(victim, options, ros_env, tmp_path):
    """The simulator and controller cannot be started again in the middle of a trial; nor the
    learner when restarts are off."""
    run = tmp_path / "run"
    process = start_ilc("run", PARAMS / "oh_bien_suh_1988_two_link.yaml", "--trials", 20,
                        "--out", run, *options, env=ros_env)
    wait_until(lambda: learned(run) or process.poll() is not None, 300, "the first trial")
    os.kill(child_of(run, victim), signal.SIGKILL)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 1
    assert (f"process {victim} exited with status -9 (SIGKILL)" in stderr
            and f"{victim}.log" in stderr)
    assert f"go on with `ilc run --resume {run}`" in stderr
    wait_until(lambda: not processes_of(run), 30, "no process of the run left")


def child_of(run_directory, name):
    """The pid of the run's process ``name`` (learner, sim_and_controller, ...)."""
    return next(pid for pid in processes_of(run_directory)
                if f"/lib/{'ilc_learner' if name == 'learner' else 'ilc_bringup'}/{name} "
                in pathlib.Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " "))


@pytest.mark.slow
def test_a_learner_killed_mid_run_is_started_again_and_learns_what_an_uninterrupted_run_learns(
        ros_env, tmp_path):
    scenario = PARAMS / "oh_bien_suh_1988_two_link.yaml"
    straight = ilc("run", scenario, "--trials", 4, "--out", tmp_path / "straight", env=ros_env)
    assert straight.returncode == 0, straight.stderr
    run = tmp_path / "killed"
    process = start_ilc("run", scenario, "--trials", 4, "--out", run, env=ros_env)
    wait_until(lambda: learned(run) or process.poll() is not None, 300, "the first trial")
    os.kill(child_of(run, "learner"), signal.SIGKILL)
    _, stderr = process.communicate(timeout=300)
    assert process.returncode == 0, stderr
    restarts = [line for line in stderr.splitlines() if "starting it again" in line]
    assert len(restarts) == 1 and restarts[0].startswith(
        "ilc run: process learner exited with status -9 (SIGKILL)")
    assert "(restart 1 of 3)" in restarts[0] and "learner.log" in restarts[0]
    assert learned(run) == [1, 2, 3, 4]
    identity = identity_of(learned_scenario(run))
    final, reference = (MemoryStore(run / "store", identity),
                        MemoryStore(tmp_path / "straight" / "store", identity))
    assert final.state.memory_for == reference.state.memory_for
    for memory_id in reference.state.memories:  # every memory, bit for bit
        np.testing.assert_array_equal(final.memory(memory_id).values,
                                      reference.memory(memory_id).values)
    assert [r.action for r in final.reports()] == [r.action for r in reference.reports()]
    wait_until(lambda: not processes_of(run), 30, "no process of the run left")
