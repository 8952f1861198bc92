#!/usr/bin/env python3
"""Kill each process of a learning run at seeded instants, and check that nothing learned is lost.

    python scripts/kill_matrix.py [--kills 30] [--seed 1]
                                  [--kinds learner,sim_and_controller,simulator,controller]
                                  [--trials 4] [--retries 2] [--json FILE] [--keep DIR]

Each kill is one ``ilc run`` of a short scenario (the two-link arm of Oh, Bien and Suh 1988: 1 s
trials) into a fresh run directory. At a seeded instant of one phase of trial k, found by polling
the run directory every few ms, one process gets SIGKILL or SIGTERM:

  trial      trial k is played: trial k-1 is committed, trials/trial_k does not exist yet;
  bag_write  trials/trial_k exists, its metadata.yaml is not sealed (ilc.digest) yet;
  update     the bag is sealed, the store shows nothing of trial k yet: the learner learns;
  commit     the store writes trial k: a ``.partial``, or a memory or report no manifest names.

The instant is a seeded fraction (below 0.8) of that phase's length in an uninterrupted reference
run of the same layout; a phase that ends before it (or is never seen) is reported as missed, not
as a pass. The process is the learner, or the composed simulator+controller
(``sim_and_controller``), or (``--processes separate``) the simulator or the controller alone.
``ilc run`` must recover by itself from a dead learner (it starts it again); any other death stops
it (exit 1) and ``ilc run --resume`` must finish the run. Invariants, against the reference run:

  * every file the store had committed at the kill (memories, reports, law state) is unchanged;
  * every memory the store serves is bit for bit the reference's: the memory for trial j is the
    reference's for trial j - r, r the trials before j that were aborted (an aborted trial is not
    learned from: the run is one update behind per aborted trial, never on another path);
  * no report that learned names an ``_aborted`` or unsealed bag; only aborted trials are rejected,
    and none when the learner was killed;
  * every sealed trial bag (aborted ones too) played the memory the store serves for its trial, or
    zeros;
  * no process of the run is left.

Prints the table kill point x process x signal -> outcome counts; exit 1 when an invariant broke.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import hashlib
import json
import os
import pathlib
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional, Tuple

import numpy as np

from ilc_bringup.run_plan import learned_scenario
from ilc_core.learning import Action, MemoryStore
from ilc_core.learning.admission import identity_of
from ilc_core.learning.store import read_memory
from ilc_core.trial import ILCInputError
from ilc_core.trial_bag.integrity import DIGEST_KEY, verify_bag
from ilc_core.trial_bag.reader import trial_index_of

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "params" / "oh_bien_suh_1988_two_link.yaml"
POINTS = ("trial", "bag_write", "update", "commit")   # in the order of a trial's life
DONE = len(POINTS)
# every (point, signal) pair, in the order the kills of a kind take them
PAIRS = (("update", "SIGKILL"), ("commit", "SIGTERM"), ("bag_write", "SIGKILL"),
         ("trial", "SIGTERM"), ("update", "SIGTERM"), ("commit", "SIGKILL"),
         ("bag_write", "SIGTERM"), ("trial", "SIGKILL"))
# process kind -> (layout, what its command line holds)
KINDS = {"learner": ("composed", "lib/ilc_learner/learner"),
         "sim_and_controller": ("composed", "lib/ilc_bringup/sim_and_controller"),
         "simulator": ("separate", "lib/sim_bridge/simulator"),
         "controller": ("separate", "lib/ilc_controller/controller")}
POLL_SEC = 0.002
LATEST_FRACTION = 0.8          # of the reference phase's length
RUN_TIMEOUT_SEC = 600.0        # one ilc run, on a busy machine
RECOVERED, MISSED, BROKEN = "recovered", "missed", "BROKEN"


# ------------------------------------------------------------------------------ the run directory
class RunFiles:
    """What the run directory says of trial k, read cheaply enough to poll every few ms, and the
    hashes of every store file a manifest named while ``recording``."""

    def __init__(self, run: pathlib.Path):
        self.run, self.store = run, run / "store"
        self._manifest_key, self.learned = None, ()
        self.committed: Dict[str, str] = {}   # store-relative path -> sha256, as first committed
        self.recording = True

    def _read_manifest(self) -> None:
        try:
            info = os.stat(self.store / "store.json")
        except FileNotFoundError:
            return
        key = (info.st_ino, info.st_mtime_ns, info.st_size)
        if key == self._manifest_key:
            return
        try:
            state = json.loads((self.store / "store.json").read_text())["state"]
        except (OSError, ValueError, KeyError):
            return  # replaced while read: the next poll reads it
        self._manifest_key, self.learned = key, tuple(int(k) for k in state["learned"])
        if self.recording:
            named = [f"memories/memory_{int(m):04d}" for m in state["memories"]]
            named += [f"reports/trial_{k:04d}.json" for k in self.learned]
            named += [f"law_state/{state['law_state']}"] if state.get("law_state") else []
            for name in named:
                self.committed.setdefault(name, tree_hash(self.store / name))

    def _committing(self, k: int) -> bool:
        for sub in ("", "memories", "reports", "law_state"):
            try:
                if any(entry.name.endswith(".partial") for entry in os.scandir(self.store / sub)):
                    return True
            except FileNotFoundError:
                pass
        return (self.store / "reports" / f"trial_{k:04d}.json").exists() or \
            (self.store / "memories" / f"memory_{k + 1:04d}").exists()

    def phase(self, k: int) -> Optional[int]:
        """The index in POINTS of trial k's phase, DONE once committed, None before it began."""
        self._read_manifest()
        if k in self.learned:
            return DONE
        bag = self.run / "trials" / f"trial_{k:04d}"
        try:
            sealed = DIGEST_KEY in (bag / "metadata.yaml").read_text()
        except (FileNotFoundError, NotADirectoryError):
            sealed = False
        # the learner learns from a sealed bag only: what the store writes before is not trial k
        if sealed:
            return POINTS.index("commit" if self._committing(k) else "update")
        if bag.is_dir():
            return POINTS.index("bag_write")
        if k == 1 or k - 1 in self.learned:
            return POINTS.index("trial")
        return None


