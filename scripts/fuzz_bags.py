#!/usr/bin/env python3
"""Fuzz everything that reads trial bags, and print what survived.

    python scripts/fuzz_bags.py [--cases 300] [--seed 1] [--ways reader,learn,node] [--json FILE]

Real trial bags of the 1989 arm (a short trial: 251 samples) are written as the controller writes
them, in MCAP and sqlite3, and once more in rosbag2's MCAP layout (chunked, zstd, CRCs, no seal of
ours). Each case is one seeded mutation (``ilc_core.trial_bag.mutations``: truncation, bit and
byte flips, a lying or half-written metadata.yaml, a wrong type, a missing topic, duplicated,
shuffled or non-monotonic stamps, NaN and Inf, another trial's bag in its place) of one of them,
fed to:

  reader  ``read_trial_bag`` for the announced trial 1;
  learn   ``ilc learn CASE --store NEW --json`` (the command's own main, in this process);
  node    the learner node (in this process, over ROS), through ``~/learn_from_bag`` and through a
          ``trial_finished`` announcement, with ``~/reset_memory`` before each; its memory for the
          next trial is then fetched with ``~/get_next_memory``.

Invariants, per case and way: no crash and no hang (each case within --case-timeout s), a refusal
says why, a refused bag leaves the store without a new memory, and a bag that is accepted gives
exactly what the original gives: the same trial data (reader) or the same memory, bit for bit
(learn, node). Bags without any check (a user's recording with neither our seal nor CRCs) are
fuzzed apart: they must be refused under ``trial.require_digest``, and may otherwise be learned
only with the "unverified bag" note. Exit 0 when every invariant held.

Below the seal, the bulk reader of our own MCAP bags (``ilc_core.trial_bag.mcap_bulk``, which
``reader`` goes through for a sealed bag) is fed every mutated MCAP file too, with no seal in
front of it (``parser`` in the JSON): it must fall back to rosbags (counted as refused), or read
exactly the messages of the original file or those rosbags' Reader reads from the mutated one;
never crash.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import dataclasses
import enum
import io
import json
import pathlib
import random
import shutil
import sys
import tempfile
import time
from typing import Dict, List, Optional

import numpy as np

from ilc_core import cli
from ilc_core.commands.learn import LearnStatus
from ilc_core.learning import LearningSession
from ilc_core.learning.store import MemoryStore
from ilc_core.learning.admission import identity_of
from ilc_core.scenario import load_scenario, parse_override
from ilc_core.simulation import simulate_trial
from ilc_core.trial import ILCInputError, Memory
from ilc_core.trial_bag import read_trial_bag, write_trial_bag
from ilc_core.trial_bag.from_trial import recording_from_trial
from ilc_core.trial_bag.mcap_bulk import BulkMcapReader
from ilc_core.trial_bag.mutations import KINDS, mutate, rewrite_as_rosbag2_mcap, unseal_bag

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "params" / "deluca_paesano_ulivi_1989.yaml"
SHORT = ("reference.type=quintic", "reference.unit=deg", "reference.start=[-10.0, -10.0]",
         "reference.final=[10.0, 5.0]", "reference.move_time=0.08", "reference.duration=0.1")
VERIFIED_BASES = ("mcap", "sqlite3", "mcap_crc")
WAYS = ("reader", "learn", "node")


class Outcome(enum.Enum):
    REFUSED = "refused"
    IDENTICAL = "accepted, identical"
    WARNED = "accepted unverified, warned"    # only allowed for a bag nothing can check
    CHANGED = "ACCEPTED CHANGED"
    CRASH = "CRASH"
    HANG = "HANG"
    STORE_CHANGED = "STORE CHANGED"
    SILENT = "REFUSED WITHOUT A REASON"

    @property
    def violation(self) -> bool:
        return self not in (Outcome.REFUSED, Outcome.IDENTICAL, Outcome.WARNED)


@dataclasses.dataclass
class Case:
    index: int
    base: str
    kind: str
    description: str
    path: pathlib.Path
    outcomes: Dict[str, Outcome] = dataclasses.field(default_factory=dict)
    details: Dict[str, str] = dataclasses.field(default_factory=dict)
    # the bulk MCAP parser fed the mutated file without the seal (None: no MCAP file)
    parser: Optional[Outcome] = None
    parser_detail: str = ""


@dataclasses.dataclass
class Expected:
    """What an unmutated bag of each trial gives: its trial data and the memory learned from it."""

    trials: Dict[int, object]
    # trial k -> the values of the memory learned from it (for k + 1)
    memories: Dict[int, np.ndarray]


# ------------------------------------------------------------------------------ the bags
def write_bases(work: pathlib.Path, scenario) -> Dict[str, pathlib.Path]:
    """Trial 1 (and 2, for 'second_bag') of the scenario as bags in each layout."""
    plant = scenario.plant
    memory = Memory.zeros(plant.joint_names, plant.sample_period, plant.reference.n_samples,
                          injection=plant.loop.injection, trial_index=1)
    bases = {}
    for storage in ("mcap", "sqlite3"):
        trial = simulate_trial(plant.loop, plant.reference, memory, seed=scenario.seed + 1,
                               trial_index=1)
        bases[storage] = write_trial_bag(work / storage / "trial_0001",
                                         recording_from_trial(trial, memory), storage)
    bases["mcap_crc"] = rewrite_as_rosbag2_mcap(shutil.copytree(bases["mcap"],
                                                                work / "mcap_crc" / "trial_0001"))
    bases["unverified"] = unseal_bag(shutil.copytree(bases["mcap"],
                                                     work / "unverified" / "trial_0001"))
    played = dataclasses.replace(memory, values=np.full_like(memory.values, 1.0), trial_index=2)
    trial = simulate_trial(plant.loop, plant.reference, played, seed=scenario.seed + 2,
                           trial_index=2)
    bases["trial_2"] = write_trial_bag(work / "other" / "trial_0002",
                                       recording_from_trial(trial, played))
    return bases


def expected_from(bases, scenario, work: pathlib.Path) -> Expected:
    trials, memories = {}, {}
    for k, bag in ((1, bases["mcap"]), (2, bases["trial_2"])):
        trials[k] = read_trial_bag(bag, trial_index=k).trial
        session = LearningSession(scenario, work / f"expected_store_{k}")
        session.learn_bag(bag)
        memories[k] = session.store.memory(k + 1).values
    for name in VERIFIED_BASES + ("unverified",):  # every layout holds the same trial
        assert same_trial(read_trial_bag(bases[name], trial_index=1).trial, trials[1]), name
    return Expected(trials, memories)


def same_trial(a, b) -> bool:
    if ((a.joint_names, a.trial_index, a.injection, a.sample_period)
            != (b.joint_names, b.trial_index, b.injection, b.sample_period)):
        return False
    for field in ("reference", "position", "velocity", "reference_velocity", "feedforward",
                  "feedback_effort", "command"):
        x, y = getattr(a, field), getattr(b, field)
        if (x is None) != (y is None) or (x is not None and not np.array_equal(x, y)):
            return False
    return True


def make_cases(work: pathlib.Path, bases, count: int, seed: int) -> List[Case]:
    cases = []
    for index in range(count):
        base = VERIFIED_BASES[index % len(VERIFIED_BASES)]
        kind = KINDS[(index // len(VERIFIED_BASES)) % len(KINDS)]
        cases.append(_mutated(work, bases, base, kind, index, seed))
    return cases


def _mutated(work, bases, base, kind, index, seed) -> Case:
    rng = random.Random(f"{seed}-{base}-{index}")
    # trial_<k>-like names inside one trial directory, as the controller's
    path = (work / "cases" / f"case_{index:04d}_{base}_{kind}").resolve()
    mutation = mutate(bases[base], path, kind, rng, other=bases["trial_2"])
    return Case(index, base, kind, mutation.description, path)


# ------------------------------------------------------------------------------ the ways
def warned(notes) -> bool:
    """Whether a reader said the bag could not be checked (no seal, no CRC): then, and only then,
    may what it read differ from the original (a rewrite of a rosbag2 MCAP by another writer drops
    its CRCs, so those cases can end up here too)."""
    return any(note.startswith("unverified bag") for note in notes)


def judge_record(record, expected: Expected) -> Outcome:
    k = record.trial.trial_index
    if k in expected.trials and same_trial(record.trial, expected.trials[k]):
        return Outcome.IDENTICAL
    return Outcome.WARNED if warned(record.notes) else Outcome.CHANGED


def feed_reader(case: Case, expected: Expected, require_digest: bool = False) -> None:
    key = "reader" + ("+require_digest" if require_digest else "")
    try:
        record = read_trial_bag(case.path, trial_index=1, require_digest=require_digest)
    except ILCInputError as error:
        case.outcomes[key] = Outcome.REFUSED if str(error).strip() else Outcome.SILENT
        case.details[key] = str(error)
        return
    except Exception as error:  # a crash is what this looks for
        case.outcomes[key], case.details[key] = Outcome.CRASH, f"{type(error).__name__}: {error}"
        return
    case.outcomes[key] = judge_record(record, expected)


def feed_learn(case: Case, expected: Expected, work: pathlib.Path, scenario) -> None:
    store = work / "stores" / f"learn_{case.index:04d}"
    argv = ["learn", str(case.path), "--params", str(SCENARIO), "--store", str(store), "--json"]
    for text in SHORT:
        argv += ["--set", text]
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = cli.main(argv)
    except Exception as error:
        case.outcomes["learn"], case.details["learn"] = (Outcome.CRASH,
                                                         f"{type(error).__name__}: {error}")
        return
    # a verdict on the bags (every one, some or none learned from) is not a crash; bad input (2)
    # or anything else is
    if status not in (LearnStatus.ALL_LEARNED, LearnStatus.SOME_REJECTED,
                      LearnStatus.NONE_LEARNED) or "Traceback" in err.getvalue():
        case.outcomes["learn"], case.details["learn"] = (Outcome.CRASH,
                                                         f"exit {status}: {err.getvalue()[-400:]}")
        return
    trials = json.loads(out.getvalue())["trials"]
    state = MemoryStore(store, identity_of(scenario), create=False).state
    case.outcomes["learn"], case.details["learn"] = _judge_learned(
        [(t["trial"], t["action"], t["reason"], t["notes"]) for t in trials], state,
        lambda k: MemoryStore(store, identity_of(scenario), create=False).memory(k).values,
        expected)
    shutil.rmtree(store, ignore_errors=True)


def _judge_learned(reports, state, memory_values, expected: Expected):
    """(outcome, detail) of a learner's reports [(trial, action, reason, notes)] and its store
    afterwards."""
    if len(reports) != 1:
        return Outcome.CRASH, f"{len(reports)} reports for one bag"
    k, action, reason, notes = reports[0]
    # the node's word for an exception that is not bad input
    if reason.startswith("learning failed"):
        return Outcome.CRASH, reason
    if action == "updated":
        if k in expected.memories and k + 1 in state.memories and \
                np.array_equal(memory_values(k + 1), expected.memories[k]):
            return Outcome.IDENTICAL, reason
        return ((Outcome.WARNED if warned(notes) else Outcome.CHANGED),
                f"learned trial {k}: {reason}")
    if action != "rejected":
        return Outcome.CHANGED, f"{action}: {reason}"
    if state.memories:
        return Outcome.STORE_CHANGED, f"memories {state.memories} after a refusal"
    return (Outcome.REFUSED if reason.strip() else Outcome.SILENT), reason


class NodeRig:
    """The learner node and a stand-in controller in this process, on a ROS domain of their own."""

    def __init__(self, work: pathlib.Path, timeout: float, verbose: bool = False):
        import rclpy
        from rclpy.logging import LoggingSeverity
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from ilc_msgs.msg import TrialFinished, TrialReport
        from ilc_msgs.srv import GetNextMemory, LearnFromBag
        from std_srvs.srv import Trigger
        from ilc_formats.parameter_files import load_parameter_file
        from ilc_learner.learner_node import LearnerNode
        from ilc_ros.qos import ANNOUNCE_QOS
        from ilc_ros.ros_domain import claim_domain_id

        self.timeout, self.TrialFinished = timeout, TrialFinished
        self._domain = claim_domain_id()
        domain_id = self._domain.__enter__()
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        flat = load_parameter_file(SCENARIO, "ilc_learner")
        flat.update(dict(parse_override(text) for text in SHORT))
        self.store = work / "node_store"
        flat.update({"store.directory": str(self.store),
                     "trial.directory": str((work / "cases").resolve())})
        self.learner = LearnerNode(context=self.context,
                                   parameter_overrides=[Parameter(n, value=v)
                                                        for n, v in flat.items()])
        self.probe = Node("fuzz_controller", context=self.context)
        self.reports: List = []
        self.probe.create_subscription(TrialReport, "ilc_learner/trial_report",
                                       self.reports.append, ANNOUNCE_QOS)
        self.announce = self.probe.create_publisher(TrialFinished, "trial_finished", ANNOUNCE_QOS)
        self.clients = {name: self.probe.create_client(kind, f"ilc_learner/{name}")
                        for name, kind in (("learn_from_bag", LearnFromBag),
                                           ("get_next_memory", GetNextMemory),
                                           ("reset_memory", Trigger))}
        # a line per case and way otherwise; refusals are in the table and the JSON
        if not verbose:
            for node in (self.learner, self.probe):
                node.get_logger().set_level(LoggingSeverity.ERROR)
        self.executor = SingleThreadedExecutor(context=self.context)
        for node in (self.learner, self.probe):
            self.executor.add_node(node)

    def spin_until(self, done, what: str) -> None:
        deadline = time.monotonic() + self.timeout
        while not done():
            if time.monotonic() > deadline:
                raise TimeoutError(f"no {what} within {self.timeout:g} s")
            self.executor.spin_once(timeout_sec=0.01)

    def call(self, name: str, **fields):
        client = self.clients[name]
        self.spin_until(client.service_is_ready, f"{name} service")
        future = client.call_async(client.srv_type.Request(**fields))
        self.spin_until(future.done, f"{name} answer")
        return future.result()

    def feed(self, case: Case, expected: Expected, scenario) -> None:
        from ilc_core.memory_message import memory_from_message
        for way in ("node:learn_from_bag", "node:trial_finished"):
            try:
                assert self.call("reset_memory").success
                if way == "node:learn_from_bag":
                    report = self.call("learn_from_bag", bag_path=str(case.path),
                                       trial_index=1).report
                else:
                    seen = len(self.reports)
                    self.announce.publish(self.TrialFinished(
                        trial_index=1, bag_path=str(case.path),
                        outcome=self.TrialFinished.OUTCOME_COMPLETE))
                    self.spin_until(lambda: any(r.bag_path == str(case.path)
                                                for r in self.reports[seen:]),
                                    "trial report")
                    report = next(r for r in self.reports[seen:] if r.bag_path == str(case.path))
                action = {0: "updated", 1: "held", 2: "rejected", 3: "rolled_back"}[report.action]
                state = MemoryStore(self.store, identity_of(scenario), create=False).state
                answer = self.call("get_next_memory", trial_index=2)
                served = memory_from_message(answer.memory).values
                outcome, detail = _judge_learned([(int(report.trial_index), action,
                                                   report.action_reason, list(report.notes))],
                                                 state, lambda k: served, expected)
                if outcome is Outcome.REFUSED and np.any(served):
                    outcome, detail = (Outcome.STORE_CHANGED,
                                       "a non-zero memory served after a refusal")
            except TimeoutError as error:
                outcome, detail = Outcome.HANG, str(error)
            except Exception as error:
                outcome, detail = Outcome.CRASH, f"{type(error).__name__}: {error}"
            case.outcomes[way], case.details[way] = outcome, detail

    def close(self) -> None:
        self.executor.shutdown()
        self.learner.destroy_node()
        self.probe.destroy_node()
        self.context.try_shutdown()
        self._domain.__exit__(None, None, None)


# ------------------------------------------------------------------------------ below the seal
def rosbags_messages(bag: pathlib.Path):
    """[(topic, log time, data)] of a bag as rosbags' Reader yields them."""
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:
        return [(c.topic, log, bytes(raw)) for c, log, raw in reader.messages()]


