"""The trial sequence's phases (``trial_loop.Phase``) and which may follow which, checked: the
runner (trial_runner.py) changes phase only through :meth:`PhaseMachine.enter`, and a transition
``TRANSITIONS`` does not list raises IllegalTransition. What a trial gathers on its way is one
``TrialInProgress``, made at its start and dropped once its recording is handed to the bag
writer; ``announcement`` and ``not_recorded`` say how it ended. No rclpy here.
"""

from __future__ import annotations

import dataclasses
import traceback
from typing import TYPE_CHECKING, FrozenSet, List, Mapping, Optional, Tuple

from ilc_core.trial_bag import OUTCOME_ABORTED, OUTCOME_COMPLETE, TrialRecording

from .bag_writer import WrittenBag
from .bags import BagNotWritten
from .feedforward import MemoryChoice, zero_memory
from .trial_loop import Phase, TrialLoop

if TYPE_CHECKING:  # settings.py imports the node's parameter table, with rclpy
    from .settings import Controller

TRANSITIONS: Mapping[Phase, FrozenSet[Phase]] = {
    Phase.IDLE: frozenset({Phase.FETCHING}),
    Phase.FETCHING: frozenset({Phase.HANDING_OVER, Phase.WRITING}),
    Phase.HANDING_OVER: frozenset({Phase.RESETTING, Phase.MOVING, Phase.RUNNING, Phase.WRITING}),
    Phase.RESETTING: frozenset({Phase.RUNNING, Phase.WRITING}),
    Phase.MOVING: frozenset({Phase.RUNNING, Phase.WRITING}),
    Phase.RUNNING: frozenset({Phase.WRITING}),
    Phase.WRITING: frozenset({Phase.IDLE}),
}
UNDER_WAY = frozenset(TRANSITIONS) - {Phase.IDLE, Phase.WRITING}  # a trial that can be aborted
COMMANDING = frozenset({Phase.RUNNING, Phase.MOVING})             # the trial commands the robot


def said(phase: Phase) -> str:
    """The phase as the node's messages say it: the wait for the hand-over is part of fetching the
    memory there, as it was before it was a phase of its own."""
    return Phase.FETCHING.value if phase is Phase.HANDING_OVER else phase.value


class IllegalTransition(Exception):
    """A call the trial sequence has no transition for in its phase (a bug of the caller's)."""


class PhaseMachine:
    """The current phase, changed only along ``TRANSITIONS``."""

    def __init__(self, phase: Phase = Phase.IDLE):
        self.phase = phase

    def enter(self, phase: Phase) -> None:
        if phase not in TRANSITIONS[self.phase]:
            raise IllegalTransition(f"no transition from {self.phase.name} to {phase.name}")
        self.phase = phase

    def expect(self, phase: Phase, event: str) -> None:
        """IllegalTransition unless in ``phase``: ``event`` belongs to that phase alone."""
        if self.phase is not phase:
            raise IllegalTransition(f"{event} while {self.phase.name} (expected {phase.name})")


@dataclasses.dataclass
class TrialInProgress:
    """What the trial under way has gathered, from its start to the hand-over of its recording."""

    index: int
    fallback: str = "none"                 # about a silent learner: none | wait | hold | zero
    choice: Optional[MemoryChoice] = None
    memory_stamp_ns: Optional[int] = None  # ROS time its memory was published on ~/memory_played
    loop: Optional[TrialLoop] = None       # the trial's (RUNNING), the repositioning's (MOVING)
    reset_stamp_ns: Optional[int] = None   # RUNNING: states skipped until the topic's copy of it
    running_since: Optional[float] = None  # the runner's clock when it began running
    during_reset: List[bytes] = dataclasses.field(default_factory=list)  # states while RESETTING

    def hand_over(self, controller: Controller, running: bool, outcome: str, reason: str,
                  node_name: str) -> TrialRecording:
        """The trial's recording for the bag writer (``TrialLoop.hand_over``): its loop's if it was
        ``running``, else an empty one with its memory (zeros saying ``reason`` if it had none)."""
        s, reference, k = controller.settings, controller.reference, self.index
        loop = self.loop
        if loop is None or self.choice is None or not running:
            choice = self.choice or zero_memory(s.joints, s.sample_period, reference.n_samples,
                                                s.injection, k, "none", reason)
            loop = TrialLoop(controller.law, reference, choice, k)
        recording = loop.hand_over(outcome, reason, {
            "ilc.controller": str(s.controller_type), "ilc.node": node_name,
            "ilc.reference": reference.description or str(controller.values["reference.type"]),
            "ilc.learner_fallback": self.fallback})
        recording.memory_stamp_ns = self.memory_stamp_ns
        return recording


def announcement(recording: TrialRecording, timing: Mapping[str, float],
                 written: WrittenBag) -> str:
    """The log line of a trial announced on trial_finished (``timing``: the runner's
    last_timing)."""
    why = f": {recording.abort_reason}" if recording.abort_reason else ""
    bag = "not written" if written.failure else "written"
    return (f"trial {recording.trial_index} {recording.outcome}{why} ({recording.n_recorded} of "
            f"{recording.n_samples} samples, {timing['simulated_s']:.3f} s simulated in "
            f"{timing['loop_wall_s']:.3f} s wall, bag {bag} in {timing['bag_write_s']:.3f} s) -> "
            f"{written.path}")


def not_recorded(recording: TrialRecording, error: BagNotWritten) -> Tuple[TrialRecording, str]:
    """(the trial whose bag could not be written as announced: aborted, saying why (a trial learned
    from nothing would be lost); its error line for the log, with the traceback if it is a bug)."""
    k = recording.trial_index
    if error.is_a_bug:
        line = f"trial {k}: {error}:\n{''.join(traceback.format_exception(error.cause))}"
    else:
        line = f"trial {k}: {error}; the trial sequence stops (free space, then ~/run_trial)"
    complete = recording.outcome == OUTCOME_COMPLETE
    reason = str(error) if complete else f"{recording.abort_reason}; {error}"
    return dataclasses.replace(recording, outcome=OUTCOME_ABORTED, abort_reason=reason), line
