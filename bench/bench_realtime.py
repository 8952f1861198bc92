"""The controller in its own process following a realtime simulator in its own process: late and
missed samples per trial.

Run (after `bash scripts/setup.sh; source install/setup.bash`), from the workspace root:
    python bench/bench_realtime.py                          # both robots, both executors, 3 trials
    python bench/bench_realtime.py --robots kuka_iiwa --executors events --trials 1
    python bench/bench_realtime.py --robots deluca_1989 --executors events --profile-controller \
        /tmp/controller.prof                                # where the controller's time goes

A real robot driver is its own process on the wall clock: here the installed `simulator`
(stepping_mode realtime) steps every control period whether a command came or not, and the
installed `controller` answers each joint state it publishes. The robots:
  deluca_1989  params/sim_deluca_1989.yaml + params/controller_deluca_1989.yaml, 400 us (2.5 kHz),
               the 9 s trial: 22,501 samples;
  kuka_iiwa    params/sim_kuka_iiwa.yaml + params/controller_kuka_iiwa.yaml at 1 kHz
               (control_period and sample_period 0.001 instead of the files' 0.01, substeps 1:
               physics step 1 ms instead of 2.5 ms), the 3 s trial: 3,001 samples.
Both nodes run the chosen executor (`executor`: events or single); the controller plays zeros
(no learner: learner.fallback zero) and commands nothing between trials (between_trials.mode
none), so that each trial's epoch holds its own samples only.

Definitions (counted by the simulator, sim_bridge/command_lateness.py, read from its
/diagnostics after each trial; an epoch runs from one ~/reset to the next, and the reset state is
the trial's sample 0). For state k, published at the end of step k, the command answering it
(effort_commands are stamped with the state they answer) is
  on time  when it arrives before step k+1 starts: step k+1 uses it, as in lockstep;
  late     when it arrives after step k+1 started: step k+1 ran with the held (previous) command,
           the late one acts from its arrival on;
  missed   when it never arrives, or arrives after the command timeout (command_timeout of
           simulation time after state k), when lockstep would drop it as stale.
samples = the trial's samples (the bag's), on_time + late + missed == samples. Counting from the
bag alone cannot tell late from on time: the bag holds each state and the command computed from
it, stamped alike, not when the command reached the robot; it is used to check the counts (every
recorded state answered once, the simulator's epoch = the bag's samples). A trial ends
"aborted: missed joint states" when a state never reached the controller (its joint_states
queue, KEEP_LAST 10, overflowed: 4 ms at 2.5 kHz): TrialLoop aborts at the first lost state.
The simulator's overruns (ticks started a whole period late) and lost ticks are the differences
of its /diagnostics counters from the last report before the trial was asked to the first one
DIAGNOSTICS_SETTLE_SEC after it ended; "x real time" is the trial's simulated time over its
loop's wall time (the controller's log line), below 1 when the simulator cannot hold the period.

Baselines, measured in the same run: without ROS (the same TrialLoop on the ArmSimulator, as in
bench_controller.py's direct set-up) the controller's step (TrialLoop.step) and the physics step
per sample, in us and as a share of the control period; and the realtime simulator process alone,
before the controller starts (steps per second, real-time factor, overruns per second).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import pstats
import sys
import tempfile
import time
from typing import List, Optional, Sequence

from ilc_controller.direct import play_trial
from ilc_controller.feedforward import zero_memory
from ilc_controller.settings import build_controller
from ilc_controller.trial_loop import TrialLoop
from sim_bridge.parameters import simulator_from_parameters

# this script's directory, first on sys.path when it runs
from realtime_trials import (CASES, DEFAULT_CASES, SIMULATOR_ALONE_SEC, Case, SimulatorAlone,
                             TrialResult, run_trials)


@dataclasses.dataclass(frozen=True)
class Baseline:
    robot: str
    period_us: float
    controller_step_us: float   # TrialLoop.step per sample
    physics_step_us: float      # ArmSimulator.set_efforts_by_name + step per sample


def baseline(case: Case) -> Baseline:
    """The direct set-up (no ROS), with the controller's step timed apart."""
    built = build_controller(case.controller_parameters())
    settings, reference = built.settings, built.reference
    loop = TrialLoop(built.law, reference, zero_memory(
        settings.joints, settings.sample_period, reference.n_samples, settings.injection, 1,
        "none", ""), 1)
    step, spent = loop.step, [0.0]

    def timed_step(*arguments):
        begin = time.perf_counter()
        try:
            return step(*arguments)
        finally:
            spent[0] += time.perf_counter() - begin

    loop.step = timed_step
    simulator, _ = simulator_from_parameters(case.sim_parameters())
    try:
        begin = time.perf_counter()
        recording = play_trial(simulator, loop)
        wall = time.perf_counter() - begin
    finally:
        simulator.close()
    if recording.outcome != "complete":
        raise RuntimeError(f"direct trial of {case.robot}: {recording.abort_reason}")
    n = recording.n_recorded
    return Baseline(case.name, case.period * 1e6, spent[0] / n * 1e6, (wall - spent[0]) / n * 1e6)


