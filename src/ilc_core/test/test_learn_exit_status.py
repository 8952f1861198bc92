"""`ilc learn`'s exit status says whether every bag was learned from (0), some were and the others
rejected (3), or none were (4); 2 stays the status of bad input. Each case checks the one-line
summary, the --json "outcome" and what the store holds afterwards; --dry-run gives the status the
bags would give and leaves the store as it was."""

import json
import random

import pytest

from ilc_core import cli
from ilc_core.commands.learn import LearnStatus
from ilc_core.learning import Action, MemoryStore
from ilc_core.learning.admission import identity_of
from ilc_core.scenario.learning_run import run_learning
from ilc_core.trial_bag.mutations import mutate, unseal_bag
from learning_cases import SCENARIO_1989, SHORT, short_1989

SETS = [item for text in SHORT for item in ("--set", text)]


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """Trials 1 and 2 of the short 1989 scenario as the controller records them (``ilc simulate
    --record``), and each with a NaN written into one of its messages by the fuzzer's mutation,
    unsealed (a user's own recording) so that it is the NaN that is refused, not the seal."""
    root = tmp_path_factory.mktemp("bags")
    run_learning(short_1989(), 2, record=root / "good")
    for k, seed in ((1, 11), (2, 12)):
        name = f"trial_{k:04d}"
        mutate(root / "good" / name, root / "nan" / name, "nan_inf", random.Random(seed))
        unseal_bag(root / "nan" / name)
    return root


def learn(capsys, store, *bags, options=()):
    status = cli.main(["learn", *map(str, bags), "--params", str(SCENARIO_1989), *SETS,
                       "--store", str(store), *options])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def stored(store):
    return MemoryStore(store, identity_of(short_1989()), create=False)


def last_line(text):
    return text.strip().splitlines()[-1]


def test_every_bag_learned_from_is_status_0_and_the_store_holds_both_memories(
        bags, tmp_path, capsys):
    store = tmp_path / "store"
    status, out, err = learn(capsys, store, bags / "good")
    assert status == LearnStatus.ALL_LEARNED == 0, err
    assert last_line(out) == ("2 of 2 bag(s) learned from (2 updated), 0 rejected: exit status 0 "
                              "(all learned)")
    state = stored(store).state
    assert state.learned == (1, 2) and state.memories == (2, 3)
    assert state.memory_in_force == 3 and state.next_trial_index == 3


def test_a_nan_bag_beside_a_good_one_is_status_3_and_only_the_good_one_is_learned(bags, tmp_path,
                                                                                  capsys):
    store = tmp_path / "store"
    status, out, err = learn(capsys, store, bags / "good" / "trial_0001",
                             bags / "nan" / "trial_0002", options=["--json"])
    assert status == LearnStatus.SOME_REJECTED == 3, err
    result = json.loads(out)
    assert result["outcome"] == {"status": "some_rejected", "exit_status": 3, "learned": 1,
                                 "rejected": 1, "by_action": {"updated": 1, "rejected": 1},
                                 "dry_run": False}
    assert [trial["action"] for trial in result["trials"]] == ["updated", "rejected"]
    assert "non-finite" in result["trials"][1]["reason"]
    # with --json the table and the summary go to stderr
    assert last_line(err) == ("1 of 2 bag(s) learned from (1 updated), 1 rejected: exit status 3 "
                              "(some rejected)")
    memories = stored(store)
    # trial 2 ended without teaching anything: trial 3 plays the memory learned from trial 1
    assert memories.state.memories == (2,) and memories.state.memory_in_force == 2
    assert memories.report(1).action is Action.UPDATED
    assert memories.report(2).action is Action.REJECTED


def test_only_rejected_bags_are_status_4_and_the_store_learns_nothing(bags, tmp_path, capsys):
    store = tmp_path / "store"
    status, out, err = learn(capsys, store, bags / "nan")
    assert status == LearnStatus.NONE_LEARNED == 4, err
    assert last_line(out) == "0 of 2 bag(s) learned from, 2 rejected: exit status 4 (none learned)"
    state = stored(store).state
    assert state.memories == () and state.memory_in_force == 0
    assert state.next_trial_index == 3   # both trials ended, the zero memory stays in force


def test_bags_learned_already_are_rejected_so_learning_them_again_is_status_4(bags, tmp_path,
                                                                              capsys):
    store = tmp_path / "store"
    assert learn(capsys, store, bags / "good")[0] == LearnStatus.ALL_LEARNED
    before = stored(store).state
    status, out, _ = learn(capsys, store, bags / "good")
    assert status == LearnStatus.NONE_LEARNED
    assert "trial 1 was already learned from" in out
    assert stored(store).state == before


def test_a_dry_run_gives_the_status_the_bags_would_give_and_writes_nothing(bags, tmp_path,
                                                                           capsys):
    store = tmp_path / "store"
    status, out, err = learn(capsys, store, bags / "good" / "trial_0001",
                             bags / "nan" / "trial_0002", options=["--dry-run"])
    assert status == LearnStatus.SOME_REJECTED, err
    assert last_line(out) == ("dry run, nothing written: 1 of 2 bag(s) would be learned from "
                              "(1 updated), 1 rejected: exit status 3 (some rejected)")
    status, out, err = learn(capsys, store, bags / "good", options=["--dry-run", "--json"])
    assert status == LearnStatus.ALL_LEARNED, err
    assert json.loads(out)["outcome"]["dry_run"] is True
    state = stored(store).state
    assert state.learned == () and state.memories == () and state.next_trial_index == 1


def test_bad_input_keeps_the_commands_status_2(bags, tmp_path, capsys):
    status, _, err = learn(capsys, tmp_path / "store", tmp_path / "no_such_bag")
    assert status == LearnStatus.INPUT_ERROR == cli.INPUT_ERROR_STATUS == 2
    assert err.strip() == f"ilc learn: error: bag {str(tmp_path / 'no_such_bag')!r} does not exist"


def test_the_help_names_every_status(capsys):
    with pytest.raises(SystemExit):
        cli.main(["learn", "--help"])
    out = capsys.readouterr().out
    for status in LearnStatus:
        assert f"\n  {status:d}  " in out
