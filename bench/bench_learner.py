"""Benchmark of the learner's update on the 9 s trial of the 1989 arm (22,501 samples), the trial
bag included: read the bag, align it to the scenario, certify, apply the law, commit the store.

Run (workspace sourced): python bench/bench_learner.py   (about a minute)

Figures, best of 5, against the 9 s the trial itself lasts and a baseline measured in the same run:
* reading the bag alone (ilc_core.trial_bag.read_trial_bag), the bulk of an update;
* the law's update alone (the engine on arrays, no I/O);
* one whole update (LearningSession.learn_bag: bag, alignment, certificate, law, atomic commit);
* the certificate of the law, computed once per law and then cached (the first update pays it).
The goal checked at the end: one whole update under 0.5 s.
"""

from __future__ import annotations

import importlib
import pathlib
import shutil
import sys
import tempfile
import time

from ilc_core.learning import LearningSession
from ilc_core.scenario import load_scenario
from ilc_core.trial_bag import read_trial_bag

ROOT = pathlib.Path(__file__).resolve().parents[1]
GOAL_SECONDS = 0.5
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
        print(f"{'reading the bag (baseline: the I/O alone)':48s} {read_seconds * 1e3:8.1f} ms")
        print(f"{'the law update alone (arrays in memory)':48s} {update_seconds * 1e3:8.1f} ms")
        print(f"{'one whole update (bag, align, certify, law, commit)':48s} "
              f"{whole_seconds * 1e3:8.1f} ms"
              f"   = {whole_seconds / trial_seconds * 100:.1f} % of the {trial_seconds:g} s trial")
        print(f"{'the certificate, once per law (first update)':48s} "
              f"{certificate_seconds * 1e3:8.1f} ms")
        verdict = "met" if whole_seconds < GOAL_SECONDS else "NOT met"
        print(f"goal: one update under {GOAL_SECONDS:g} s: {verdict}")
        return 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
