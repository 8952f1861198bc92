"""Benchmark of the tuning walk-through (README "Tuning on your robot") on the engine.

Run (workspace sourced): python bench/bench_tuning.py   (about a minute)

The 1989 arm whose true J and D differ from Table 1 (plant.perturbation: J x [1.3, 0.75],
D x [0.8, 1.25]) with the paper's 16-bit resolver and 11-bit tachometer: record two trials (the
second carries the multisine), identify, design, learn 8 trials with the design. Each command's
time is printed against the baseline of the same run: `ilc simulate` of the paper's 12 trials on
the unperturbed arm. Then the error ratios: the paper's alpha = 0.25 after 12 trials, the design's
trial by trial on the perturbed arm (its trial 1 is the plain identification trial; the excitation
trial comes on top).
"""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = str(ROOT / "params" / "deluca_paesano_ulivi_1989.yaml")
TRUE_ARM = ["plant.perturbation.inertia_scale=[1.3,0.75]",
            "plant.perturbation.damping_scale=[0.8,1.25]",
            "plant.quantisation.position=9.587379924285257e-05",
            "plant.quantisation.velocity=0.00048828125"]


def sets(overrides) -> list:
    return [argument for override in overrides for argument in ("--set", override)]


def timed(label: str, arguments: list) -> tuple:
    start = time.perf_counter()
    done = subprocess.run(["ilc", *arguments], capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"{label} failed: {done.stderr.strip()}")
    print(f"{label:<48} {seconds:6.1f} s", flush=True)
    return seconds, done.stdout


def ratios(stdout: str) -> list:
    trials = json.loads(stdout)["trials"]
    first = trials[0]["rms"]
    return [max(trial["rms"][joint] / first[joint] for joint in first) for trial in trials]


def main() -> int:
    with tempfile.TemporaryDirectory() as scratch:
        work = pathlib.Path(scratch)
        baseline, paper = timed("baseline: ilc simulate, paper law, 12 trials", [
            "simulate", SCENARIO, "--trials", "12", "--json"])
        record, _ = timed("1 record 2 trials (ilc simulate --record)", [
            "simulate", SCENARIO, "--trials", "2", "--record", str(work / "bags"),
            *sets(TRUE_ARM + ["excitation.kind=multisine", "excitation.trials=[2]"])])
        identify, _ = timed("2 ilc identify --out", [
            "identify", str(work / "bags"), "--params", SCENARIO, "--out", str(work / "id.yaml")])
        design, _ = timed("3 ilc design (incl. its certificate)", [
            "design", "--params", SCENARIO, "--identified", str(work / "id.yaml"),
            "--out", str(work / "d.yaml")])
        learn, designed = timed("4 ilc simulate the design, 8 trials", [
            "simulate", str(work / "d.yaml"), "--trials", "8", "--json", *sets(TRUE_ARM)])
    total = record + identify + design
    print(f"\nrecord + identify + design: {total:.1f} s = {total / baseline:.2f} x the baseline "
          f"({baseline:.1f} s)")
    paper_ratios, design_ratios = ratios(paper), ratios(designed)
    print(f"paper, unperturbed arm: worst joint's RMS trial 12 / trial 1 = {paper_ratios[-1]:.4f}")
    print("design, perturbed arm:  " + ", ".join(
        f"trial {k}: {ratio:.4g}" for k, ratio in enumerate(design_ratios, start=1)))
    reached = next((k for k, ratio in enumerate(design_ratios, 1) if ratio <= paper_ratios[-1]),
                   None)
    hundred = next((k for k, ratio in enumerate(design_ratios, 1) if ratio <= 0.01), None)
    print(f"paper's ratio reached on design trial {reached} "
          f"(+1 excitation trial: {reached and reached + 1} trials); "
          f"100x on design trial {hundred} ({hundred and hundred + 1} trials; goal 8, aim 5)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
