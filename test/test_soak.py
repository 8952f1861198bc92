"""The soak, shortened for CI: bench/soak.py runs 32 trials of the two-link arm over ROS with the
retention policy on, and nothing grows per trial that should not; the 300-trial figures are
docs/reliability.md's (python bench/soak.py)."""

import os

import pytest

from ilc_test_support import run_json_script

pytestmark = pytest.mark.slow
TRIALS = 32


def test_a_long_run_keeps_its_files_threads_store_and_error_flat(ros_env, tmp_path):
    run, found = run_json_script("bench/soak.py", "--trials", TRIALS, "--no-pace",
                                 "--out", tmp_path / "run", env=dict(ros_env), timeout=1200)
    # 1: a bound broken; each is judged below
    assert run.returncode in (0, 1), run.stdout + run.stderr
    slopes = found["slopes"]
    for role in ("learner", "sim_and_controller"):
        assert slopes[f"{role} open files"] <= 0.05 and slopes[f"{role} threads"] <= 0.05, slopes
        # 32 trials are few for a memory slope (allocator noise is ~1 MB): the 300-trial run's
        # bound is 64 kB
        assert slopes[f"{role} resident memory"] <= 256.0, slopes
    assert slopes["store size"] <= 16.0 and slopes["trial directory size"] <= 64.0, slopes
    assert found["above_floor"] <= 0.25 and abs(found["floor_drift"]) <= 0.10, found["rms"]
    # the retention policy (keep the last 5, every 50th, the best and the memory in force)
    assert len(found["memories_kept"]) <= 5 + 2 and len(found["bags_kept"]) <= 5 + 1, found
    assert found["memories_kept"][-1] == TRIALS + 1 or "held" in found["actions"]
    assert os.path.isdir(tmp_path / "run" / "plots")
