"""A full disk (issue 18, trust under faults): the trial directory and the store on a small tmpfs
in a mount namespace of each test's own (full_disk_rig.py runs there). ``ilc learn``, the
controller and the learner each stop or hold with one clear line and no traceback; the store keeps
its last committed memory; once space is freed the run goes on."""

import json
import os
import pathlib
import sys

import pytest
from ilc_msgs.msg import TrialFinished

from full_disk_rig import SCENARIO, SHORT
from ilc_test_support import ROOT, run_on_small_disk

RIG = pathlib.Path(__file__).resolve().parent / "full_disk_rig.py"
# where the rig's learning_cases lives: pytest.ini's pythonpath is not the child's
CASES = ROOT / "src" / "ilc_core" / "test"


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """Three trials of the short 1989 scenario as the controller records them (on the ordinary
    disk)."""
    from ilc_core.cli import main
    directory = tmp_path_factory.mktemp("trials")
    assert main(["simulate", str(SCENARIO), "--trials", "3", "--record", str(directory),
                 *[item for text in SHORT for item in ("--set", text)]]) == 0
    return directory


def in_namespace(tmp_path, case, *arguments, env=None, size="400k"):
    """(what the rig saw, its log): ``case`` of full_disk_rig.py with a tmpfs of ``size`` at
    tmp_path/disk."""
    disk = tmp_path / "disk"
    child_env = dict(os.environ if env is None else env)
    child_env["PYTHONPATH"] = os.pathsep.join(
        filter(None, [child_env.get("PYTHONPATH"), str(CASES)]))
    run = run_on_small_disk(disk, size, [sys.executable, RIG, case, disk, *arguments],
                            env=child_env, timeout=180)
    lines = [line for line in run.stdout.splitlines() if line.startswith("RESULT ")]
    assert run.returncode == 0 and lines, (f"{case} failed ({run.returncode}):\n{run.stdout}\n"
                                           f"{run.stderr}")
    return json.loads(lines[-1][len("RESULT "):]), run.stderr, disk


def test_ilc_learn_on_a_full_store_says_so_in_one_line_and_learns_on_once_space_is_freed(
        tmp_path, bags):
    seen, _, disk = in_namespace(tmp_path, "learn-cli", bags)
    assert seen["first"]["returncode"] == 0, seen["first"]
    full = seen["full"]
    assert full["returncode"] == 2
    assert full["stderr"].splitlines() == [
        f"ilc learn: error: {bags / 'trial_0002'}: not learned: memory store {disk / 'store'}: "
        f"cannot write {disk / 'store/memories/memory_0003'} (No space left on device); "
        "the last committed state is unchanged"]
    assert "Traceback" not in full["stdout"] + full["stderr"]
    # the header stays
    assert full["stdout"].splitlines()[0].endswith("(next trial 2); tracking error in rad")
    # the store keeps its last committed memory, and nothing of the failed commit
    assert seen["held"]["learned"] == [1] and seen["held"]["memory_in_force"] == 2
    assert seen["held"]["memory_reads"] == 2
    assert not [name for name in seen["held"]["files"]
                if "memory_0003" in name or "trial_0002" in name]
    # space freed: the remaining bags are learned from where the store stood
    freed = seen["freed"]
    assert freed["returncode"] == 0, freed["stderr"]
    # the table's rows, not the last line's verdict ("2 of 2 bag(s) learned from ...")
    rows = [words for words in map(str.split, freed["stdout"].splitlines())
            if words and words[0].isdigit() and words[1:2] != ["of"]]
    assert [(row[0], row[5]) for row in rows] == [("2", "updated"), ("3", "updated")]
    assert seen["learned"] == [1, 2, 3] and seen["memory_in_force"] == 4


def test_a_bag_that_does_not_fit_is_announced_aborted_with_the_reason_and_the_next_trial_runs(
        tmp_path, ros_env):
    seen, log, disk = in_namespace(tmp_path, "controller", env=ros_env, size="3m")
    failed = seen["failed"]
    bag = str(disk / "trials" / "trial_0001")
    assert failed["outcome"] == TrialFinished.OUTCOME_ABORTED and failed["trial"] == 1
    assert failed["reason"] == (f"the trial's bag could not be written ({bag}: "
                                "No space left on device)")
    assert failed["bag_path"] == bag and not failed["bag_exists"]  # the partial bag is gone
    assert failed["files"] == ["trials"]
    # the sequence of three stopped: someone should look
    assert failed["trials_to_run"] == 0 and failed["idle"]
    errors = [line for line in log.splitlines() if "[ERROR]" in line]
    assert len(errors) == 1 and errors[0].endswith(
        f"trial 1: the trial's bag could not be written ({bag}: No space left on device); "
        "the trial sequence stops (free space, then ~/run_trial)"), log
    assert "Traceback" not in log
    # space freed: the next trial is recorded and announced as usual
    again = seen["again"]
    assert again["trial"] == 2 and again["outcome"] == TrialFinished.OUTCOME_COMPLETE
    assert (again["bag_path"] == str(disk / "trials" / "trial_0002")
            and again["recorded"] == 1001)
    assert again["heard"] == TrialFinished.OUTCOME_COMPLETE


@pytest.mark.parametrize("outcome", ["complete", "aborted"])
def test_a_learner_on_a_full_store_holds_the_memory_in_force_and_goes_on_once_space_is_free(
        tmp_path, bags, ros_env, outcome):
    """Trial 2 (complete: learned; aborted: recorded as rejected) cannot be committed: the memory
    in force stays, trial 3 is held back behind it, and both are taken in order once space is
    freed."""
    seen, log, disk = in_namespace(tmp_path, "learner", bags, outcome, env=ros_env)
    store = disk / "store"
    # the first write
    written = "memories/memory_0003" if outcome == "complete" else "reports/trial_0002.json"
    refusal = (f"memory store {store}: cannot write {store / written} (No space left on device); "
               "the last committed state is unchanged")
    held = seen["held"]
    assert held["learned"] == [1] and held["memory_in_force"] == 2 and held["reports"] == 1
    assert held["served"] == {"success": True, "memory": 2, "message": (
        "no memory for trial 3 yet: trial 2 has not been learned (the latest learned is trial 1); "
        "serving the memory in force, the memory learned for trial 2 (the memory store could not "
        f"take trial 2: {refusal})")}
    assert held["learn_from_bag"] == {"success": False, "message": (
        f"not learned yet: the memory store could not take trial 2: {refusal}")}
    done = "learned" if outcome == "complete" else "recorded as rejected"
    errors = [line for line in log.splitlines() if "[ERROR]" in line]
    assert len(errors) == 1 and errors[0].endswith(
        f"trial 2 not {done}: {refusal}; the memory learned for trial 2 stays in force, and "
        f"trial 2 is {done} once the store can be written (free space; tried every 0.5 s and "
        "before the next trial)"), log
    assert "Traceback" not in log
    # space freed: trial 2, then trial 3 (held back behind it), in order
    assert seen["reports"] == [[1, "updated"],
                               [2, "updated" if outcome == "complete" else "rejected"],
                               [3, "updated"]]
    assert seen["learned"] == [1, 2, 3] and seen["memory_in_force"] == 4
    assert seen["served"] == {"success": True, "memory": 4, "message": ""}
