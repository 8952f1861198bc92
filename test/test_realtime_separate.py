"""The separate layout in real time: the installed controller following the installed simulator
(stepping_mode realtime), each in its own process, through bench/bench_realtime.py shortened to
one trial of the KUKA iiwa at its files' 100 Hz. What is asserted does not depend on the pace
(the machine is shared): the trial completes, its bag is written, and the simulator's late and
missed counts are reported and agree with the bag. How many are late is the benchmark's figure,
never asserted here."""

import pytest

from ilc_test_support import run_json_script


@pytest.mark.slow
def test_one_realtime_trial_in_two_processes_reports_late_and_missed_samples_that_add_up():
    run, found = run_json_script("bench/bench_realtime.py", "--robots", "kuka_iiwa_100hz",
                                 "--executors", "events", "--trials", "1", timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    (trial,) = found["trials"]
    assert trial["outcome"] == "complete", trial["outcome"]
    # the bag: the reference's 301 samples, each recorded state answered once, in order
    assert trial["samples"] == 301 and trial["bag_answers_every_state"]
    epoch = trial["epoch"]
    # the simulator's epoch is the trial: one reset, its state answered as sample 0, nothing
    # answered after the trial (between_trials.mode none), and every sample on time, late or
    # missed
    assert trial["resets"] == 1 and epoch["leading_unanswered"] == 0
    assert epoch["samples"] == trial["samples"]
    assert trial["on_time"] + trial["late"] + trial["missed"] == trial["samples"]
    assert epoch["on_time"] + epoch["late"] + epoch["missed"] == epoch["samples"]
    assert trial["consistent"] and epoch["unmatched"] == 0 and epoch["duplicates"] == 0
    assert min(trial["late"], trial["missed"], trial["overruns"], trial["missed_ticks"]) >= 0
    (alone,) = found["simulator_alone"]
    assert alone["steps_per_second"] > 0
    (baseline,) = found["baselines"]
    assert baseline["period_us"] == pytest.approx(1e4) and baseline["controller_step_us"] > 0
    assert "kuka_iiwa_100hz" in run.stdout and "late %" in run.stdout
