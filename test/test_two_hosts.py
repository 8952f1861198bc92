"""A learner on another host (issue 18, trust under faults). The simulator and the controller
(composed) run in host A, the learner in host B: two network namespaces joined by a veth pair
(netns_rig), with discovery at ROS 2's defaults (no ROS_AUTOMATIC_DISCOVERY_RANGE, no
ROS_STATIC_PEERS), as on two lab machines; the file system is shared, as the trial directory must
be (docs/learner_on_another_host.md).

The run learns exactly what it learns on one host. A link that goes down mid-run, while the
controller asks for the next memory, and comes up again a few seconds later loses nothing: with
the fallback `ilc run` uses (wait, learner.timeout 600 s) the controller asks again until the
answer comes and the run goes on as if nothing had happened; with a learner.timeout shorter than
the cut it stops cleanly, the trial aborted with the reason and nothing played in its place, and
the learner notes it once the link is back.

Oh-Bien-Suh's two-link arm: 1 s trials of 401 samples, so that a run of five takes seconds.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import pathlib
import re
import time
from typing import Callable, Dict, List

import numpy as np
import pytest
import yaml

from ilc_bringup.processes import Children
from ilc_bringup.run_plan import RunPlan, plan_run
from ilc_core.learning import Action, MemoryStore
from ilc_core.learning.admission import identity_of
from ilc_core.trial_bag import bag_name, read_trial_bag
from ilc_core.trial_bag.integrity import load_metadata
from ilc_ros.ros_domain import claim_domain_id
from ilc_test_support import PARAMS, wait_until
from netns_rig import TwoHosts, netns_problem, network_names, two_hosts

pytestmark = pytest.mark.slow

SCENARIO = PARAMS / "oh_bien_suh_1988_two_link.yaml"
TRIALS = 5
# the link goes down once trial 2's bag is written: the controller asks for trial 3's memory
CUT_AFTER = 2
# "a few seconds": the shortest cut (the controller asks again every 2 s meanwhile)
CUT_SEC = 5.0
# learner.timeout of the run that stops: shorter than the cut, which lasts until it gives up
GIVE_UP_SEC = 4.0
BOUND_SEC = 300.0      # what a busy machine may take; never a pace
# bag_name(k, "complete"); an aborted trial's ends in _aborted
COMPLETE_BAG = re.compile(r"trial_(\d+)")


# ------------------------------------------------------------------ a run, and where it stands
@dataclasses.dataclass
class Run:
    plan: RunPlan
    scenario: object
    controller_file: pathlib.Path = None   # more controller parameters, after the run's own

    def learned(self) -> List[int]:
        try:
            return json.loads(
                (self.plan.store_directory / "store.json").read_text())["state"]["learned"]
        except (OSError, ValueError, KeyError):
            return []

    def complete_bags(self) -> List[int]:
        """The trials whose bag is complete (rosbag2 writes metadata.yaml last), aborted ones
        apart."""
        names = (COMPLETE_BAG.fullmatch(path.parent.name)
                 for path in self.plan.trial_directory.glob("*/metadata.yaml"))
        return sorted(int(name.group(1)) for name in names if name)

    def bag(self, k: int, outcome: str = "complete") -> pathlib.Path:
        return self.plan.trial_directory / bag_name(k, outcome)

    def store(self) -> MemoryStore:
        return MemoryStore(self.plan.store_directory, identity_of(self.scenario), create=False)

    def log(self, process: str) -> str:
        return (self.plan.log_directory / f"{process}.log").read_text(errors="replace")


def new_run(directory: pathlib.Path, controller: Dict = None) -> Run:
    """A run of the scenario as `ilc run` plans it; ``controller``: nested controller parameters
    applied after the run's own (params/run.yaml)."""
    plan, scenario = plan_run(directory, [SCENARIO], [], TRIALS, "composed", [PARAMS])
    plan.write()
    run = Run(plan, scenario)
    if controller:
        run.controller_file = plan.params_directory / "controller_test.yaml"
        run.controller_file.write_text(yaml.safe_dump(
            {"/**/ilc_controller": {"ros__parameters": controller}}))
    return run


