#!/usr/bin/env python3
"""How many robots this machine serves: N two-link arms at once, each in its own namespace with its
own simulator+controller process and its own learner, on one ROS domain.

    python bench/bench_robots.py [--robots 1,2,3,4] [--trials 6]

Per N it prints the learners' time per update (from their stores' reports: read the bag, certify,
learn, commit) against the trial's own length (1 s of robot time), the wall time per trial, and
whether every update was shorter than the trial: the learner keeps up with a robot in real time
when it is. The baseline is N = 1, measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import tempfile
import time

import numpy as np

from ilc_bringup.processes import Children
from ilc_bringup.run_plan import plan_run
from ilc_ros.ros_domain import claim_domain_id

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "params" / "oh_bien_suh_1988_two_link.yaml"


def learned(plan) -> int:
    try:
        return len(json.loads(
            (plan.store_directory / "store.json").read_text())["state"]["learned"])
    except (OSError, ValueError, KeyError):
        return 0


def run_robots(count: int, trials: int, work: pathlib.Path, env: dict) -> dict:
    plans = []
    for index in range(1, count + 1):
        plan, scenario = plan_run(work / f"arm{index}", [SCENARIO], [], trials, "composed",
                                  [ROOT / "params"])
        plan.write()
        plans.append(plan)
    trial_seconds = scenario.plant.reference.n_samples * scenario.plant.sample_period
    began = time.monotonic()
    with Children(work / "logs", env) as children:
        for index, plan in enumerate(plans, start=1):
            for spec in plan.processes():
                children.start(spec.in_namespace(f"arm{index}"))
        while not all(learned(plan) >= trials for plan in plans):
            children.check()
            if time.monotonic() - began > 300 + 60 * trials * count:
                raise RuntimeError(f"{count} robots: not done in time; logs in {work / 'logs'}")
            time.sleep(0.2)
    wall = time.monotonic() - began
    # the reports after the first ([1:])
    updates = [json.loads(path.read_text())["update_seconds"] for plan in plans
               for path in sorted((plan.store_directory / "reports").glob("trial_*.json"))[1:]]
    return {"robots": count, "trial_s": trial_seconds, "wall_per_trial_s": wall / trials,
            "update_mean_s": float(np.mean(updates)), "update_max_s": float(np.max(updates))}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", default="1,2,3,4")
    parser.add_argument("--trials", type=int, default=6)
    args = parser.parse_args(argv)
    rows = []
    with claim_domain_id() as domain_id:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        for count in (int(n) for n in args.robots.split(",")):
            with tempfile.TemporaryDirectory(prefix="ilc_robots_") as work:
                rows.append(run_robots(count, args.trials, pathlib.Path(work), env))
    base = rows[0]
    print(f"{args.trials} trials of {SCENARIO.stem} per robot, one learner per robot, "
          f"{os.cpu_count()} cores")
    print(f"{'robots':>6} {'update mean':>12} {'update max':>11} "
          f"{'x N=' + str(base['robots']):>8} "
          f"{'trial':>7} {'wall/trial':>11} {'every update < trial':>21}")
    served = 0
    for row in rows:
        fits = row["update_max_s"] < row["trial_s"]
        served = row["robots"] if fits else served
        print(f"{row['robots']:>6} {row['update_mean_s']:>11.3f}s {row['update_max_s']:>10.3f}s "
              f"{row['update_mean_s'] / base['update_mean_s']:>8.2f} {row['trial_s']:>6.2f}s "
              f"{row['wall_per_trial_s']:>10.2f}s {'yes' if fits else 'no':>21}")
    print(f"robots served with every update shorter than the trial: {served} (of those tried)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
