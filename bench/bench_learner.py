"""Benchmark of the learner's update on the 9 s trial of the 1989 arm (22,501 samples), the trial
bag included: read the bag, align it to the scenario, certify, apply the law, commit the store.

Run (workspace sourced): python bench/bench_learner.py   (about a minute)

Figures, best of 5, against the 9 s the trial itself lasts and a baseline measured in the same run:
* the baseline: the no-ROS direct trial of the 1989 arm, timed by the very code of
  ``bench_controller.py --setups direct`` (the controller's TrialLoop on the simulator); without
  ilc_controller installed, the cheaper numpy simulation of the trial (ilc_core.simulation), and
  the figures say so;
* writing the trial's bag (ilc_core.trial_bag.write_trial_bag, the bulk writer of our bags), and
  once through rosbags message by message for comparison;
* reading the bag alone (ilc_core.trial_bag.read_trial_bag: the bulk reader of our sealed bags),
  and once through rosbags' general path for comparison;
* the law's update alone (the engine on arrays, no I/O);
* one whole update (LearningSession.learn_bag: bag, alignment, certificate, law, atomic commit);
* the certificate of the law, computed once per law and then cached (the first update pays it).
The goals printed at the end: the bag written, and one whole update (its bag read included), each
in at most 0.1 of the baseline's time; and one whole update under 0.5 s. Figures only: nothing
here fails on pace.
"""

from __future__ import annotations

import importlib
import pathlib
import shutil
import sys
import tempfile
import time
from unittest import mock

from ilc_core.learning import LearningSession
from ilc_core.scenario import load_scenario
from ilc_core.trial_bag import read_trial_bag, write_trial_bag
from ilc_core.trial_bag import mcap_bulk

ROOT = pathlib.Path(__file__).resolve().parents[1]
GOAL_SECONDS = 0.5
GOAL_RATIO = 0.1   # of the direct trial's time: writing the bag, and one whole update
REPEATS = 5


def import_learning_cases():
    """Import ilc_core's test helper module learning_cases (the 1989 scenario, trial, bag).

    The module lives in src/ilc_core/test, which is not installed with the package, so the
    benchmark puts that directory on sys.path to measure the very cases the tests use.
    """
    sys.path.insert(0, str(ROOT / "src" / "ilc_core" / "test"))
    return importlib.import_module("learning_cases")


learning_cases = import_learning_cases()
SCENARIO_1989 = learning_cases.SCENARIO_1989
simulated = learning_cases.simulated
write_bag = learning_cases.write_bag


def best(function, repeats=REPEATS):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def baseline_seconds(scenario, memory):
    """(seconds, what) of the baseline trial: bench_controller's no-ROS direct trial of the 1989
    arm when ilc_controller is installed, else the numpy simulation of the same trial."""
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import bench_controller
    except ImportError as error:  # a pip install of ilc_core alone
        started = time.perf_counter()
        simulated(scenario, memory, 1)
        return (time.perf_counter() - started,
                f"the numpy simulation of the trial (no ilc_controller: {error})")
    return (bench_controller.direct("deluca_1989")["loop_wall_s"],
            "the no-ROS direct trial (bench_controller --setups direct)")


def general_read(bag):
    """The bag read through rosbags only, as bags of other writers are."""
    with mock.patch.object(mcap_bulk.BulkMcapReader, "open", return_value=None):
        return read_trial_bag(bag)


def main() -> int:
    scenario = load_scenario([SCENARIO_1989])
    trial_seconds = (scenario.plant.reference.n_samples - 1) * scenario.plant.sample_period
    work = pathlib.Path(tempfile.mkdtemp(prefix="bench_learner_"))
    try:
        first = LearningSession(scenario, work / "warm")
        memory = first.memory_for(1).memory
        trial = simulated(scenario, memory, 1)
        bag = write_bag(work / "bags", trial, memory)
        print(f"1989 arm, Fig. 5 trial: {trial.n_samples} samples, {trial_seconds:g} s; bag {bag}")
        baseline, what = baseline_seconds(scenario, memory)
        print(f"baseline: {what}: {baseline:.3f} s")
        recording = learning_cases.recording_of(trial, memory)
        writes = iter(range(REPEATS + 1))
        write_seconds = best(lambda: write_trial_bag(work / f"write_{next(writes)}" / "trial_0001",
                                                     recording))
        per_message = best(lambda: write_trial_bag(work / "per_message" / "trial_0001",
                                                   recording, bulk=False), repeats=1)
        general_seconds = best(lambda: general_read(bag), repeats=1)
        read_seconds = best(lambda: read_trial_bag(bag))
        update_seconds = best(lambda: scenario.law.update(trial, memory))
        whole, certificates = [], []
        for repeat in range(REPEATS):
            session = LearningSession(load_scenario([SCENARIO_1989]), work / f"store_{repeat}")
            started = time.perf_counter()
            session.certificate(0)  # cached in a running learner: computed once per law
            certificates.append(time.perf_counter() - started)
            started = time.perf_counter()
            report = session.learn_bag(bag, trial_index=1)
            whole.append(time.perf_counter() - started)
            assert report.action.value == "updated", report.reason
        whole_seconds, certificate_seconds = min(whole), min(certificates)
        print(f"{'writing the bag (bulk)':48s} {write_seconds * 1e3:8.1f} ms"
              f"   = {write_seconds / baseline:.3f} x the baseline")
        print(f"{'writing it through rosbags message by message':48s} "
              f"{per_message * 1e3:8.1f} ms   = {per_message / baseline:.3f} x the baseline")
        print(f"{'reading the bag (bulk; the I/O alone)':48s} {read_seconds * 1e3:8.1f} ms"
              f"   = {read_seconds / baseline:.3f} x the baseline")
        print(f"{'reading it through rosbags (the general path)':48s} "
              f"{general_seconds * 1e3:8.1f} ms   = {general_seconds / baseline:.3f} x the "
              "baseline")
        print(f"{'the law update alone (arrays in memory)':48s} {update_seconds * 1e3:8.1f} ms")
        print(f"{'one whole update (bag, align, certify, law, commit)':48s} "
              f"{whole_seconds * 1e3:8.1f} ms"
              f"   = {whole_seconds / trial_seconds * 100:.1f} % of the {trial_seconds:g} s trial"
              f", {whole_seconds / baseline:.3f} x the baseline")
        print(f"{'the certificate, once per law (first update)':48s} "
              f"{certificate_seconds * 1e3:8.1f} ms")
        for goal, seconds in (("the bag written", write_seconds),
                              ("one whole update, its bag read included", whole_seconds)):
            verdict = "met" if seconds <= GOAL_RATIO * baseline else "NOT met"
            print(f"goal: {goal} in <= {GOAL_RATIO:g} x the baseline: "
                  f"{seconds / baseline:.3f}: {verdict}")
        verdict = "met" if whole_seconds < GOAL_SECONDS else "NOT met"
        print(f"goal: one update under {GOAL_SECONDS:g} s: {verdict}")
        return 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
