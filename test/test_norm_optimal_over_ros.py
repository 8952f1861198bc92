"""Norm-optimal ILC over ROS, like every other law: `ilc run` on the PyBullet 1989 arm with
`law.type: norm_optimal` and `norm_optimal_constrained`, certified by the learner, its memory from
the store; `norm_optimal_coupled` on the PyBullet two-link arm against the same law per joint. The
figures of the README's law table (3 trials each; the engine's in the comments)."""

import json
import subprocess

import numpy as np
import pytest

from ilc_core.learning import MemoryStore
from ilc_core.learning.admission import identity_of
from ilc_bringup.run_plan import learned_scenario
from ilc_test_support import PARAMS

SCENARIO = PARAMS / "deluca_paesano_ulivi_1989.yaml"
# |v| <= 0.65 of the unconstrained memory's peak (docs/papers.md), in N m
MAX_ABS = {"joint2": 102.0, "joint3": 68.0}


def ilc_run(run, *overrides, env, scenario=SCENARIO, model="nominal"):
    arguments = ["ilc", "run", str(scenario), "--trials", "3", "--out", str(run), "--json"]
    for override in (f"law.model={model}",) + overrides:
        arguments += ["--set", override]
    result = subprocess.run(arguments, env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def ratios(summary):
    first, last = summary["trials"][0]["rms"], summary["trials"][-1]["rms"]
    return {joint: last[joint] / first[joint] for joint in summary["joints"]}


@pytest.mark.slow
def test_norm_optimal_learns_a_hundredfold_in_two_updates_over_ros(ros_env, tmp_path):
    summary = ilc_run(tmp_path / "run", "law.type=norm_optimal", env=ros_env)
    assert summary["law"] == "norm_optimal"
    # measured: 0.0031 / 0.00093 (the engine: 0.0031 / 0.00093)
    assert all(ratio < 0.01 for ratio in ratios(summary).values()), ratios(summary)
    assert all(t["action"] == "updated" and t["verdict"] == "converges_monotonically"
               for t in summary["trials"])


@pytest.mark.slow
def test_constrained_norm_optimal_keeps_its_memory_bound_over_ros(ros_env, tmp_path):
    run = tmp_path / "run"
    summary = ilc_run(run, "law.type=norm_optimal_constrained",
                      f"law.max_abs=[{MAX_ABS['joint2']},{MAX_ABS['joint3']}]", env=ros_env)
    store = MemoryStore(run / "store", identity_of(learned_scenario(run)))
    assert len(store.state.memories) >= 1 and store.state.memory_in_force != 0
    for memory_id in store.state.memories:  # every memory the store keeps, the last among them
        memory = store.memory(memory_id)
        for column, joint in enumerate(memory.joint_names):
            assert np.max(np.abs(memory.values[:, column])) <= MAX_ABS[joint] * (1 + 1e-9)
    # settled at the bound's optimum by trial 2: measured 0.131 / 0.206 of trial 1 (the engine:
    # 0.124 / 0.205; the PyBullet arm is not the numpy model)
    settled = ratios(summary)
    assert 0.08 < settled["joint2"] < 0.2 and 0.15 < settled["joint3"] < 0.3, settled
    rms = [t["rms"] for t in summary["trials"]]
    assert all(abs(rms[2][joint] - rms[1][joint]) < 0.02 * rms[1][joint]
               for joint in summary["joints"])


@pytest.mark.slow
def test_the_coupled_law_beats_the_same_law_per_joint_on_the_two_link_arm_over_ros(
        ros_env, tmp_path):
    def run(coupling):
        return ilc_run(tmp_path / coupling, "law.type=norm_optimal_coupled",
                       f"law.coupling={coupling}", "law.relative_r=1.0e-6", env=ros_env,
                       scenario=PARAMS / "oh_bien_suh_1988_two_link.yaml",
                       model="linearised_modeled")

    def norm(trial):
        return sum(value ** 2 for value in trial["rms"].values()) ** 0.5

    coupled, per_joint = run("coupled"), run("per_joint")
    # the robot's PD closes the loop (robot oh_1988): the lifted MIMO test on its linearisation
    assert {t["verdict"] for t in coupled["trials"]} == {"converges_monotonically"}
    assert {t["verdict"] for t in per_joint["trials"]} == {"converges"}
    # measured: trial 3 at 0.0025 / 0.035 of trial 1 (coupled / per joint), 14x apart
    first, last = norm(coupled["trials"][0]), norm(coupled["trials"][-1])
    assert last < 0.01 * first
    assert last < 0.2 * norm(per_joint["trials"][-1])