def wait_for(children: Children, condition: Callable[[], bool], what: str) -> None:
    """``condition`` within BOUND_SEC; a process of the run that dies fails the wait with its
    log."""
    wait_until(lambda: children.check() or condition(), BOUND_SEC, what)


@contextlib.contextmanager
def running(run: Run, env: Dict[str, str], hosts: TwoHosts = None):
    """The learner (in host B), then the simulator and the controller (in host A): Children,
    stopped (SIGINT, newest first) on exit. Without ``hosts``: both on this machine, as the rest of
    the suite."""
    learner, composed = run.plan.processes()
    if run.controller_file is not None:
        composed = dataclasses.replace(composed, ros_arguments=[
            *composed.ros_arguments, "--params-file", str(run.controller_file)])
    if hosts is not None:
        learner, composed = hosts.b.runs(learner), hosts.a.runs(composed)
    with Children(run.plan.log_directory, env) as children:
        children.start(learner)
        # the learner is up first (the controller of the short-timeout run gives it 4 s to answer)
        wait_for(children, lambda: f"bags from {run.plan.trial_directory}" in run.log("learner"),
                 "the learner")
        children.start(composed)
        yield children


def committed_files(run: Run) -> Dict[str, bytes]:
    """Every file of the memories and reports the store's manifest names, by path: what a fault
    must never take away or change. (The law's own estimate is left out: each commit supersedes
    it.)"""
    store = run.store()
    paths = [path for memory_id in store.state.memories
             for path in store.memory_path(memory_id).rglob("*")]
    paths += [store.report_path(k) for k in store.state.learned]
    return {str(path): path.read_bytes() for path in sorted(paths) if path.is_file()}


def assert_still_there(committed: Dict[str, bytes], run: Run) -> None:
    """The files ``committed`` names are all there, bit for bit, and the store still names them."""
    assert committed, "nothing was committed before the cut"
    assert {path: pathlib.Path(path).read_bytes() for path in committed} == committed
    assert set(committed) <= set(committed_files(run))


MEMORY_CHOSEN = re.compile(r"^\[INFO\] \[(\d+)\.(\d+)\] \[ilc_controller\]: "
                           r"trial (\d+): playing memory", re.M)


def memory_chosen_at_ns(run: Run, k: int) -> int:
    """When the controller chose trial k's memory (its log line's stamp, the system clock)."""
    for match in MEMORY_CHOSEN.finditer(run.log("sim_and_controller")):
        if int(match.group(3)) == k:
            return int(match.group(1)) * 1_000_000_000 + int(match.group(2))
    raise AssertionError(f"the controller never chose a memory for trial {k}")


# ------------------------------------------------------------------ the cut
@dataclasses.dataclass(frozen=True)
class Cut:
    # the trial whose memory the controller was asking for across the down link
    waiting_for: int
    committed: Dict[str, bytes]     # the store's committed files when the link went down
    up_at_ns: int                   # the system clock just before the link came up again


def cut_the_link(hosts: TwoHosts, run: Run, children: Children, after: int,
                 stay_down: Callable[[int, float], bool]) -> Cut:
    """Once trial ``after``'s bag is written, the link goes down until the controller is asking for
    a memory it can only get across the link, and ``stay_down(that trial, monotonic time of the
    cut)`` says no longer; then up."""
    wait_for(children, lambda: after in run.complete_bags(), f"trial {after}'s bag")
    hosts.link_down()
    down_at = time.monotonic()
    assert not hosts.link_is_up()
    committed = committed_files(run)
    waiting = []

    def asking() -> bool:
        # Trial m + 1's memory is learned from trial m: while m is not learned (the bags read
        # first), the controller cannot have it, and the learner's answer, when it comes, has to
        # cross the link.
        m = max(run.complete_bags())
        if m not in run.learned():
            waiting[:] = [m + 1]
        return bool(waiting)

    wait_for(children, asking, "the controller asking for a memory across the down link")
    wait_for(children, lambda: stay_down(waiting[0], down_at), "the end of the cut")
    up_at_ns = time.time_ns()
    hosts.link_up()
    return Cut(waiting[0], committed, up_at_ns)


