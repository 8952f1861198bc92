"""A service whose answer may come later, from another callback of the same executor.

rclpy sends whatever a service callback returns, at once, and rclpy 7.1.6 offers no public way
to answer later on every executor the nodes may run on (``ilc_ros.rclpy_workarounds`` says what
was measured). So the callback returns the placeholder response of ``defer(request,
response)`` instead: the request's header is kept when rclpy goes to send the placeholder, and
``answer(ticket, response)`` sends the real response when the node is ready, from any callback
of the same executor.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Dict, Optional

from rclpy.node import Node

from .rclpy_workarounds import route_service_responses


@dataclasses.dataclass
class Ticket:
    """A request whose answer is deferred; ``header`` is filled in when rclpy hands it over."""

    request: Any
    placeholder: Any
    header: Any = None
    answered: bool = False


class DeferredService:
    """``node.create_service`` whose callback may answer later: it returns
    ``self.defer(request, response).placeholder``, and ``answer`` sends the response."""

    def __init__(self, node: Node, srv_type, name: str, callback: Callable):
        self._service = node.create_service(srv_type, name, callback)
        self._waiting: Dict[int, Ticket] = {}
        self._send = route_service_responses(self._service, self._keep_placeholder)

    @property
    def service(self):
        return self._service

    def defer(self, request, response) -> Ticket:
        """Called in the callback, which then returns ``ticket.placeholder``: the request is
        answered by ``answer(ticket, ...)`` later."""
        ticket = Ticket(request, response)
        self._waiting[id(response)] = ticket
        return ticket

    def _keep_placeholder(self, response, header) -> bool:
        """True (kept back, its header noted) for a deferred request's placeholder."""
        ticket: Optional[Ticket] = self._waiting.pop(id(response), None)
        if ticket is None or ticket.placeholder is not response:
            return False
        ticket.header = header
        return True

    def answer(self, ticket: Ticket, response) -> None:
        """Send ``response`` to the request of ``ticket`` (once: a second answer is ignored)."""
        if ticket.answered:
            return
        ticket.answered = True
        if ticket.header is None:
            raise RuntimeError("a deferred request can only be answered after its callback "
                               "returned")
        self._send(response, ticket.header)
