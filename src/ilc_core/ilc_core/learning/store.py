"""The learner's memory store: every trial's memory, report and provenance, crash-safe.

Layout of a store directory::

    store.json                 the manifest: scenario identity, which memory is for which trial,
                               the best memory, the divergence guard's state (the commit point)
    memories/memory_0003/      a rosbag2 bag (MCAP) holding one ilc_msgs/FeedforwardMemory: the
                               memory for trial 3 with its provenance (Foxglove and
                               `ros2 bag info` open it; ``read_memory`` reads it back)
    reports/trial_0002.json    what the learner made of trial 2 (LearningReport)
    law_state/after_0002.npz   the law's own estimate after learning from trial 2, for the laws
                               that keep one (Oh-Bien-Suh's recursive least squares)
    floor_state/after_0002.npz the noise floor estimator's state after trial 2
                               (``ilc_core.noise_floor.FloorEstimator.state``)

Every write is atomic: a file is written under a temporary name, fsynced, renamed over its
final name, and the directory fsynced; a memory bag is written as a temporary directory and
renamed the same way. The manifest is written last, so a crash at any instant leaves the last
committed manifest and every file it names intact; a memory or report written after it
(before the crash) is not named by it, is ignored, and is replaced by the next commit.

A write that fails (a full disk, a quota, a read-only file system) is not a crash: the commit
raises StoreError naming the file and the reason, the files it had written and no manifest names
are removed (so that freeing space is enough for the next commit), and ``state`` stays the last
committed one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import pathlib
import shutil
from typing import AbstractSet, BinaryIO, Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from ilc_core.learning.records import LearningReport, ScenarioIdentity
from ilc_core.memory_message import memory_from_message
from ilc_core.trial import ILCInputError, Memory
from ilc_core.trial_bag.schema import FEEDFORWARD_MEMORY, LATCHED_QOS, typestore
from ilc_core.trial_bag.writer import memory_message

SCHEMA = "ilc_memory_store/1"
MANIFEST = "store.json"
MEMORY_TOPIC = "/feedforward_memory"
SUBDIRECTORIES = ("memories", "reports", "law_state", "floor_state")
# written the same way as the law's state: named by the manifest, one file per commit
STATE_FILES = ("law_state", "floor_state")


class StoreError(ILCInputError):
    """A store that cannot be used: another scenario's, damaged, or not writable."""


class StoreWriteError(StoreError):
    """A write the store's file system refused (full, over quota, read-only): the last committed
    state is unchanged, and the same commit can be made again once the cause is gone."""


@dataclasses.dataclass(frozen=True)
class BestMemory:
    """The memory that gave the smallest error so far, and that error (RMS over joints)."""

    memory_id: int
    trial_index: int
    error_norm: float
    # the measured floor's error norm, and the spread of one trial's norm, when this trial was
    # learned (None: no estimate yet): the guard's reference and unit (``guard``)
    floor_norm: Optional[float] = None
    spread: Optional[float] = None


@dataclasses.dataclass(frozen=True)
class StoreState:
    """What the manifest commits. ``memory_for[k]`` is the memory (by the trial it was learned
    for; 0 = zeros) the learner serves for trial k; ``next_trial_index`` the trial whose memory is
    the one in force; ``narrowings`` how often the guard has narrowed the learning bandwidth;
    ``rollbacks`` how often it rolled back (past ``guard.max_rollbacks`` learning stops:
    ``frozen``)."""

    next_trial_index: int = 1
    memory_for: Mapping[int, int] = dataclasses.field(default_factory=lambda: {1: 0})
    learned: Tuple[int, ...] = ()
    memories: Tuple[int, ...] = ()
    best: Optional[BestMemory] = None
    growth_streak: int = 0
    narrowings: int = 0
    rollbacks: int = 0
    frozen: bool = False
    # file under law_state/ with the law's estimate, if it keeps one
    law_state: Optional[str] = None
    # file under floor_state/ with the noise floor estimator's state
    floor_state: Optional[str] = None

    @property
    def memory_in_force(self) -> int:
        return self.memory_for[self.next_trial_index]

    def to_dict(self) -> dict:
        return {"next_trial_index": self.next_trial_index,
                "memory_for": {str(k): v for k, v in sorted(self.memory_for.items())},
                "learned": list(self.learned), "memories": list(self.memories),
                "best": None if self.best is None else dataclasses.asdict(self.best),
                "growth_streak": self.growth_streak, "narrowings": self.narrowings,
                "rollbacks": self.rollbacks, "frozen": self.frozen, "law_state": self.law_state,
                "floor_state": self.floor_state}

    @classmethod
    def from_dict(cls, data: Mapping) -> "StoreState":
        return cls(next_trial_index=int(data["next_trial_index"]),
                   memory_for={int(k): int(v) for k, v in data["memory_for"].items()},
                   learned=tuple(int(k) for k in data["learned"]),
                   memories=tuple(int(k) for k in data["memories"]),
                   best=None if data.get("best") is None else BestMemory(**data["best"]),
                   growth_streak=int(data.get("growth_streak", 0)),
                   narrowings=int(data.get("narrowings", 0)),
                   rollbacks=int(data.get("rollbacks", 0)), frozen=bool(data.get("frozen", False)),
                   law_state=data.get("law_state"), floor_state=data.get("floor_state"))