def tree_hash(path: pathlib.Path) -> str:
    """sha256 of a file, or of a directory's files (names and contents); '' when it is missing."""
    digest = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    try:
        for file in files:
            digest.update(str(file.relative_to(path.parent)).encode() + b"\0" + file.read_bytes())
    except FileNotFoundError:
        return ""
    return digest.hexdigest()


def processes_of(run: pathlib.Path, marker: str = "") -> List[int]:
    """Pids whose command line names the run directory (and holds ``marker``)."""
    found = []
    for entry in pathlib.Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(
                errors="replace")
        except OSError:
            continue
        if str(run) in command and marker in command and entry.name != str(os.getpid()):
            found.append(int(entry.name))
    return found


# ------------------------------------------------------------------------------ running ilc
@dataclasses.dataclass
class Reference:
    layout: str
    run: pathlib.Path
    phase_seconds: Dict[Tuple[int, int], float]   # (trial, phase) -> how long it lasted

    def typical_seconds(self, point: str) -> float:
        """The median length of a phase over trials 2.. (trial 1's 'trial' is the start-up)."""
        lengths = [s for (k, p), s in self.phase_seconds.items()
                   if k > 1 and p == POINTS.index(point)]
        return float(np.median(lengths)) if lengths else 0.0


@dataclasses.dataclass
class Case:
    kind: str
    point: str
    signal: str
    trial: int
    fraction: float
    outcome: str = ""
    detail: str = ""                 # where the kill landed
    recovery: str = ""
    # attempts whose instant was missed
    misses: List[str] = dataclasses.field(default_factory=list)
    broken: List[str] = dataclasses.field(default_factory=list)


def start_ilc(arguments, env, log: pathlib.Path) -> subprocess.Popen:
    with open(log.with_suffix(".out"), "w") as out, open(log.with_suffix(".err"), "w") as err:
        return subprocess.Popen(["ilc", "run", *map(str, arguments)], env=env, stdout=out,
                                stderr=err, start_new_session=True)


def finish(process: subprocess.Popen, log: pathlib.Path) -> Tuple[int, str]:
    """(exit status, stderr) of an ilc run; a run over RUN_TIMEOUT_SEC is killed (status None)."""
    try:
        code = process.wait(timeout=RUN_TIMEOUT_SEC)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        code = None
    return code, log.with_suffix(".err").read_text(errors="replace")


