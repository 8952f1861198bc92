"""Bag fuzzing, the CI-run version of scripts/fuzz_bags.py: 126 seeded mutations of real trial
bags (MCAP and sqlite3 sealed by our writer, rosbag2's MCAP layout with CRCs), each fed to the
reader, to `ilc learn`, and to the running learner node through ~/learn_from_bag and
trial_finished; and the same mutations of a bag nothing can check. Not one is accepted with data
that differ."""

import os

import pytest

from ilc_core.trial_bag.mutations import KINDS, REWRITES
from ilc_ros.ros_domain import claim_domain_id
from ilc_test_support import run_json_script

pytestmark = pytest.mark.slow
# The first 126 of the script's 300 seeded cases (each mutation kind twice on each of the three
# layouts): the 300 of docs/reliability.md take 2-4 minutes here, too long for CI's 20.
CASES = 126


@pytest.fixture(scope="module")
def fuzzed():
    with claim_domain_id() as domain_id:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        return run_json_script("scripts/fuzz_bags.py", "--cases", CASES, "--seed", 1, env=env,
                               timeout=1200)


def test_no_mutated_bag_is_accepted_with_changed_data_nor_crashes_or_hangs_anything(fuzzed):
    run, result = fuzzed
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert result["violations"] == []
    checked = [case for case in result["cases"] if case["base"] != "unverified"]
    assert len(checked) == CASES
    ways = {"reader", "learn", "node:learn_from_bag", "node:trial_finished"}
    assert all(set(case["outcomes"]) == ways for case in checked)
    sealed = [case for case in checked if case["base"] != "mcap_crc"]
    assert {outcome for case in sealed for outcome in case["outcomes"].values()} <= {
        "refused", "accepted, identical"}
    # rewriting a rosbag2 MCAP's messages (another writer) drops its CRCs: then it reads as
    # unverified, warned
    warned = [case for case in checked
              if "accepted unverified, warned" in case["outcomes"].values()]
    assert all(case["base"] == "mcap_crc" and case["kind"] in REWRITES for case in warned)
    assert {case["kind"] for case in checked} == set(KINDS)
    assert {case["base"] for case in checked} == {"mcap", "sqlite3", "mcap_crc"}
    # every byte-level change of a sealed bag is refused, by the seal, in every way
    for case in checked:
        if case["base"] != "mcap_crc" and case["kind"] in ("truncate", "bit_flip_anywhere",
                                                           "byte_run", "metadata_count_lie",
                                                           "nan_inf"):
            assert set(case["outcomes"].values()) == {"refused"}, case
            assert "digest" in case["details"]["reader"], case
    assert "0 invariant(s) broken" in run.stdout


def test_a_bag_nothing_can_check_is_refused_under_require_digest_else_learned_with_a_warning(
        fuzzed):
    _, result = fuzzed
    unverified = [case for case in result["cases"] if case["base"] == "unverified"]
    assert len(unverified) >= 40
    assert all(case["outcomes"]["reader+require_digest"] == "refused" for case in unverified)
    # every bag the reader would learn from without the option is refused for its missing digest
    # (the others are refused as they are without it: an unreadable metadata.yaml, another trial's
    # bag)
    learnable = [case for case in unverified if case["outcomes"]["reader"] != "refused"]
    assert learnable and all(
        "trial.require_digest is set" in case["details"]["reader+require_digest"]
        for case in learnable)
    assert {case["outcomes"]["reader"] for case in unverified} <= {
        "refused", "accepted, identical", "accepted unverified, warned"}
