"""Benchmark of the main job: `ilc run` on the default scenario (the 1989 arm, 12 trials of the 9 s
Fig. 5 trajectory) in both process layouts, against baselines measured in the same run: 12 x the
direct trial (PyBullet and the PD with no ROS: bench_controller.direct, the physics' own pace),
and the same 12 trials on the engine's numpy model (`ilc simulate`).

Run (workspace sourced): python bench/bench_run.py [--trials K] [--layouts composed separate]
(several minutes)

Figures: wall time of the whole run (start-up, trials, learning, plots), per trial, the ratio to
K x the direct trial, and the last trial's RMS error over the first. The goals (issue 19):
composed <= 1.5 x the direct physics, separate <= 3 x.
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
GOALS = {"composed": 1.5, "separate": 3.0}  # x K direct trials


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
    parser.add_argument("--layouts", nargs="+", default=list(GOALS), choices=list(GOALS))
    args = parser.parse_args()
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    from bench_controller import direct
    # the physics' own pace: the best of three direct trials, times K
    direct_seconds = args.trials * min(direct("deluca_1989")["loop_wall_s"] for _ in range(3))
    work = pathlib.Path(tempfile.mkdtemp(prefix="bench_run_"))
    with claim_domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        engine_seconds, engine = timed(["ilc", "simulate", SCENARIO, "--trials", str(args.trials),
                                        "--json"], env)
        rows = [("without ROS: ilc simulate (numpy model)", engine_seconds, engine)]
        for layout in args.layouts:
            seconds, summary = timed(["ilc", "run", SCENARIO, "--trials", str(args.trials),
                                      "--processes", layout, "--out", work / layout, "--json"],
                                     env)
            rows.append((f"ilc run --processes {layout}", seconds, summary))
    simulated = args.trials * engine["n_samples"] * engine["sample_period"]
    print(f"{args.trials} trials of the 1989 arm, {engine['n_samples']} samples each "
          f"({simulated:.0f} s simulated)")
    print(f"  {'baseline: ' + str(args.trials) + ' x the direct trial (no ROS)':44s} "
          f"{direct_seconds:7.1f} s  ({direct_seconds / args.trials:5.2f} s a trial)")
    for name, seconds, summary in rows:
        print(f"  {name:44s} {seconds:7.1f} s  ({seconds / args.trials:5.2f} s a trial)  "
              f"{seconds / direct_seconds:5.2f} x direct  rms last/first {ratio(summary):.3f}")
    for layout, (_, seconds, _) in zip(args.layouts, rows[1:]):
        goal, achieved = GOALS[layout], seconds / direct_seconds
        print(f"goal: {layout} <= {goal:g} x the direct physics: {achieved:.2f} "
              f"{'met' if achieved <= goal else 'NOT met'}")
    print(f"runs in {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
