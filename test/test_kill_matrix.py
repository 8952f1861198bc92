"""The kill matrix, the CI-run version of scripts/kill_matrix.py: 2 seeded kills of each process
of the default layout of a learning run (the learner, the composed simulator+controller), which
between them take SIGKILL and SIGTERM in the learner's update, the store's commit, the bag write
and the trial. (The separate layout's simulator and controller alone take their kills in the
script's full matrix, docs/reliability.md: one reference run and 4 kills keep CI's time down.)
A dead learner is started again by ilc run, any other death is finished by ilc run --resume; not
one kill may lose or change a committed memory, learn from a partial or aborted bag, serve other
memories than an uninterrupted run, or play a memory that is not its trial's."""

import pytest

from ilc_test_support import run_json_script

pytestmark = pytest.mark.slow
KINDS = ("learner", "sim_and_controller")


@pytest.fixture(scope="module")
def matrix():
    return run_json_script("scripts/kill_matrix.py", "--kills", 2, "--trials", 3,
                           "--seed", 1, "--kinds", ",".join(KINDS))


def test_no_kill_of_any_process_breaks_an_invariant(matrix):
    run, result = matrix
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert result["violations"] == []
    cases = result["cases"]
    assert [case["kind"] for case in cases] == [kind for kind in KINDS for _ in range(2)]
    assert all(case["outcome"] in ("recovered", "missed") for case in cases)
    assert {case["signal"] for case in cases} == {"SIGKILL", "SIGTERM"}
    assert {case["point"] for case in cases} == {"trial", "bag_write", "update", "commit"}
    learner = [case for case in cases if case["kind"] == "learner"]
    assert [(case["point"], case["signal"]) for case in learner] == [("update", "SIGKILL"),
                                                                     ("commit", "SIGTERM")]
    landed = [case for case in cases if case["outcome"] == "recovered"]
    # a phase missed (the machine stalled) is tried again
    assert len(landed) >= len(cases) // 2, run.stdout
    assert all(case["recovery"].startswith("learner started again 1x")
               for case in landed if case["kind"] == "learner")
    assert all(case["recovery"] == "ilc run --resume"
               for case in landed if case["kind"] != "learner")
    assert "0 invariant(s) broken" in run.stdout