def print_profile(path: str, lines: int = 25) -> None:
    print(f"\ncontroller process profile ({path}), by own time:")
    pstats.Stats(path).sort_stats("tottime").print_stats(lines)


def print_trial(row: TrialResult) -> None:
    print(f"{row.robot:15s} {row.executor:8s} {row.trial:5d} {row.samples:7d} {row.late:6d} "
          f"{row.missed:6d} {100 * row.late / max(row.samples, 1):6.2f}% "
          f"{100 * row.missed / max(row.samples, 1):7.3f}% {row.overruns:8d} "
          f"{row.missed_ticks:10d} {row.resets:6d} "
          f"{row.simulated_s / row.loop_wall_s if row.loop_wall_s else math.nan:11.2f} "
          f"{row.outcome}"
          + ("" if row.consistent else f"  INCONSISTENT {row.epoch}"), flush=True)


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", nargs="+", default=list(DEFAULT_CASES), choices=list(CASES))
    parser.add_argument("--executors", nargs="+", default=["events", "single"],
                        choices=["events", "single"])
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--signals", choices=["on", "off"], default="on",
                        help="trial.publish_signals (the four per-step signal topics)")
    parser.add_argument("--profile-controller", default="",
                        help="run the controller under cProfile, statistics to this file")
    parser.add_argument("--json", help="write the results here")
    parser.add_argument("--keep", default="",
                        help="keep the bags and the processes' logs in this directory")
    options = parser.parse_args(argv)
    signals = options.signals == "on"
    print(f"baseline without ROS, per sample\n{'robot':15s} {'rate':>7s} "
          f"{'controller step':>16s} {'physics step':>15s}")
    baselines = []
    for robot in options.robots:
        base = baseline(CASES[robot])
        baselines.append(base)
        print(f"{robot:15s} {1e6 / base.period_us:5.0f}Hz {base.controller_step_us:7.1f} us "
              f"{100 * base.controller_step_us / base.period_us:5.1f}% "
              f"{base.physics_step_us:7.1f} us "
              f"{100 * base.physics_step_us / base.period_us:5.1f}%")
    alone: List[SimulatorAlone] = []
    results: List[TrialResult] = []
    print(f"\ntrials (trial.publish_signals {options.signals})\n{'robot':15s} {'executor':8s} "
          f"{'trial':>5s} {'samples':>7s} {'late':>6s} {'missed':>6s} {'late %':>7s} "
          f"{'missed %':>8s} {'overruns':>8s} {'lost ticks':>10s} {'resets':>6s} "
          f"{'x real time':>11s} outcome")
    with tempfile.TemporaryDirectory(prefix="bench_realtime_") as scratch:
        work = pathlib.Path(options.keep or scratch)
        for robot in options.robots:
            for executor in options.executors:
                try:
                    before, rows = run_trials(CASES[robot], executor, options.trials, signals,
                                              work, options.profile_controller)
                except Exception as error:  # one failed set-up must not hide the others
                    print(f"{robot:15s} {executor:8s} failed: {error}", flush=True)
                    continue
                alone.append(before)
                for row in rows:
                    results.append(row)
                    print_trial(row)
    print(f"\nthe simulator alone (realtime, nobody commanding, {SIMULATOR_ALONE_SEC:g} s before "
          f"the controller starts)\n{'robot':15s} {'executor':8s} {'steps/s':>8s} "
          f"{'x real time':>11s} {'overruns/s':>10s} {'callback':>9s}")
    for row in alone:
        print(f"{row.robot:15s} {row.executor:8s} {row.steps_per_second:8.0f} "
              f"{row.real_time_factor:11.2f} {row.overruns_per_second:10.1f} "
              f"{row.callback_us_per_step:6.0f} us")
    if options.profile_controller:
        print_profile(options.profile_controller)
    if options.json:
        pathlib.Path(options.json).write_text(json.dumps(
            {"baselines": [dataclasses.asdict(b) for b in baselines],
             "simulator_alone": [dataclasses.asdict(a) for a in alone],
             "trials": [{**dataclasses.asdict(r), "consistent": r.consistent} for r in results]},
            indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
