"""Several robots learn at once, each in its own namespace with its own controller and its own
learner (one learner per robot: docs/reliability.md says why), on one ROS domain. No memory
crosses robots: every trial of robot r played a memory of r's learner, bit for bit, and the two
robots' memories differ (their learners start from another RLS covariance), so a crossed memory
would show.

Oh-Bien-Suh's two-link arm: 1 s trials, so that four trials of two robots take seconds."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ilc_bringup.processes import Children
from ilc_bringup.run_plan import plan_run
from ilc_core.learning import MemoryStore
from ilc_core.learning.admission import identity_of
from ilc_core.trial_bag import bag_name, read_trial_bag
from ilc_test_support import PARAMS, wait_until

pytestmark = pytest.mark.slow
SCENARIO = PARAMS / "oh_bien_suh_1988_two_link.yaml"
TRIALS = 4
ROBOTS = {"arm1": [], "arm2": ["law.initial_covariance=1000.0"]}   # scenario overrides per robot


def learned(plan):
    try:
        return json.loads((plan.store_directory / "store.json").read_text())["state"]["learned"]
    except (OSError, ValueError, KeyError):
        return []


def test_two_namespaced_robots_learn_at_once_and_no_memory_crosses_them(ros_env, tmp_path):
    plans = {}
    for robot, overrides in ROBOTS.items():
        plan, scenario = plan_run(tmp_path / robot, [SCENARIO], overrides, TRIALS, "composed",
                                  [PARAMS])
        plan.write()
        plans[robot] = (plan, scenario)
    with Children(tmp_path / "logs", ros_env) as children:
        for robot, (plan, _) in plans.items():
            for spec in plan.processes():
                children.start(spec.in_namespace(robot))
        wait_until(lambda: children.check() or all(len(learned(plan)) >= TRIALS
                                                   for plan, _ in plans.values()),
                   600, "both robots' trials")
    final = {}
    for robot, (plan, scenario) in plans.items():
        store = MemoryStore(plan.store_directory, identity_of(scenario), create=False)
        reports = store.reports()
        assert [r.action.value for r in reports] == ["updated"] * TRIALS, (
            [r.reason for r in reports])
        rms = [np.sqrt(np.mean(np.square(r.rms_error))) for r in reports]
        assert rms[-1] < 0.2 * rms[0], rms
        for k in range(1, TRIALS + 1):
            record = read_trial_bag(plan.trial_directory / bag_name(k))
            provenance = record.memory.provenance
            if k > 1:  # trial 1 plays zeros: nobody's
                assert provenance.learner == f"/{robot}/ilc_learner", provenance
                np.testing.assert_array_equal(record.memory.values, store.memory(k).values)
            assert f"/{robot}/ilc_controller" == record.custom_data["ilc.node"]
        final[robot] = store.memory(TRIALS + 1).values
        # the store says whose it is: its memories name the robot's learner, its bags the robot's
        # trials
        assert store.memory(TRIALS + 1).provenance.learner == f"/{robot}/ilc_learner"
    assert not np.array_equal(final["arm1"], final["arm2"])  # a crossed memory would be seen
