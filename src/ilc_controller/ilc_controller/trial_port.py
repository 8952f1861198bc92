"""What the trial runner (trial_runner.py) asks of the world around it: the port the controller
node implements with its publishers, service clients, logger and ROS clock, and a test with
plain Python objects. No rclpy here.

The answers come back as calls on the runner: the learner's (``learner_answered``,
``learner_silent``), the reset service's (``reset_done``, ``reset_failed``, ``reset_silent``).
A request is asked again while it stays unanswered, until its timeout (service_call.py, in the
node); ``cancel_request`` drops the one under way, so that an answer to it never arrives.
"""

from __future__ import annotations

import dataclasses
import enum
import pathlib
from typing import TYPE_CHECKING, Protocol, Sequence, Tuple

import numpy as np

from ilc_core.trial import Memory
from ilc_core.trial_bag import TrialRecording

from .trial_loop import TrialLoop

if TYPE_CHECKING:  # settings.py imports the node's parameter table, with rclpy
    from .settings import Controller


class Severity(enum.Enum):
    """A log line's severity. The node logs each from a call site of its own: rclpy refuses a call
    site whose severity changes between calls."""

    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


def log_line(logger, severity: Severity, text: str) -> None:
    """``text`` in ``logger`` (an rclpy logger) at ``severity``: one call site per severity."""
    if severity is Severity.INFO:
        logger.info(text)
    elif severity is Severity.WARNING:
        logger.warning(text)
    else:
        logger.error(text)


@dataclasses.dataclass(frozen=True)
class Answer:
    """The runner's answer to a request of the operator's (~/abort_trial)."""

    success: bool
    message: str


class TrialPort(Protocol):
    """The runner's side effects, and the two things it reads from outside: the controller in force
    and the ROS clock."""

    def controller_for_trial(self, trial_index: int) -> Controller:
        """The controller trial ``trial_index`` plays: the run-time parameter changes made since
        the last trial applied (and said in the log)."""

    def request_memory(self, trial_index: int, joint_names: Sequence[str],
                       timeout: float) -> None:
        """Ask the learner (GetNextMemory) for the memory of ``trial_index`` in ``joint_names``'
        order; answered by ``learner_answered``, or ``learner_silent`` after ``timeout`` s."""

    def request_reset(self, joint_names: Sequence[str], positions: Sequence[float],
                      timeout: float) -> None:
        """Ask the robot (ResetJoints) to reset ``joint_names`` to ``positions``; answered by
        ``reset_done`` or ``reset_failed``, or ``reset_silent`` after ``timeout`` s."""

    def cancel_request(self) -> None:
        """Forget the request under way, if any: its answer, if one comes, is ignored."""

    def publish_command(self, stamp: Tuple[int, int], command: np.ndarray) -> None:
        """Send ``command`` (the actuated joints' efforts) stamped (sec, nanosec)."""

    def publish_signals(self, loop: TrialLoop, n: int, stamp: Tuple[int, int]) -> None:
        """Publish the per-step signals of sample ``n`` of ``loop`` (trial.publish_signals)."""

    def publish_memory_played(self, memory: Memory, stamp_ns: int) -> None:
        """Publish the memory a trial plays on ~/memory_played, stamped ``stamp_ns``."""

    def publish_trial_finished(self, recording: TrialRecording, path: pathlib.Path) -> None:
        """Announce ``recording``'s trial (its bag at ``path``) on trial_finished."""

    def log(self, severity: Severity, text: str) -> None:
        """One line in the node's log."""

    def ros_time_ns(self) -> int:
        """The node's ROS clock now (wall time, or simulation time under use_sim_time), in ns."""
