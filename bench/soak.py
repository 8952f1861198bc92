#!/usr/bin/env python3
"""Soak: a long learning run over ROS, and whether anything grows that should not.

    python bench/soak.py [--trials 300] [--scenario params/oh_bien_suh_1988_two_link.yaml]
                         [--json FILE]

Runs ``ilc run`` (the simulator and the controller composed, the learner in its own process) for
many trials of a short scenario, with the retention policy on (keep the last 5 memories and bags,
every 50th, the best), and samples the learner's and the composed process's resident memory, open
file descriptors and threads every half second from /proc. Per trial: the learner's time per update
and the error, from the store's reports; the sizes of the store and of the trial directory.

It prints each quantity's slope per trial, fitted over the trials after the first fifth (start-up
and the first memories are not a leak), against a bound, and whether the error stays at its floor
once converged (the last quarter's RMS against the second quarter's). Exit 1 when a bound is
broken.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
DEFAULT_SCENARIO = ROOT / "params" / "oh_bien_suh_1988_two_link.yaml"
RETENTION = {"retention.keep_last": 5, "retention.keep_every": 50, "retention.prune_bags": True}
PROCESSES = {"learner": "lib/ilc_learner/learner",
             "sim_and_controller": "lib/ilc_bringup/sim_and_controller"}


@dataclasses.dataclass(frozen=True)
class Bound:
    """A slope per trial that must stay at or below ``limit`` (in ``unit`` per trial)."""

    name: str
    unit: str
    limit: float


# What may grow per trial: the manifest and one report (a few kB) in the store; nothing else.
BOUNDS = (Bound("learner resident memory", "kB", 64.0), Bound("learner open files", "fds", 0.05),
          Bound("learner threads", "threads", 0.05),
          Bound("sim_and_controller resident memory", "kB", 64.0),
          Bound("sim_and_controller open files", "fds", 0.05),
          Bound("sim_and_controller threads", "threads", 0.05),
          Bound("learner update time", "ms", 2.0), Bound("store size", "kB", 16.0),
          Bound("trial directory size", "kB", 64.0))
# Medians, so that a spike the guard rolls back does not count as the floor moving
AT_FLOOR = 0.25     # the last quarter's median RMS within 25 % of the best trial's
FLOOR_DRIFT = 0.10  # and within 10 % of the third quarter's median


def _status(pid: int) -> Optional[Dict[str, float]]:
    try:
        fields = dict(line.split(":", 1)
                      for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines())
        return {"rss_kb": float(fields["VmRSS"].split()[0]), "threads": float(fields["Threads"]),
                "fds": float(len(os.listdir(f"/proc/{pid}/fd")))}
    except (OSError, KeyError, ValueError):
        return None


def _find(run_directory: pathlib.Path) -> Dict[str, int]:
    """The run's processes by role, from their command lines (they name the run directory)."""
    found = {}
    for entry in pathlib.Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if str(run_directory) not in command:
            continue
        for role, executable in PROCESSES.items():
            if executable in command:
                found[role] = int(entry.name)
    return found


def _size_kb(path: pathlib.Path) -> float:
    """What the files under ``path`` hold; files the learner prunes meanwhile are passed over."""
    total = 0
    for directory, _, files in os.walk(path):  # os.walk ignores a directory that went away
        for name in files:
            try:
                total += os.stat(os.path.join(directory, name)).st_size
            except OSError:
                continue
    return total / 1024.0


def _learned(run_directory: pathlib.Path) -> int:
    try:
        return len(json.loads(
            (run_directory / "store" / "store.json").read_text())["state"]["learned"])
    except (OSError, ValueError, KeyError):
        return 0


def soak(scenario: pathlib.Path, trials: int, run_directory: pathlib.Path, timeout: float) -> dict:
    command = ["ilc", "run", str(scenario), "--trials", str(trials), "--out", str(run_directory)]
    for key, value in RETENTION.items():
        command += ["--set", f"{key}={str(value).lower()}"]
    samples: Dict[str, Dict[int, List[float]]] = {}  # "role quantity" -> trial -> values
    sizes: Dict[str, Dict[int, float]] = {"store size": {}, "trial directory size": {}}
    began = time.monotonic()
    # a file: a pipe read at the end would fill
    log = run_directory.parent / f"{run_directory.name}.ilc_run.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as sink:
        child = subprocess.Popen(command, stdout=sink, stderr=subprocess.STDOUT,
                                 start_new_session=True)
    try:
        while child.poll() is None:
            if time.monotonic() - began > timeout:
                os.killpg(child.pid, signal.SIGINT)
                child.wait(60)
                raise RuntimeError(f"the run did not finish within {timeout:g} s")
            k = _learned(run_directory)
            for role, pid in _find(run_directory).items():
                status = _status(pid)
                for quantity, value in (status or {}).items():
                    samples.setdefault(f"{role} {quantity}", {}).setdefault(k, []).append(value)
            sizes["store size"][k] = _size_kb(run_directory / "store")
            sizes["trial directory size"][k] = _size_kb(run_directory / "trials")
            time.sleep(0.5)
        output = log.read_text(errors="replace")
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    if child.returncode != 0:
        raise RuntimeError(f"ilc run exited {child.returncode}:\n{output[-3000:]}")
    reports = []
    for path in sorted((run_directory / "store" / "reports").glob("trial_*.json")):
        reports.append(json.loads(path.read_text()))
    return {"samples": samples, "sizes": sizes, "reports": reports,
            "seconds": time.monotonic() - began, "output": output}