def reference_run(layout: str, trials: int, env, directory: pathlib.Path) -> Reference:
    """An uninterrupted run, watched: how long each phase of each trial lasted."""
    run = directory / f"reference_{layout}"
    process = start_ilc([SCENARIO, "--trials", trials, "--out", run, "--processes", layout], env,
                        directory / f"reference_{layout}")
    files, seen = RunFiles(run), {}
    while process.poll() is None:
        for k in range(1, trials + 1):
            phase = files.phase(k)
            if phase is not None and (k, phase) not in seen:
                seen[k, phase] = time.monotonic()
            if phase != DONE:
                break
        time.sleep(POLL_SEC)
    code, stderr = finish(process, directory / f"reference_{layout}")
    if code != 0:
        sys.exit(f"kill_matrix: the reference run ({layout}) failed ({code}):\n{stderr[-3000:]}")
    lengths = {}
    for (k, phase), began in seen.items():
        after = [t for (j, p), t in seen.items() if j == k and p > phase]
        lengths[k, phase] = (min(after) - began) if after else 0.0
    return Reference(layout, run, lengths)


def wait_for_instant(files: RunFiles, case: Case, delay: float, process, run: pathlib.Path,
                     marker: str) -> Tuple[Optional[int], str]:
    """(pid to kill, '') at the case's instant, or (None, why it was missed)."""
    target, seen_at, pid, looked = POINTS.index(case.point), None, None, 0.0
    while True:
        if process.poll() is not None:
            return None, f"the run ended (status {process.returncode}) before the instant"
        now = time.monotonic()
        if pid is None and now - looked > 0.25:   # /proc is read before the phase, not in it
            looked, pids = now, processes_of(run, marker)
            pid = pids[0] if len(pids) == 1 else None
        phase = files.phase(case.trial)
        if phase == target:
            seen_at = now if seen_at is None else seen_at
            if now - seen_at >= delay and pid is not None:
                return pid, ""
        elif phase is not None and phase > target:
            if seen_at is None:
                return None, "the phase was never seen (shorter than a poll)"
            return None, (f"the phase was over when looked at {1000 * (now - seen_at):.0f} ms "
                          f"after it began, the kill being due at {1000 * delay:.0f} ms")
        time.sleep(POLL_SEC)


def run_case(case: Case, reference: Reference, trials: int, env, directory: pathlib.Path,
             retries: int) -> None:
    """One kill, tried again (in a new run, at half the delay) when its instant was missed."""
    for attempt in range(retries + 1):
        run = directory / f"run_{attempt}"
        delay = (case.fraction * 0.5 ** attempt * LATEST_FRACTION
                 * reference.typical_seconds(case.point))
        process = start_ilc([SCENARIO, "--trials", trials, "--out", run,
                             "--processes", KINDS[case.kind][0]], env,
                            directory / f"first_{attempt}")
        files = RunFiles(run)
        pid, missed = wait_for_instant(files, case, delay, process, run, KINDS[case.kind][1])
        if pid is not None:
            os.kill(pid, getattr(signal, case.signal))
            # the files committed at the kill: these must survive unchanged
            files.recording = False
            case.detail = f"{1000 * delay:.0f} ms into the phase"
            recover(case, process, run, env, directory / f"first_{attempt}")
            if not case.broken:
                case.broken += check_invariants(run, reference.run, files, trials,
                                                case.kind == "learner")
            break
        case.misses.append(missed)
        if process.poll() is None:   # no kill in this run: stopped as Ctrl-C stops it
            os.killpg(process.pid, signal.SIGINT)
        code, stderr = finish(process, directory / f"first_{attempt}")
        if code not in (0, 130):
            case.broken.append(f"the run failed before the kill (status {code}): "
                               f"{stderr[-800:]}")
            break
    left = processes_of(directory)
    for pid in left:  # ours: started by this script's ilc run
        os.kill(pid, signal.SIGKILL)
    if left:
        case.broken.append(f"processes of the run left at the end: {left}")
    case.outcome = BROKEN if case.broken else RECOVERED if case.detail else MISSED