# ------------------------------------------------------------------ fixtures
@pytest.fixture
def hosts():
    with two_hosts() as made:
        yield made
    assert not {made.a.namespace, made.b.namespace} & set(network_names()), (
        "network namespaces left behind")


@pytest.fixture
def lab_env(ros_env):
    """The test's domain with discovery at ROS 2's defaults (SUBNET, no static peers): two lab
    machines."""
    env = dict(ros_env)
    for name in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY"):
        env.pop(name, None)
    return env


@pytest.fixture(scope="module")
def one_host(tmp_path_factory) -> Run:
    """The same run with every process on this machine, as the rest of the suite runs them."""
    if netns_problem():
        pytest.skip(netns_problem())   # nothing here can run: not the reference either
    with claim_domain_id() as domain_id:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
        run = new_run(tmp_path_factory.mktemp("one_host") / "run")
        with running(run, env) as children:
            wait_for(children, lambda: len(run.learned()) >= TRIALS,
                     f"{TRIALS} trials on one host")
    return run


def assert_learned_alike(run: Run, reference: Run, trials) -> None:
    """Trials ``trials`` learned exactly as ``reference`` learned them. Exactly, not within a
    tolerance: the simulator steps once per command (lockstep, simulation time), each trial is a
    function of the memory it plays alone, memories travel as float64 bit for bit and the update is
    deterministic; a network changes when things happen, never what happens."""
    ours, theirs = run.store(), reference.store()
    assert [ours.report(k).rms() for k in trials] == [theirs.report(k).rms() for k in trials]
    for k in trials:
        np.testing.assert_array_equal(ours.memory(ours.state.memory_for[k + 1]).values,
                                      theirs.memory(theirs.state.memory_for[k + 1]).values)


# ------------------------------------------------------------------ the tests
def test_a_learner_on_another_host_learns_exactly_as_on_one_host(hosts, lab_env, tmp_path,
                                                                 one_host):
    run = new_run(tmp_path / "run")
    with running(run, lab_env, hosts) as children:
        # each process is where it should be: the learner sees only B's lo and veth, the others
        # only A's
        assert children.running["learner"].pid in hosts.b.pids()
        assert children.running["sim_and_controller"].pid in hosts.a.pids()
        wait_for(children, lambda: len(run.learned()) >= TRIALS,
                 f"{TRIALS} trials across the link")
    reports = run.store().reports()
    assert [r.action for r in reports] == [Action.UPDATED] * TRIALS
    # it converges: a tenth of the first error after one update
    for joint in run.scenario.plant.joint_names:
        assert reports[-1].rms()[joint] < 0.1 * reports[0].rms()[joint], [r.rms() for r in reports]
    assert_learned_alike(run, one_host, range(1, TRIALS + 1))