def bulk_messages(reader: BulkMcapReader):
    return [(c.topic, log, raw) for c, log, raw in reader.messages(reader.connections)]


def feed_parser(case: Case, originals: Dict[str, list]) -> None:
    """The bulk parser on the case's MCAP file, the seal skipped (what only the seal otherwise
    keeps from it)."""
    files = sorted(case.path.glob("*.mcap"))
    if case.base not in originals or len(files) != 1:
        return
    try:
        reader = BulkMcapReader.from_file(files[0])
        if reader is None:
            case.parser, case.parser_detail = Outcome.REFUSED, "falls back to rosbags"
            return
        read = bulk_messages(reader)
        for connection in reader.connections:  # the tables the trial reader takes too
            table = reader.table([connection])
            mine = [raw for c, _, raw in reader.messages([connection])]
            if table is not None and [row.tobytes() for row in table.table] != mine:
                raise AssertionError(f"{connection.topic}: table and messages differ")
    except Exception as error:
        case.parser, case.parser_detail = Outcome.CRASH, f"{type(error).__name__}: {error}"
        return
    if read == originals[case.base]:
        case.parser = Outcome.IDENTICAL
        return
    try:
        general = rosbags_messages(case.path)
    except Exception as error:
        general = f"rosbags refuses it: {type(error).__name__}"
    case.parser = Outcome.IDENTICAL if read == general else Outcome.CHANGED
    case.parser_detail = "as rosbags reads it" if read == general else (
        f"{len(read)} messages, not the original's nor rosbags' ({str(general)[:200]})")