def slope(per_trial: Dict[int, float], first: int) -> float:
    points = sorted((k, v) for k, v in per_trial.items() if k >= first)
    if len(points) < 3:
        return float("nan")
    k, v = np.array(points, dtype=float).T
    return float(np.polyfit(k, v, 1)[0])


NAMES = {"rss_kb": "resident memory", "fds": "open files", "threads": "threads"}


def figures(result: dict, trials: int) -> dict:
    first = max(2, trials // 5)
    series: Dict[str, Dict[int, float]] = {}
    for key, per_trial in result["samples"].items():
        role, quantity = key.split(" ")
        series[f"{role} {NAMES[quantity]}"] = {k: float(np.median(v))
                                               for k, v in per_trial.items()}
    series.update(result["sizes"])
    series["learner update time"] = {int(r["trial_index"]): 1e3 * float(r["update_seconds"])
                                     for r in result["reports"]}
    slopes = {bound.name: slope(series.get(bound.name, {}), first) for bound in BOUNDS}
    rms = [float(np.sqrt(np.mean(np.square(r["rms_error"])))) for r in result["reports"]]
    best, quarter = min(rms), max(1, len(rms) // 4)
    last, third = float(np.median(rms[-quarter:])), float(np.median(rms[-2 * quarter:-quarter]))
    return {"slopes": slopes, "first_trial_fitted": first, "rms": rms,
            "above_floor": last / best - 1.0, "floor_drift": last / third - 1.0,
            "actions": sorted({r["action"] for r in result["reports"]}),
            "final": {name: values[max(values)] for name, values in series.items() if values},
            "memories_kept": sorted(int(p.name.split("_")[1]) for p in
                                    (result["run_directory"] / "store" / "memories").iterdir()),
            "bags_kept": sorted(p.name for p in (result["run_directory"] / "trials").iterdir())}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--scenario", type=pathlib.Path, default=DEFAULT_SCENARIO)
    parser.add_argument("--out", type=pathlib.Path,
                        help="the run directory (default: a temporary one, removed)")
    parser.add_argument("--timeout", type=float, default=7200.0, help="s for the whole run")
    parser.add_argument("--json", metavar="FILE", help="write the figures here")
    parser.add_argument("--no-pace", action="store_true",
                        help="print the update time's slope but do not judge it "
                             "(a busy machine: CI)")
    args = parser.parse_args(argv)
    work = args.out or pathlib.Path(tempfile.mkdtemp(prefix="ilc_soak_")) / "run"
    result = soak(args.scenario, args.trials, work, args.timeout)
    result["run_directory"] = work
    found = figures(result, args.trials)
    print(f"soak: {args.trials} trials of {args.scenario.stem} in {result['seconds']:.0f} s, "
          f"retention {RETENTION}; slopes fitted from trial {found['first_trial_fitted']} on")
    print(f"{'quantity':<38} {'slope per trial':>16} {'bound':>10} {'at the end':>12}")
    broken = []
    for bound in BOUNDS:
        value = found["slopes"][bound.name]
        ok = value <= bound.limit or (args.no_pace and bound.unit == "ms")
        broken += [] if ok else [bound.name]
        end = found["final"].get(bound.name, float("nan"))
        print(f"{bound.name:<38} {value:>12.3f} {bound.unit:<3} {bound.limit:>10g} {end:>12.1f}"
              f"{'' if ok else '  <- above the bound'}")
    broken += [] if found["above_floor"] <= AT_FLOOR else ["error above its floor"]
    broken += [] if abs(found["floor_drift"]) <= FLOOR_DRIFT else ["error drifting"]
    rms = found["rms"]
    print(f"error (RMS over joints): trial 1 {rms[0]:.4g}, best {min(rms):.4g}, "
          f"last {rms[-1]:.4g}; the last quarter's median {found['above_floor']:+.1%} "
          f"above the best (bound {AT_FLOOR:.0%}) and "
          f"{found['floor_drift']:+.1%} from the third quarter's (bound ±{FLOOR_DRIFT:.0%}); "
          f"actions {found['actions']}")
    print(f"kept: memories {found['memories_kept']}, bags {found['bags_kept']}")
    print(f"{len(broken)} bound(s) broken" + (f": {broken}" if broken else ""))
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({key: value for key, value in found.items()},
                                                      indent=1, default=float))
    if args.out is None:
        shutil.rmtree(work.parent, ignore_errors=True)
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
