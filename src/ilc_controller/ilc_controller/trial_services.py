"""The services a trial runner calls before each trial, for both of this package's nodes
(``controller`` and ``trajectory_trials``): the learner's ``get_next_memory`` and, with
``reset.mode: service``, the robot's ``reset_joints``.

One call at a time (``service_call.OneCallAtATime``: asked again while silent, a late answer
ignored), polled by the node's timer, each answer handed to the node's runner: the runners'
``learner_answered``, ``learner_silent``, ``reset_failed``, ``reset_silent`` and ``reset_done``
are the same for both nodes; what ``reset_done`` takes besides the stamp differs, so the node
says it (``reset_state``).
"""

from __future__ import annotations

from typing import Any, Callable, Optional, Sequence, Tuple

from ilc_msgs.srv import GetNextMemory, ResetJoints
from rclpy.node import Node

from ilc_formats.stamps import to_nanoseconds

from .service_call import OneCallAtATime


class TrialServiceClients:
    """The learner's and the robot's service clients of ``node`` and the call under way.

    ``reset_service`` None: the node resets in another way (no reset client). ``reset_state``
    turns a successful ResetJoints answer's ``state`` into the extra arguments of the runner's
    ``reset_done`` after the stamp (nothing by default)."""

    def __init__(self, node: Node, learner_service: str, reset_service: Optional[str],
                 reset_state: Callable[[Any], Tuple] = lambda state: ()):
        self.learner_client = node.create_client(GetNextMemory, learner_service)
        self.reset_client = (node.create_client(ResetJoints, reset_service)
                             if reset_service is not None else None)
        self._calls = OneCallAtATime()  # the learner's or the robot's call under way
        self._reset_state = reset_state
        self._runner = None

    def serve(self, runner) -> None:
        """The runner the answers go to (it is made after the node's clients)."""
        self._runner = runner

    def request_memory(self, trial_index: int, joint_names: Sequence[str],
                       timeout: float) -> None:
        request = GetNextMemory.Request(trial_index=trial_index, joint_names=list(joint_names))
        self._calls.start(self.learner_client, request, timeout, self._on_memory_answer,
                          lambda: self._runner.learner_silent(self.learner_client.srv_name))

    def request_reset(self, joint_names: Sequence[str], positions: Sequence[float],
                      timeout: float) -> None:
        request = ResetJoints.Request(joint_names=list(joint_names), positions=list(positions))
        self._calls.start(self.reset_client, request, timeout, self._on_reset_answer,
                          lambda: self._runner.reset_silent(self.reset_client.srv_name))

    def cancel(self) -> None:
        self._calls.cancel()  # a late answer is ignored

    def poll(self) -> None:
        """Send, send again or time out the call under way (the node's timer)."""
        self._calls.poll()

    def _on_memory_answer(self, response) -> None:
        self._runner.learner_answered(response.success, response.memory, response.message)

    def _on_reset_answer(self, response) -> None:
        if not response.success:
            self._runner.reset_failed(response.message)
            return
        stamp = response.state.header.stamp
        self._runner.reset_done(to_nanoseconds(stamp.sec, stamp.nanosec),
                                *self._reset_state(response.state))


def answer_trigger(response, action: Callable[[], str]):
    """A std_srvs/Trigger answer: ``action()``'s text, or the RuntimeError's that refused it."""
    try:
        response.message, response.success = action(), True
    except RuntimeError as error:
        response.message, response.success = str(error), False
    return response
