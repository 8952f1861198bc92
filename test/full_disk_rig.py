"""The children of test_full_disk.py, each run inside a mount namespace of its own with a small
tmpfs at DISK (ilc_test_support.run_on_small_disk): they fill that disk, do what a user or a node
does, free the space, and do it again. Each prints what it saw as one line ``RESULT <json>`` on
stdout; the test asserts on it and on the child's log (stderr). learning_cases (in
src/ilc_core/test) comes from the PYTHONPATH test_full_disk.py gives the child.

    python full_disk_rig.py learn-cli DISK BAGS     ilc learn, the store filling up during a commit
    python full_disk_rig.py controller DISK         a trial whose bag does not fit
    python full_disk_rig.py learner DISK BAGS OUTCOME   the learner node with its store on the
                                                        full disk (trial 2 announced complete,
                                                        or aborted)
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

from ilc_test_support import FILLER, ROOT, fill_disk, wait_until
from learning_cases import SHORT  # the 0.4 s quintic of the 1989 scenario

SCENARIO = ROOT / "params" / "deluca_paesano_ulivi_1989.yaml"


def result(**facts) -> None:
    print("RESULT " + json.dumps(facts), flush=True)


def ilc(*arguments) -> dict:
    run = subprocess.run([sys.executable, "-m", "ilc_core.cli", *map(str, arguments)],
                         capture_output=True, text=True)
    return {"returncode": run.returncode, "stdout": run.stdout, "stderr": run.stderr}


def files(directory: pathlib.Path) -> list:
    return sorted(str(path.relative_to(directory)) for path in directory.rglob("*")
                  if path.name != FILLER)


# ------------------------------------------------------------------ ilc learn
def learn_cli(disk: pathlib.Path, bags: pathlib.Path) -> None:
    from ilc_core.learning import MemoryStore
    from ilc_core.learning.admission import identity_of
    from ilc_core.scenario import load_scenario

    store = disk / "store"
    common = ["--params", SCENARIO, *[item for text in SHORT for item in ("--set", text)],
              "--store", store]
    trial = sorted(bags.glob("trial_*"))
    first = ilc("learn", trial[0], *common)
    # a few blocks free: the commit of trial 2 begins, and the disk fills up under it
    filler = fill_disk(disk, leave_bytes=4 * os.statvfs(disk).f_frsize)
    full = ilc("learn", *trial[1:], *common)
    reloaded = MemoryStore(store, identity_of(load_scenario([SCENARIO], SHORT)), create=False)
    held = {"learned": list(reloaded.state.learned),
            "memory_in_force": reloaded.state.memory_in_force,
            "memory_reads": reloaded.memory(reloaded.state.memory_in_force).trial_index,
            "files": files(store)}
    filler.unlink()
    freed = ilc("learn", *trial[1:], *common)
    state = MemoryStore(store, identity_of(load_scenario([SCENARIO], SHORT)), create=False).state
    result(first=first, full=full, held=held, freed=freed, learned=list(state.learned),
           memory_in_force=state.memory_in_force)


# ------------------------------------------------------------------ the controller
def controller(disk: pathlib.Path) -> None:
    import rclpy
    from ilc_controller.trial_loop import Phase
    from ilc_core.trial_bag import read_trial_bag
    import controller_rig as rig
    from ilc_test_support import SpinningExecutor
    from test_controller_on_simulator import SHORT_1989

    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    # room for the start of the bag only (it takes ~800 kB): the disk fills up while it is written
    filler = fill_disk(disk, leave_bytes=256 * 1024)
    # hears trial_finished; plays zeros
    learner = rig.MemoryServer(context, lambda trial_index, joints: None)
    sim, node = rig.make_pair(context, "deluca_1989", disk / "trials",
                              controller_overrides=dict(SHORT_1989, **{"trial.count": 3}))
    spinner = SpinningExecutor(context, sim, node, learner.node)
    try:
        wait_until(lambda: learner.finished, 60, "the first trial's announcement")
        (announced,) = learner.finished  # (the sequence of three stopped after the first)
        failed = {"trial": announced.trial_index, "outcome": announced.outcome,
                  "reason": announced.abort_reason, "bag_path": announced.bag_path,
                  "bag_exists": pathlib.Path(announced.bag_path).exists(),
                  "trials_to_run": node.trials_to_run, "idle": node.phase is Phase.IDLE,
                  "files": files(disk)}
        filler.unlink()
        again = rig.run_one_trial(node)  # ~/run_trial does the same: start_trial
        wait_until(lambda: len(learner.finished) == 2, 20, "the second announcement")
        record = read_trial_bag(again.bag_path)
        result(failed=failed, again={"trial": again.trial_index, "outcome": again.outcome,
                                     "bag_path": again.bag_path,
                                     "recorded": record.trial.n_samples,
                                     "heard": learner.finished[-1].outcome})
    finally:
        spinner.close()
        sim.close()
        for made in (node, sim, learner.node):
            made.destroy_node()
        context.try_shutdown()


# ------------------------------------------------------------------ the learner
def learner(disk: pathlib.Path, bags: pathlib.Path, outcome: str) -> None:
    import rclpy
    from ilc_msgs.msg import TrialFinished, TrialReport
    from ilc_msgs.srv import GetNextMemory, LearnFromBag
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from ilc_core.scenario import parse_override
    from ilc_formats.parameter_files import load_parameter_file
    from ilc_learner import learner_node
    from ilc_ros.qos import ANNOUNCE_QOS
    from ilc_test_support import SpinningExecutor

    learner_node.RETRY_PERIOD_SEC = 0.5  # retried every 0.5 s, not 5: the test waits for it
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    flat = dict(load_parameter_file(SCENARIO, "ilc_learner"),
                **dict(parse_override(text) for text in SHORT))
    flat.update({"store.directory": str(disk / "store"), "trial.directory": str(bags),
                 "service.wait_timeout": 1.0})
    node = learner_node.LearnerNode(context=context,
                                    parameter_overrides=[Parameter(name, value=value)
                                                         for name, value in flat.items()])
    probe = Node("probe_controller", context=context)
    announce = probe.create_publisher(TrialFinished, "trial_finished", ANNOUNCE_QOS)
    reports = []
    probe.create_subscription(TrialReport, "ilc_learner/trial_report", reports.append,
                              ANNOUNCE_QOS)
    clients = {"get_next_memory": probe.create_client(GetNextMemory,
                                                      "ilc_learner/get_next_memory"),
               "learn_from_bag": probe.create_client(LearnFromBag, "ilc_learner/learn_from_bag")}
    spinner = SpinningExecutor(context, node, probe)

    def call(name, **fields):
        client = clients[name]
        assert client.wait_for_service(timeout_sec=20.0), name
        future = client.call_async(client.srv_type.Request(**fields))
        wait_until(future.done, 60, f"{name} response")
        return future.result()

    def trial_done(k, aborted=False):
        wait_until(lambda: announce.get_subscription_count() > 0, 20,
                   "the learner's subscription")
        announce.publish(TrialFinished(trial_index=k, bag_path=str(bags / f"trial_{k:04d}"),
                                       joint_names=["joint2", "joint3"],
                                       abort_reason="by the test" if aborted else "",
                                       outcome=TrialFinished.OUTCOME_ABORTED if aborted else 0))

    def served(k):
        response = call("get_next_memory", trial_index=k, joint_names=["joint2", "joint3"])
        return {"success": response.success, "message": response.message,
                "memory": response.memory.trial_index}

    try:
        trial_done(1)
        wait_until(lambda: len(reports) == 1, 60, "trial 1's report")
        filler = fill_disk(disk)
        trial_done(2, aborted=outcome == "aborted")
        held = {"served": served(3), "learned": list(node.session.store.state.learned),
                "memory_in_force": node.session.store.state.memory_in_force,
                "reports": len(reports)}
        # trial 3 asked for meanwhile: held back behind trial 2, never learned before it
        later = call("learn_from_bag", trial_index=3, bag_path=str(bags / "trial_0003"))
        held["learn_from_bag"] = {"success": later.success, "message": later.message}
        filler.unlink()
        wait_until(lambda: len(reports) == 3, 60, "trials 2 and 3 learned once space is freed")
        state = node.session.store.state
        actions = {TrialReport.ACTION_UPDATED: "updated",
                   TrialReport.ACTION_REJECTED: "rejected"}
        result(held=held,
               reports=[(r.trial_index, actions.get(r.action, r.action)) for r in reports],
               learned=list(state.learned), memory_in_force=state.memory_in_force,
               served=served(4))
    finally:
        spinner.close()
        node.destroy_node()
        probe.destroy_node()
        context.try_shutdown()


if __name__ == "__main__":
    case, disk, *rest = sys.argv[1:]
    {"learn-cli": learn_cli, "controller": controller, "learner": learner}[case](
        pathlib.Path(disk), *[pathlib.Path(text) if "/" in text else text for text in rest])