# ------------------------------------------------------------------------------- atomic writes
def _fsync_directory(path: pathlib.Path) -> None:
    descriptor = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def _fsync_tree(path: pathlib.Path) -> None:
    for item in sorted(path.rglob("*")):
        if item.is_file():
            with open(item, "rb") as handle:
                os.fsync(handle.fileno())
    _fsync_directory(path)


def _atomic_write(path: pathlib.Path, write: Callable[[BinaryIO], None]) -> None:
    """``path`` holds either its old content or what ``write`` writes, whenever the process dies;
    a write that fails removes its temporary file (a crash leaves it, for the next commit to
    replace)."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        with open(temporary, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        _remove(temporary)
        raise
    _fsync_directory(path.parent)


def atomic_write_text(path: pathlib.Path, text: str) -> None:
    """``path`` holds either its old content or ``text``, whenever the process dies."""
    _atomic_write(path, lambda handle: handle.write(text.encode()))


def _atomic_write_arrays(path: pathlib.Path, arrays: Mapping[str, np.ndarray]) -> None:
    _atomic_write(path, lambda handle: np.savez(handle, **{key: np.asarray(value)
                                                           for key, value in arrays.items()}))


def _reason(error: OSError) -> str:
    """An OSError's own words ("No space left on device"), without the errno and path Python
    adds."""
    return error.strerror or str(error) or type(error).__name__


def _remove(path: pathlib.Path) -> None:
    """Best effort: a file or directory tree gone (one that cannot be removed is left to the next
    commit)."""
    with contextlib.suppress(OSError):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


def _replace_directory(temporary: pathlib.Path, target: pathlib.Path) -> None:
    _fsync_tree(temporary)
    # left by a commit that died before its manifest: not committed, replace it
    if target.exists():
        shutil.rmtree(target)
    os.rename(temporary, target)
    _fsync_directory(target.parent)


# ------------------------------------------------------------------------------- memory bags
def write_memory_bag(path: pathlib.Path, memory: Memory, stamp_ns: int = 0, store=None) -> None:
    """``memory`` as a one-message rosbag2 bag (MCAP) at ``path`` (a new directory)."""
    store = store or typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.set_custom_data("ilc.schema", SCHEMA)
        writer.set_custom_data("ilc.memory_trial_index", str(memory.trial_index))
        connection = writer.add_connection(MEMORY_TOPIC, FEEDFORWARD_MEMORY, typestore=store,
                                           offered_qos_profiles=[LATCHED_QOS])
        message = memory_message(store, memory, stamp_ns)
        writer.write(connection, int(stamp_ns),
                     bytes(store.serialize_cdr(message, FEEDFORWARD_MEMORY)))


def read_memory(path) -> Memory:
    """The memory of a bag written by ``write_memory_bag`` (or any bag with one
    FeedforwardMemory)."""
    path = pathlib.Path(path)
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            connections = [c for c in reader.connections if c.msgtype == FEEDFORWARD_MEMORY]
            messages = [reader.deserialize(raw, c.msgtype)
                        for c, _, raw in reader.messages(connections)]
    except Exception as error:  # rosbags raises several kinds for a damaged bag
        raise StoreError(f"{path}: cannot read the memory "
                         f"({type(error).__name__}: {error})") from error
    if len(messages) != 1:
        raise StoreError(f"{path}: expected one {FEEDFORWARD_MEMORY} message, "
                         f"found {len(messages)}")
    return memory_from_message(messages[0])


# ------------------------------------------------------------------------------- the store
class MemoryStore:
    """A store directory for one scenario (``identity``); created when empty, else reloaded."""

    def __init__(self, directory, identity: ScenarioIdentity, create: bool = True):
        self.directory = pathlib.Path(directory)
        self.identity = identity
        self._typestore = typestore()
        self._memories: Dict[int, Memory] = {}
        manifest = self.directory / MANIFEST
        if manifest.is_file():
            self.state = self._load(manifest)
        elif create:
            try:
                for sub in SUBDIRECTORIES:
                    (self.directory / sub).mkdir(parents=True, exist_ok=True)
            except OSError as error:
                raise StoreError(f"memory store {self.directory}: "
                                 f"cannot create it ({error})") from None
            self.state = StoreState()
            self._write_manifest(self.state)
        else:
            raise StoreError(f"memory store {self.directory}: no {MANIFEST} (not a store)")

    # -------------------------------------------------------------------- reading
    def _load(self, manifest: pathlib.Path) -> StoreState:
        try:
            data = json.loads(manifest.read_text())
            if data.get("schema") != SCHEMA:
                raise StoreError(f"memory store {self.directory}: schema {data.get('schema')!r}, "
                                 f"expected {SCHEMA!r}")
            stored = ScenarioIdentity.from_dict(data["identity"])
            state = StoreState.from_dict(data["state"])
        except StoreError:
            raise
        except (ValueError, KeyError, TypeError) as error:
            raise StoreError(f"memory store {self.directory}: damaged {MANIFEST} "
                             f"({type(error).__name__}: {error})") from None
        problem = stored.mismatch(self.identity)
        if problem:
            raise StoreError(f"memory store {self.directory} was made for another scenario "
                             f"({problem}): "
                             "refused, not mixed in; give another store directory or reset it")
        for memory_id in state.memories:
            if not self.memory_path(memory_id).is_dir():
                raise StoreError(f"memory store {self.directory}: "
                                 f"committed memory {self.memory_path(memory_id)} is missing")
        for kind in STATE_FILES:
            name = getattr(state, kind)
            if name is not None and not (self.directory / kind / name).is_file():
                raise StoreError(f"memory store {self.directory}: "
                                 f"committed {kind.replace('_', ' ')} {name} is missing")
        return state

    def law_state(self) -> Optional[Dict[str, np.ndarray]]:
        """The law's own estimate as committed last (None for a law that keeps none)."""
        return self._state_arrays("law_state")

    def floor_state(self) -> Optional[Dict[str, np.ndarray]]:
        """The noise floor estimator's state as committed last (None: none committed)."""
        return self._state_arrays("floor_state")

    def _state_arrays(self, kind: str) -> Optional[Dict[str, np.ndarray]]:
        name = getattr(self.state, kind)
        if name is None:
            return None
        path = self.directory / kind / name
        try:
            with np.load(path, allow_pickle=False) as data:
                return {key: data[key] for key in data.files}
        except (OSError, ValueError) as error:
            raise StoreError(f"memory store {self.directory}: cannot read the "
                             f"{kind.replace('_', ' ')} {path} ({error})") from None

    def memory_path(self, memory_id: int) -> pathlib.Path:
        return self.directory / "memories" / f"memory_{memory_id:04d}"

    def report_path(self, trial_index: int) -> pathlib.Path:
        return self.directory / "reports" / f"trial_{trial_index:04d}.json"

    def memory(self, memory_id: int) -> Memory:
        """A committed memory by the trial it was learned for; 0 is the zero memory."""
        if memory_id == 0:
            identity = self.identity
            return Memory.zeros(identity.joint_names, identity.sample_period, identity.n_samples,
                                injection=identity.injection, trial_index=1)
        if memory_id not in self.state.memories:
            raise StoreError(f"memory store {self.directory}: no memory {memory_id} "
                             f"(stored: {list(self.state.memories)})")
        if memory_id not in self._memories:
            self._memories[memory_id] = read_memory(self.memory_path(memory_id))
        return self._memories[memory_id]

    def report(self, trial_index: int) -> LearningReport:
        try:
            return LearningReport.from_dict(json.loads(self.report_path(trial_index).read_text()))
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise StoreError(f"memory store {self.directory}: "
                             f"cannot read the report of trial {trial_index} "
                             f"({type(error).__name__}: {error})") from None

    def reports(self) -> List[LearningReport]:
        return [self.report(k) for k in self.state.learned]

    # -------------------------------------------------------------------- committing
    def commit(self, state: StoreState, report: Optional[LearningReport] = None,
               memory: Optional[Memory] = None, stamp_ns: int = 0,
               law_state: Optional[Mapping[str, np.ndarray]] = None,
               floor_state: Optional[Mapping[str, np.ndarray]] = None) -> None:
        """Make ``state`` (and the new ``report``/``memory``/``law_state``/``floor_state`` it
        names) the store's content, atomically. A write that fails raises StoreError and changes
        nothing committed."""
        if memory is not None and memory.trial_index in self.state.memories:
            raise StoreError(f"memory store {self.directory}: "
                             f"a memory for trial {memory.trial_index} is already committed; "
                             "committed memories are never overwritten")
        arrays = {kind: value for kind, value in (("law_state", law_state),
                                                  ("floor_state", floor_state))
                  if value is not None}
        for kind in arrays:
            state = dataclasses.replace(state, **{
                kind: f"after_{report.trial_index if report is not None else 0:04d}.npz"})
        # written by this commit, named by no committed manifest
        uncommitted: List[pathlib.Path] = []
        target = self.directory / MANIFEST
        try:
            if memory is not None:
                target = self.memory_path(memory.trial_index)
                temporary = target.with_name(
                    f".memory_{memory.trial_index:04d}.{os.getpid()}.partial")
                uncommitted += [temporary, target]
                _remove(temporary)
                write_memory_bag(temporary, memory, stamp_ns, self._typestore)
                _replace_directory(temporary, target)
            if report is not None:
                target = self.report_path(report.trial_index)
                if report.trial_index not in self.state.learned:
                    uncommitted.append(target)
                atomic_write_text(target, json.dumps(report.to_dict(), indent=1))
            for kind, values in arrays.items():
                target = self.directory / kind / getattr(state, kind)
                if getattr(state, kind) != getattr(self.state, kind):
                    uncommitted.append(target)
                target.parent.mkdir(exist_ok=True)  # a store made before it had this directory
                _atomic_write_arrays(target, values)
            target = self.directory / MANIFEST
            atomic_write_text(target, self._manifest_text(state))
        except OSError as error:
            raise self._failed_commit(state, target, error, uncommitted) from None
        if memory is not None:
            self._memories[memory.trial_index] = memory
        superseded = self.state.floor_state
        self.state = state
        # The floor estimator's state is no history (a memory is): only the one the manifest
        # names is ever read again, and each is megabytes on a long trial. The superseded one
        # goes once the manifest no longer names it (a crash before leaves a file nothing
        # names, which ``prune`` removes).
        if superseded is not None and superseded != state.floor_state:
            _remove(self.directory / "floor_state" / superseded)

    def _failed_commit(self, state: StoreState, target: pathlib.Path, error: OSError,
                       uncommitted: List[pathlib.Path]) -> StoreError:
        """The StoreError of a commit whose write of ``target`` failed, after cleaning up."""
        reason = _reason(error)
        try:
            on_disk = StoreState.from_dict(
                json.loads((self.directory / MANIFEST).read_text())["state"])
        except (OSError, ValueError, KeyError, TypeError):
            on_disk = None  # unreadable now: remove nothing a manifest might name
        # only the last fsync failed
        if target.name == MANIFEST and state != self.state and on_disk == state:
            self.state = state
            return StoreError(f"memory store {self.directory}: the commit is in {MANIFEST}, "
                              f"but its directory could not be synced ({reason}): "
                              f"it may not survive a power loss")
        if on_disk == self.state:  # as committed before: nothing written here is named by it
            for path in uncommitted:
                _remove(path)
        return StoreWriteError(f"memory store {self.directory}: cannot write {target} "
                               f"({reason}); the last committed state is unchanged")

    def _manifest_text(self, state: StoreState) -> str:
        return json.dumps({"schema": SCHEMA, "identity": self.identity.to_dict(),
                           "state": state.to_dict()}, indent=1)

    def _write_manifest(self, state: StoreState) -> None:
        try:
            atomic_write_text(self.directory / MANIFEST, self._manifest_text(state))
        except OSError as error:
            raise StoreWriteError(f"memory store {self.directory}: cannot write "
                                  f"{self.directory / MANIFEST} ({_reason(error)}); "
                                  f"the last committed state is unchanged") from None

    def prune(self, keep: AbstractSet[int]) -> int:
        """Forget the committed memories not in ``keep`` (the retention policy's choice) and the
        law states no manifest names any more: the manifest first, then the files, so a crash in
        between leaves only files nothing names. Returns how many memories went."""
        gone = [memory_id for memory_id in self.state.memories if memory_id not in keep]
        if gone:
            state = dataclasses.replace(self.state, memories=tuple(m for m in self.state.memories
                                                                   if m in keep))
            self._write_manifest(state)
            self.state = state
            for memory_id in gone:
                self._memories.pop(memory_id, None)
                _remove(self.memory_path(memory_id))
        for kind in STATE_FILES:
            for old in (self.directory / kind).glob("after_*.npz"):
                if old.name != getattr(self.state, kind):
                    _remove(old)
        return len(gone)

    def reset(self) -> None:
        """Forget every memory and report (the files go, the manifest first)."""
        self._write_manifest(StoreState())
        self.state = StoreState()
        self._memories.clear()
        for sub in SUBDIRECTORIES:
            with contextlib.suppress(FileNotFoundError):
                shutil.rmtree(self.directory / sub)
            (self.directory / sub).mkdir()