def recover(case: Case, process, run: pathlib.Path, env, log: pathlib.Path) -> None:
    """ilc run recovers from a dead learner by itself; any other death stops it, and --resume goes
    on."""
    code, stderr = finish(process, log)
    if case.kind == "learner":
        restarted = stderr.count("starting it again")
        case.recovery = f"learner started again {restarted}x"
        if code != 0 or not restarted:
            case.broken.append(f"ilc run did not recover from the learner's death (status {code}, "
                               f"{restarted} restart(s)): {stderr[-800:]}")
        return
    # the dead process named, or (SIGTERM: it aborted its trial first) the aborted trial
    if (code != 1 or not ("exited with status" in stderr or "was aborted" in stderr)
            or "--resume" not in stderr):
        case.broken.append(f"ilc run did not stop with exit 1 naming the dead process or its "
                           f"aborted trial (status {code}): {stderr[-800:]}")
    left = processes_of(run)
    if left:
        case.broken.append(f"processes of the run left after it stopped: {left}")
    resumed = start_ilc(["--resume", run], env, log.with_name("resume"))
    code, stderr = finish(resumed, log.with_name("resume"))
    case.recovery = "ilc run --resume"
    if code != 0:
        case.broken.append(f"ilc run --resume failed (status {code}): {stderr[-800:]}")


# ------------------------------------------------------------------------------ invariants
def open_store(run: pathlib.Path) -> MemoryStore:
    return MemoryStore(run / "store", identity_of(learned_scenario(run)))


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def check_invariants(run: pathlib.Path, reference_run: pathlib.Path, files: RunFiles, trials: int,
                     learner_killed: bool) -> List[str]:
    broken = []
    for name, digest in files.committed.items():
        if tree_hash(run / "store" / name) != digest:
            broken.append(f"committed {name} changed or lost after the kill")
    store, reference = open_store(run), open_store(reference_run)
    state, expected = store.state, reference.state
    if list(state.learned) != list(range(1, trials + 1)):
        broken.append(f"the store learned trials {list(state.learned)}, not 1..{trials}")
    reports = {report.trial_index: report for report in store.reports()}
    rejected = sorted(k for k, report in reports.items() if report.action == Action.REJECTED)
    for k in rejected:
        if learner_killed or "was aborted" not in reports[k].reason:
            broken.append(f"trial {k} rejected: {reports[k].reason}")
    for j, memory_id in sorted(state.memory_for.items()):
        twin = j - len([k for k in rejected if k < j])
        if twin not in expected.memory_for:
            broken.append(f"trial {j}: no reference trial {twin} to compare with")
        elif not same_bits(store.memory(memory_id).values,
                           reference.memory(expected.memory_for[twin]).values):
            broken.append(f"the memory served for trial {j} is not the reference's for trial "
                          f"{twin}")
    for k, report in reports.items():
        if report.action == Action.REJECTED:
            continue
        if pathlib.Path(report.bag_path).name.endswith("_aborted"):
            broken.append(f"trial {k} was learned from the aborted bag {report.bag_path}")
        try:
            verify_bag(report.bag_path, require_digest=True)
        except (ILCInputError, OSError) as error:
            broken.append(f"trial {k} was learned from a bag that is not sealed: {error}")
    for bag in sorted((run / "trials").iterdir()):
        # sealed, also a trial aborted before its first sample (it holds only its memory_played)
        try:
            verify_bag(bag, require_digest=True)
            k, played = trial_index_of(bag), read_memory(bag)
        except (ILCInputError, OSError):
            continue  # a bag cut short by a kill: never learned from (checked above)
        served = store.memory(state.memory_for[k]).values if k in state.memory_for else None
        if not (np.all(played.values == 0)
                or (served is not None and same_bits(played.values, served))):
            broken.append(f"{bag.name} played a memory that is neither trial {k}'s nor zeros")
    return broken


# ------------------------------------------------------------------------------ the matrix
def plan_cases(kinds: List[str], kills: int, trials: int, seed: int) -> List[Case]:
    """``kills`` cases per kind: the 8 (point, signal) pairs in turn (each kind starting elsewhere,
    so that a few kills per kind cover them all), a seeded trial and instant for each."""
    rng, cases = random.Random(seed), []
    for n, kind in enumerate(kinds):
        for i in range(kills):
            point, signal_name = PAIRS[(i + 2 * n) % len(PAIRS)]
            first = 2 if point == "trial" else 1   # trial 1 begins with start-up: no file marks it
            cases.append(Case(kind, point, signal_name, rng.randint(first, trials - 1),
                              rng.random()))
    return cases


