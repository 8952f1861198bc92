"""A trial played straight on a simulator object, without ROS: the same TrialLoop the node runs,
one ``step()`` of the physics per command. The ROS node in lockstep must reproduce it bit for
bit (the tests compare them), and the benchmark uses it as the ceiling.
"""

from __future__ import annotations

from ilc_core.trial_bag import OUTCOME_COMPLETE

from .trial_loop import TrialAborted, TrialLoop


def play_trial(simulator, loop: TrialLoop, reset: bool = True):
    """Reset ``simulator`` (an ArmSimulator) to the reference's start and run ``loop`` to its end.

    Returns ``loop.recording(...)``: complete, or aborted with the reason the loop gave.
    """
    if reset:
        start = dict(zip(loop.law.tracked, loop.reference.position[0].tolist()))
        state = simulator.reset(start)
    else:
        state = simulator.state()
    names = list(state.names)
    actuated = list(loop.law.actuated)
    period_ns = loop.reference.sample_period * 1e9
    while not loop.finished:
        stamp_ns = int(round(state.time * 1e9))
        try:
            command = loop.step(stamp_ns, names, state.positions, state.velocities)
        except TrialAborted as error:
            return loop.recording("aborted", str(error))
        simulator.set_efforts_by_name(actuated, command, state.time)
        state = simulator.step()
        assert abs(state.time * 1e9 - stamp_ns - period_ns) < 1.0, \
            "simulator period differs from the loop's"
    return loop.recording(OUTCOME_COMPLETE)