# ------------------------------------------------------------------------------ the table
def table(cases: List[Case], title: str) -> str:
    ways = list(dict.fromkeys(way for case in cases for way in case.outcomes))  # in the order fed
    counts = collections.defaultdict(collections.Counter)
    for case in cases:
        for way, outcome in case.outcomes.items():
            counts[(case.kind, way)][outcome] += 1

    def cell(counter):
        parts = [f"{counter[Outcome.REFUSED]}r", f"{counter[Outcome.IDENTICAL]}="]
        if counter[Outcome.WARNED]:
            parts.append(f"{counter[Outcome.WARNED]}w")
        bad = sum(n for outcome, n in counter.items() if outcome.violation)
        if bad:
            parts.append(f"{bad}!")
        return " ".join(parts)
    kinds = list(dict.fromkeys(case.kind for case in cases))
    width = max(len(kind) for kind in kinds + ["mutation"])
    lines = [title, f"{'mutation':<{width}} {'cases':>5}  "
             + "  ".join(f"{way:>20}" for way in ways)]
    for kind in kinds:
        n = sum(case.kind == kind for case in cases)
        lines.append(f"{kind:<{width}} {n:>5}  "
                     + "  ".join(f"{cell(counts[(kind, way)]):>20}" for way in ways))
    total = collections.defaultdict(collections.Counter)
    for (_, way), counter in counts.items():
        total[way].update(counter)
    lines.append(f"{'all':<{width}} {len(cases):>5}  "
                 + "  ".join(f"{cell(total[way]):>20}" for way in ways))
    lines.append("r refused with a reason, = accepted and identical to the original, w accepted "
                 "with the 'unverified bag' note, ! an invariant broken")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=300,
                        help="mutated bags with a check (default 300)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--ways", default=",".join(WAYS),
                        help=f"comma-separated, of {', '.join(WAYS)}")
    parser.add_argument("--case-timeout", type=float, default=60.0,
                        help="s a case may take in one way")
    parser.add_argument("--verbose", action="store_true", help="keep the learner node's log lines")
    parser.add_argument("--json", metavar="FILE", help="write the outcomes of every case here")
    parser.add_argument("--keep", metavar="DIR",
                        help="work in DIR and keep the bags (default: a temporary one)")
    args = parser.parse_args(argv)
    ways = [way for way in args.ways.split(",") if way]
    unknown = sorted(set(ways) - set(WAYS))
    if unknown:
        parser.error(f"unknown ways {unknown}")
    work = (pathlib.Path(args.keep) if args.keep
            else pathlib.Path(tempfile.mkdtemp(prefix="ilc_fuzz_")))
    work.mkdir(parents=True, exist_ok=True)
    began = time.perf_counter()
    scenario = load_scenario([SCENARIO], list(SHORT))
    bases = write_bases(work, scenario)
    expected = expected_from(bases, scenario, work)
    originals = {name: rosbags_messages(bases[name]) for name in ("mcap", "unverified")}
    cases = make_cases(work, bases, args.cases, args.seed)
    unverified = [_mutated(work, bases, "unverified", kind, args.cases + i, args.seed)
                  for i, kind in enumerate(KINDS * 2)]
    rig = NodeRig(work, args.case_timeout, args.verbose) if "node" in ways else None
    slow = []
    try:
        for case in cases:
            for way in ways:
                started = time.perf_counter()
                if way == "reader":
                    feed_reader(case, expected)
                elif way == "learn":
                    feed_learn(case, expected, work, scenario)
                else:
                    rig.feed(case, expected, scenario)
                if time.perf_counter() - started > args.case_timeout:
                    slow.append(f"case {case.index} took {time.perf_counter() - started:.1f} s "
                                f"in {way}")
            feed_parser(case, originals)
            if (case.index + 1) % 50 == 0:
                print(f"[fuzz] {case.index + 1} of {len(cases)} cases, "
                      f"{time.perf_counter() - began:.0f} s",
                      file=sys.stderr, flush=True)
        for case in unverified:
            feed_reader(case, expected)
            feed_reader(case, expected, require_digest=True)
            feed_parser(case, originals)
    finally:
        if rig is not None:
            rig.close()
    print(table(cases, f"{len(cases)} mutated bags with a check (MCAP and sqlite3 sealed by our "
                       f"writer, rosbag2's MCAP with CRCs), seed {args.seed}"))
    print()
    print(table(unverified, f"{len(unverified)} mutated bags with no check at all (a user's "
                            "recording: no seal, no CRC), read without and with "
                            "trial.require_digest"))
    fed = collections.Counter(c.parser.value for c in cases + unverified if c.parser is not None)
    print(f"\nthe bulk MCAP parser, fed {sum(fed.values())} mutated MCAP files without the seal: "
          + ", ".join(f"{n} {outcome}" for outcome, n in sorted(fed.items())))
    violations = [f"case {c.index} ({c.base}, {c.kind}: {c.description}) {way}: {o.value}: "
                  f"{c.details.get(way, '')}"
                  for c in cases + unverified for way, o in c.outcomes.items() if o.violation]
    violations += [f"case {c.index} ({c.kind}) reader+require_digest: accepted"
                   for c in unverified
                   if c.outcomes["reader+require_digest"] is not Outcome.REFUSED]
    violations += [f"case {c.index} ({c.base}, {c.kind}) bulk parser: {c.parser.value}: "
                   f"{c.parser_detail}" for c in cases + unverified
                   if c.parser is not None and c.parser.violation]
    violations += slow
    print(f"\n{len(cases) + len(unverified)} cases in {time.perf_counter() - began:.0f} s; "
          f"{len(violations)} invariant(s) broken")
    for line in violations[:40]:
        print("  " + line)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({
            "seed": args.seed, "ways": ways, "violations": violations,
            "cases": [{"index": c.index, "base": c.base, "kind": c.kind,
                       "description": c.description,
                       "outcomes": {w: o.value for w, o in c.outcomes.items()},
                       "details": c.details,
                       "parser": None if c.parser is None else c.parser.value}
                      for c in cases + unverified]}, indent=1))
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if violations else 0


if __name__ == "__main__":
    sys.exit(main())
