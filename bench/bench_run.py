"""Benchmark of the main job: `ilc run` on the default scenario (the 1989 arm, 12 trials of the 9 s
Fig. 5 trajectory) in both process layouts, against the same 12 trials without ROS measured in the
same run (`ilc simulate`, the engine's numpy model of the arm, and the 108 s the trials last).

Run (workspace sourced): python bench/bench_run.py [--trials K]   (about three minutes)

Figures: wall time of the whole run (start-up, trials, learning, plots), per trial, and the last
trial's RMS error over the first. The goal checked at the end: 12 trials composed under 75 s.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

from ilc_ros.ros_domain import claim_domain_id

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "params" / "deluca_paesano_ulivi_1989.yaml"
GOAL_SECONDS = 75.0


def timed(command, env):
    started = time.perf_counter()
    result = subprocess.run(command, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - started
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, command))} failed ({result.returncode}):\n"
                         f"{result.stderr[-2000:]}")
    return seconds, json.loads(result.stdout)


def ratio(summary):
    first, last = summary["trials"][0], summary["trials"][-1]
    return max(last["rms"][j] / first["rms"][j] for j in summary["joints"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=12)
    args = parser.parse_args()
    work = pathlib.Path(tempfile.mkdtemp(prefix="bench_run_"))
    with claim_domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        engine_seconds, engine = timed(["ilc", "simulate", SCENARIO, "--trials", str(args.trials),
                                        "--json"], env)
        rows = [("without ROS: ilc simulate (numpy model)", engine_seconds, engine)]
        for layout in ("composed", "separate"):
            seconds, summary = timed(["ilc", "run", SCENARIO, "--trials", str(args.trials),
                                      "--processes", layout, "--out", work / layout, "--json"],
                                     env)
            rows.append((f"ilc run --processes {layout}", seconds, summary))
    simulated = args.trials * engine["n_samples"] * engine["sample_period"]
    print(f"{args.trials} trials of the 1989 arm, {engine['n_samples']} samples each "
          f"({simulated:.0f} s simulated)")
    for name, seconds, summary in rows:
        print(f"  {name:44s} {seconds:7.1f} s  ({seconds / args.trials:5.2f} s a trial)  "
              f"rms last/first {ratio(summary):.3f}")
    composed = rows[1][1]
    print(f"goal: {args.trials} trials composed under {GOAL_SECONDS:g} s: "
          f"{'met' if composed < GOAL_SECONDS else 'NOT met'}")
    print(f"runs in {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
