"""A service whose answer may come later, from another callback, on a single-threaded executor.

rclpy sends whatever a service callback returns, at once. An ``async`` callback that awaits a
future would let the answer wait, but rclpy 7.1.6's executors re-run a waiting coroutine on every
spin and never wait for other work, so the event the coroutine waits for never comes (measured
here: the node starves). A blocking wait needs a multi-threaded executor, which collapses at
kHz rates in this rclpy. So the callback returns ``DeferredService.LATER``-marked response
placeholder instead (``defer``): the request's header is kept, and ``answer(ticket, response)``
sends the response when the node is ready, from any callback of the same executor.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Dict, Optional

from rclpy.node import Node


@dataclasses.dataclass
class Ticket:
    """A request whose answer is deferred; ``header`` is filled in when rclpy hands it over."""

    request: Any
    placeholder: Any
    header: Any = None
    answered: bool = False


class DeferredService:
    """``node.create_service`` whose callback may return ``self.defer(request, response).placeholder``."""

    def __init__(self, node: Node, srv_type, name: str, callback: Callable):
        self._service = node.create_service(srv_type, name, callback)
        self._send = self._service.send_response
        self._waiting: Dict[int, Ticket] = {}
        self._service.send_response = self._intercept  # rclpy sends through this, right after the callback

    @property
    def service(self):
        return self._service

    def defer(self, request, response) -> Ticket:
        """Called in the callback, which then returns ``ticket.placeholder``: the request is
        answered by ``answer(ticket, ...)`` later."""
        ticket = Ticket(request, response)
        self._waiting[id(response)] = ticket
        return ticket

    def _intercept(self, response, header) -> None:
        ticket: Optional[Ticket] = self._waiting.pop(id(response), None)
        if ticket is None or ticket.placeholder is not response:
            self._send(response, header)
        else:
            ticket.header = header

    def answer(self, ticket: Ticket, response) -> None:
        if ticket.answered:
            return
        ticket.answered = True
        if ticket.header is None:
            raise RuntimeError("a deferred request can only be answered after its callback returned")
        self._send(response, ticket.header)