def test_a_link_down_mid_run_delays_the_run_and_changes_nothing(hosts, lab_env, tmp_path,
                                                                one_host):
    """learner.fallback wait with `ilc run`'s 600 s: the controller asks again every 2 s while the
    learner is silent, the learner's trial announcement (reliable, kept) crosses once the link is
    back, and so does its answer; the participants' lease (Fast DDS: 20 s) outlasts the cut, so no
    one is forgotten."""
    run = new_run(tmp_path / "run")
    with running(run, lab_env, hosts) as children:
        cut = cut_the_link(hosts, run, children, CUT_AFTER,
                           lambda k, down_at: time.monotonic() - down_at >= CUT_SEC)
        wait_for(children, lambda: len(run.learned()) >= TRIALS,
                 f"{TRIALS} trials after the cut")
    # the controller asked across the cut and got the memory once the link was back
    assert memory_chosen_at_ns(run, cut.waiting_for) > cut.up_at_ns
    # no committed memory lost or changed
    assert_still_there(cut.committed, run)
    # it went on as if nothing had happened: every trial learned, each as on one host
    store = run.store()
    assert [r.action for r in store.reports()] == [Action.UPDATED] * TRIALS
    assert_learned_alike(run, one_host, range(1, TRIALS + 1))
    # and each trial played the memory stored for it, from the service, no fallback, nothing stale
    assert run.complete_bags() == list(range(1, TRIALS + 1))
    assert not list(run.plan.trial_directory.glob("*_aborted*"))
    for k in range(1, TRIALS + 1):
        record = read_trial_bag(run.bag(k))
        assert record.custom_data["ilc.memory_status"] == "played", record.custom_data
        assert record.custom_data["ilc.learner_fallback"] == "none"
        assert record.custom_data["ilc.memory_reason"] == f"memory for trial {k} from the service"
        np.testing.assert_array_equal(record.memory.values,
                                      store.memory(store.state.memory_for[k]).values)
    # never an older memory served, even with a reason
    assert "get_next_memory(" not in run.log("learner")


def test_a_link_down_longer_than_the_learner_timeout_aborts_the_trial_and_loses_nothing(
        hosts, lab_env, tmp_path, one_host):
    """learner.timeout 4 s, fallback wait: the trial whose memory is asked for across the cut is
    aborted with the reason, nothing is played in its place, the sequence stops (someone should
    look), and once the link is back the learner learns the trial before it and notes the aborted
    one."""
    run = new_run(tmp_path / "run",
                  controller={"learner": {"timeout": GIVE_UP_SEC, "fallback": "wait"}})
    with running(run, lab_env, hosts) as children:
        # after trial 1: before the cut, only trial 1's memory is asked for, which the learner has
        # at once (nothing to learn first), so that no answer but the one across the cut comes near
        # the 4 s
        cut = cut_the_link(hosts, run, children, 1,
                           lambda k, _: (run.bag(k, "aborted") / "metadata.yaml").is_file())
        aborted = cut.waiting_for
        wait_for(children, lambda: aborted in run.learned(),
                 f"the learner noting trial {aborted}")
        children.check()   # the controller is still up, idle
    # its bag holds no sample (nothing was played without its memory), only what happened
    said = load_metadata(run.bag(aborted, "aborted"))["custom_data"]
    assert said["ilc.outcome"] == "aborted" and said["ilc.learner_fallback"] == "wait"
    assert (f"did not answer within {GIVE_UP_SEC:g} s (learner.fallback wait)"
            in said["ilc.abort_reason"])
    assert said["ilc.n_recorded"] == "0" and said["ilc.memory_status"] == "none"
    # and nothing after it: the sequence stopped
    assert run.complete_bags() == list(range(1, aborted))
    # (what the store held at the cut may be nothing yet: trial 1's announcement may still have
    # been on its way; what it holds now is checked below)
    assert {path: pathlib.Path(path).read_bytes() for path in cut.committed} == cut.committed
    store = run.store()
    assert list(store.state.learned) == list(range(1, aborted + 1))
    assert [r.action for r in store.reports()] == ([Action.UPDATED] * (aborted - 1)
                                                   + [Action.REJECTED])
    assert said["ilc.abort_reason"] in store.report(aborted).reason
    assert_learned_alike(run, one_host, range(1, aborted))
    # what was learned stays in force: the memory for the aborted trial, learned from the one
    # before
    np.testing.assert_array_equal(
        store.memory(store.state.memory_in_force).values,
        one_host.store().memory(one_host.store().state.memory_for[aborted]).values)
