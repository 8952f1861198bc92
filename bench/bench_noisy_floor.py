"""The noise floor over ROS on the PyBullet arm (issue 21): `ilc run` on the noisy 1989 scenario
(params/deluca_paesano_ulivi_1989_noisy.yaml, 40 trials, alpha = 0.25 and the paper's beta) with
the fixed gain and with a floor-reaching strategy, against the floor the engine predicts for the
same noise (``ilc_core.noise_floor.predict_floor``: the numpy model of the arm, not PyBullet).

Run (workspace sourced): python bench/bench_noisy_floor.py [--trials K] [--strategies ...]
(about 4 minutes a run on the 2-core machine)

Figures per joint:
- fixed gain: the predicted floor against the measured one, the quadratic mean of the RMS of the
  settled trials (from trial 25 on: the formula is a mean square), and their ratio (goal: within
  20 %);
- every strategy: the quadratic mean of the last 10 trials over the floor of the non-repeating
  part alone (goal for a floor-reaching strategy: at most 1.25);
- the learner's own estimate after the last trial (floor, non-repeating part with its 90 %
  interval), and the first trial it called at the floor.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import subprocess
import tempfile
import time

from ilc_core.scenario import load_scenario
from ilc_core.scenario.learning_run import scenario_floor
from ilc_ros.ros_domain import claim_domain_id

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "params" / "deluca_paesano_ulivi_1989_noisy.yaml"
SETTLED_FROM = 25


def quadratic_mean(values) -> float:
    values = list(values)
    return math.sqrt(sum(value * value for value in values) / len(values))


def run(strategy: str, trials: int, directory: pathlib.Path, env) -> dict:
    started = time.perf_counter()
    result = subprocess.run(["ilc", "run", str(SCENARIO), "--trials", str(trials), "--out",
                             str(directory / strategy), "--set", f"floor.strategy={strategy}",
                             "--json"], env=env, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"ilc run ({strategy}) failed ({result.returncode}):\n"
                         f"{result.stderr[-2000:]}")
    summary = json.loads(result.stdout)
    summary["wall_s"] = time.perf_counter() - started
    return summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--strategies", nargs="+", default=["fixed_gain", "decreasing_gain"])
    args = parser.parse_args()
    predicted = scenario_floor(load_scenario([SCENARIO]))
    floors = predicted.detail()
    work = pathlib.Path(tempfile.mkdtemp(prefix="bench_noisy_floor_"))
    with claim_domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        runs = {strategy: run(strategy, args.trials, work, env) for strategy in args.strategies}
    print(f"{SCENARIO.name}: {args.trials} trials of ilc run (composed) per strategy, "
          f"run directories in {work}")
    for strategy, summary in runs.items():
        trials = summary["trials"]
        print(f"\n{strategy} ({summary['wall_s']:.0f} s):")
        for joint in summary["joints"]:
            detail = floors[joint]
            settled = quadratic_mean(t["rms"][joint] for t in trials[SETTLED_FROM - 1:])
            last = quadratic_mean(t["rms"][joint] for t in trials[-10:])
            first_at = next((t["trial"] for t in trials
                             if t.get("at_floor", {}).get(joint)), None)
            line = (f"  {joint}: trials {SETTLED_FROM}-{len(trials)} {settled:.4g} rad, "
                    f"predicted floor {detail['predicted']:.4g} "
                    f"(x{detail['predicted'] / settled:.3f}); last 10 {last:.4g} = "
                    f"{last / detail['nonrepeating_alone']:.3f} x the non-repeating part alone "
                    f"({detail['nonrepeating_alone']:.4g})")
            estimate = summary.get("floor")
            if estimate is not None:
                low, high = estimate["nonrepeating_rms_interval"][joint]
                line += (f"; the learner's floor {estimate['floor_rms'][joint]:.4g} "
                         f"(non-repeating {estimate['nonrepeating_rms'][joint]:.4g}, 90 % "
                         f"{low:.4g}..{high:.4g}), at it from trial {first_at}")
            print(line)
        actions = [t["action"] for t in trials]
        print(f"  actions: {', '.join(f'{a} {actions.count(a)}' for a in sorted(set(actions)))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
