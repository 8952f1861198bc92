"""One pending call of an idempotent service, driven by the node's timer. No rclpy here.

The controller calls two services, the robot's reset and the learner's memory, both idempotent.
Each call is sent when the service is ready, sent again while it stays unanswered (right after
discovery a server can receive a request before it has matched the client's response reader,
and then the answer is lost: Fast DDS), and ends with the first answer to any of its requests
or, after ``timeout`` s of wall time, with ``on_timeout``.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Callable, List, Optional

# s: a slow server (a learner reading a bag) is asked again at most this often
RESEND_AFTER_MAX = 2.0
RESEND_AFTER_MIN = 0.05


@dataclasses.dataclass
class PendingCall:
    """A request to ``client`` (anything with ``service_is_ready()``, ``call_async(request)`` and
    ``srv_name``) awaiting its answer until ``deadline`` (``time.monotonic()``)."""

    client: Any
    request: Any
    deadline: float
    on_response: Callable[[Any], None]
    on_timeout: Callable[[], None]
    resend_after: float
    futures: List[Any] = dataclasses.field(default_factory=list)
    sent_at: Optional[float] = None

    @classmethod
    def start(cls, client, request, timeout: float, on_response, on_timeout,
              clock=time.monotonic) -> "PendingCall":
        resend = min(max(timeout / 4.0, RESEND_AFTER_MIN), RESEND_AFTER_MAX)
        return cls(client, request, clock() + timeout, on_response, on_timeout, resend)

    def owns(self, future) -> bool:
        return any(future is mine for mine in self.futures)

    def due(self, now: float) -> str:
        """What the timer should do now: 'send', 'timeout' or 'wait'."""
        if now > self.deadline:
            return "timeout"
        if self.sent_at is not None and now - self.sent_at <= self.resend_after:
            return "wait"
        return "send" if self.client.service_is_ready() else "wait"

    def send(self, now: float, on_done: Callable[[Any], None]) -> None:
        future = self.client.call_async(self.request)
        self.futures.append(future)
        self.sent_at = now
        future.add_done_callback(on_done)  # at once, not at the next tick

    def poll(self, now: float, on_done: Callable[[Any], None]) -> str:
        """Send (or send again) when due; returns what ``due`` said."""
        due = self.due(now)
        if due == "send":
            self.send(now, on_done)
        return due


class OneCallAtATime:
    """The node's call under way, at most one (a trial asks the learner, then the robot, never
    both at once): started, polled by the node's timer, answered through ``on_answer`` (the
    futures' done callback), or dropped (``cancel``) so that a late answer is ignored."""

    def __init__(self, clock=time.monotonic):
        self._pending: Optional[PendingCall] = None
        self._clock = clock

    def start(self, client, request, timeout: float, on_response, on_timeout) -> None:
        self._pending = PendingCall.start(client, request, timeout, on_response, on_timeout,
                                          clock=self._clock)
        self.poll()

    def cancel(self) -> None:
        self._pending = None

    def poll(self) -> None:
        pending = self._pending
        if pending is None:
            return
        if pending.poll(self._clock(), self.on_answer) == "timeout":
            self._pending = None  # not there, or silent: a late answer is ignored
            pending.on_timeout()

    def on_answer(self, future) -> None:
        pending = self._pending
        if pending is None or not pending.owns(future):
            return  # answered after its deadline, or the trial was aborted meanwhile
        self._pending = None
        pending.on_response(future.result())