def print_table(cases: List[Case]) -> None:
    """Kill point x process x signal -> how many kills recovered, missed their phase every time,
    broke an invariant; and how many attempts missed their instant (then tried again)."""
    rows = collections.defaultdict(collections.Counter)
    for case in cases:
        row = rows[case.point, case.kind, case.signal]
        row[case.outcome] += 1
        row["missed attempts"] += len(case.misses)
    columns = (RECOVERED, MISSED, BROKEN, "missed attempts")
    print(f"{'kill point':<10} {'process':<19} {'signal':<8} "
          + " ".join(f"{c:>9}" for c in columns))
    for point, kind, signal_name in sorted(rows, key=lambda r: (POINTS.index(r[0]), r[1], r[2])):
        print(f"{point:<10} {kind:<19} {signal_name:<8} "
              + " ".join(f"{rows[point, kind, signal_name][c]:>9}" for c in columns))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=30,
                        help="kills per process kind (default 30)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--kinds", default=",".join(KINDS),
                        help=f"comma-separated, of {', '.join(KINDS)}")
    parser.add_argument("--trials", type=int, default=4,
                        help="trials of each run (at least 3; default 4)")
    parser.add_argument("--retries", type=int, default=2,
                        help="a kill whose instant was missed is tried again in a "
                             "new run, at half the delay, this often (default 2)")
    parser.add_argument("--json", metavar="FILE", help="write every case and its outcome here")
    parser.add_argument("--keep", metavar="DIR",
                        help="work in DIR and keep every run (default: a temporary one, "
                             "kept only when an invariant broke)")
    args = parser.parse_args(argv)
    kinds = [kind for kind in args.kinds.split(",") if kind]
    unknown = set(kinds) - set(KINDS)
    if unknown or args.trials < 3 or args.kills < 1:
        parser.error(f"unknown kinds {sorted(unknown)}" if unknown
                     else "--trials must be 3 or more, --kills 1 or more")
    if shutil.which("ilc") is None:
        parser.error("no ilc on PATH: source install/setup.bash")
    work = pathlib.Path(args.keep or tempfile.mkdtemp(prefix="kill_matrix_")).absolute()
    work.mkdir(parents=True, exist_ok=True)
    from ilc_ros.ros_domain import claim_domain_id
    with claim_domain_id() as domain_id:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
        layouts = sorted({KINDS[kind][0] for kind in kinds})
        references = {layout: reference_run(layout, args.trials, env, work) for layout in layouts}
        for reference in references.values():
            print(f"reference run ({reference.layout}): median phase, ms: "
                  + ", ".join(f"{point} {1000 * reference.typical_seconds(point):.0f}"
                              for point in POINTS), flush=True)
        cases = plan_cases(kinds, args.kills, args.trials, args.seed)
        for n, case in enumerate(cases, 1):
            directory = work / f"case_{n:03d}_{case.kind}_{case.point}_{case.signal}"
            directory.mkdir()
            run_case(case, references[KINDS[case.kind][0]], args.trials, env, directory,
                     args.retries)
            (directory / "case.json").write_text(json.dumps(dataclasses.asdict(case), indent=1))
            print(f"[{n}/{len(cases)}] {case.kind} {case.signal} in {case.point} "
                  f"of trial {case.trial}: "
                  f"{case.outcome}" + (f" ({case.recovery})" if case.recovery else "")
                  + (f"; {case.detail}" if case.detail else "")
                  + "".join(f"\n    missed: {m}" for m in case.misses)
                  + "".join(f"\n    broken: {b}" for b in case.broken), flush=True)
            if case.outcome != BROKEN and not args.keep:
                shutil.rmtree(directory)
    print_table(cases)
    broken = [case for case in cases if case.outcome == BROKEN]
    print(f"{len(cases)} kill(s): {sum(c.outcome == RECOVERED for c in cases)} recovered, "
          f"{sum(c.outcome == MISSED for c in cases)} missed their phase every time, "
          f"{len(broken)} broke an invariant; "
          f"{sum(len(c.broken) for c in broken)} invariant(s) broken"
          + (f" (runs kept in {work})" if broken or args.keep else ""))
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(
            {"cases": [dataclasses.asdict(c) for c in cases],
             "violations": [b for c in broken for b in c.broken]}, indent=1))
    if not broken and not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
