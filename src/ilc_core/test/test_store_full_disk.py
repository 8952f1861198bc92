"""The memory store on a disk that fills up during a commit (a small tmpfs in a mount namespace of
the test's own): StoreError naming the file and the reason, nothing of the failed commit left
behind, the last committed state unchanged on disk and in memory, and the same commit going through
once space is freed. The disk is filled to leave 0, 1, 2, ... blocks free, so that each write of a
commit (the memory bag, the report, the law's estimate, the manifest) is the one that fails in some
run."""

import json
import pathlib
import sys
import textwrap

from ilc_test_support import run_on_small_disk
from learning_cases import environment_importing

SOURCE = pathlib.Path(__file__).resolve().parents[2]
WORKSPACE_TESTS = SOURCE.parent / "test"
# the child imports the sources, this directory's test helpers and the workspace's by plain import
CHILD_ENVIRONMENT = environment_importing(SOURCE / "ilc_core", SOURCE / "ilc_formats",
                                          pathlib.Path(__file__).parent, WORKSPACE_TESTS)

CHILD = textwrap.dedent("""
    import json, os, pathlib, sys
    import numpy as np
    from test_learning_store import IDENTITY, learned, memory, report
    from ilc_core.learning import MemoryStore, StoreError
    from ilc_test_support import FILLER, fill_disk

    disk = pathlib.Path(sys.argv[1])
    store = MemoryStore(disk / "store", IDENTITY)
    store.commit(learned(store.state, 1), report(1), memory(2),
                 law_state={"estimate": np.ones(3)})
    committed, manifest = store.state, (disk / "store" / "store.json").read_bytes()


    def files():
        return sorted(str(p.relative_to(disk)) for p in disk.rglob("*") if p.name != FILLER)


    before, block, runs = files(), os.statvfs(disk).f_frsize, []
    for blocks in range(64):
        filler = fill_disk(disk, leave_bytes=blocks * block)
        try:
            store.commit(learned(committed, 2), report(2), memory(3, seed=5),
                         law_state={"estimate": np.zeros(3)})
        except StoreError as error:
            # the files as the failed commit left them, with room to look at them
            filler.unlink()
            again = MemoryStore(disk / "store", IDENTITY)
            manifest_now = (disk / "store" / "store.json").read_bytes()
            runs.append(dict(blocks=blocks, error=str(error), type=type(error).__name__,
                             left=files(), state_unchanged=store.state == committed,
                             reloaded_unchanged=again.state == committed,
                             manifest_unchanged=manifest_now == manifest,
                             memory_reads=bool(np.array_equal(again.memory(2).values,
                                                              memory(2).values)),
                             law_state=again.law_state()["estimate"].tolist()))
            continue
        filler.unlink()
        again = MemoryStore(disk / "store", IDENTITY)
        runs.append(dict(blocks=blocks,
                         committed=again.state == store.state and store.state.learned == (1, 2),
                         memory_reads=bool(np.array_equal(again.memory(3).values,
                                                          memory(3, seed=5).values)),
                         law_state=again.law_state()["estimate"].tolist(),
                         report=again.report(2) == report(2)))
        break
    print(json.dumps(dict(before=before, runs=runs)))
""")


def test_a_commit_on_a_full_disk_says_why_leaves_nothing_and_goes_through_once_space_is_freed(
        tmp_path):
    disk = tmp_path / "disk"
    result = run_on_small_disk(disk, "400k", [sys.executable, "-c", CHILD, disk],
                               env=CHILD_ENVIRONMENT)
    assert result.returncode == 0, result.stderr
    outcome = json.loads(result.stdout.strip().splitlines()[-1])
    *failed, last = outcome["runs"]
    # a full disk refuses the commit, in these words:
    assert failed and failed[0]["blocks"] == 0, outcome
    assert failed[0]["error"] == (f"memory store {disk / 'store'}: cannot write "
                                  f"{disk / 'store/memories/memory_0003'} (No space left on "
                                  "device); the last committed state is unchanged")
    for run in failed:
        assert run["type"] == "StoreWriteError", run
        assert "No space left on device" in run["error"] and run["error"].endswith(
            "; the last committed state is unchanged"), run
        # no partial memory bag, report or estimate left
        assert run["left"] == outcome["before"], run
        assert (run["state_unchanged"] and run["reloaded_unchanged"]
                and run["manifest_unchanged"]), run
        assert run["memory_reads"] and run["law_state"] == [1.0, 1.0, 1.0], run
    # every write of the commit was the failing one in some run, each named in the message
    named = {next(part for part in ("memories/memory_0003", "reports/trial_0002.json",
                                    "law_state/after_0002.npz", "store.json")
                  if part in run["error"]) for run in failed}
    assert named == {"memories/memory_0003", "reports/trial_0002.json", "law_state/after_0002.npz",
                     "store.json"}
    assert last.get("committed") and last["memory_reads"] and last["report"], outcome
    assert last["law_state"] == [0.0, 0.0, 0.0]
