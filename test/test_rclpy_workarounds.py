"""``ilc_ros.rclpy_workarounds`` holds for the installed rclpy, on both executors the nodes use.

These fail when rclpy changes what the workaround relies on: its version, the executors'
sending of each service response through ``Service.send_response(response, header)`` in the
same spin as the callback, or the EventsExecutor's not awaiting ``async`` service callbacks
(when that one fails, a public route may exist: see the module's docstring).
"""

import time

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Trigger

from ilc_ros import rclpy_workarounds
from ilc_ros.deferred_service import DeferredService

EXECUTORS = ["single", "events"]
WAIT_SEC = 30.0  # for what must happen: generous, the machine is shared
QUIET_SPINS = 20  # spins after which what must not happen is taken as not happening


class Spinner:
    """One executor of the kind the nodes use, spun with spin_once in this (the main) thread."""

    def __init__(self, kind, context, *nodes):
        if kind == "events":
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=context)
        else:
            self.executor = SingleThreadedExecutor(context=context)
        for node in nodes:
            self.executor.add_node(node)
        self.spins = 0

    def once(self):
        self.spins += 1
        self.executor.spin_once(timeout_sec=0.05)

    def until(self, predicate, what):
        deadline = time.monotonic() + WAIT_SEC
        while not predicate():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            self.once()

    def quietly(self):
        for _ in range(QUIET_SPINS):
            self.once()


@pytest.fixture
def graph(ros_context):
    """graph(kind) -> (server node, client node, Spinner); all closed afterwards."""
    made = []

    def make(kind):
        server = Node("workaround_server", context=ros_context)
        client = Node("workaround_client", context=ros_context)
        spinner = Spinner(kind, ros_context, server, client)
        made.append((spinner, server, client))
        return server, client, spinner

    yield make
    for spinner, server, client in made:
        spinner.executor.shutdown()
        server.destroy_node()
        client.destroy_node()


def ready_client(client, spinner):
    caller = client.create_client(Trigger, "/workaround_service")
    spinner.until(caller.service_is_ready, "the service on the graph")
    return caller


def test_the_installed_rclpy_is_the_one_the_workarounds_were_measured_on():
    assert rclpy_workarounds.installed_rclpy_version() == rclpy_workarounds.RCLPY_VERSION, (
        "rclpy changed: run this file, re-measure the public route (rclpy_workarounds' "
        "docstring), then move RCLPY_VERSION and requirements.txt together")
    assert rclpy_workarounds.check_rclpy_version()


@pytest.mark.parametrize("kind", EXECUTORS)
def test_the_executor_sends_the_callbacks_response_through_send_response_in_the_same_spin(
        graph, kind):
    server, client, spinner = graph(kind)
    seen = []

    def on_request(request, response):
        response.message = "from the callback"
        seen.append(("callback", response, spinner.spins))
        return response

    def keep(response, header):
        seen.append(("send", response, spinner.spins, header))
        return True

    service = server.create_service(Trigger, "/workaround_service", on_request)
    send = rclpy_workarounds.route_service_responses(service, keep)
    call = ready_client(client, spinner).call_async(Trigger.Request())
    spinner.until(lambda: len(seen) >= 2, "the callback and the send")
    (first, returned, callback_spin), (second, sent, send_spin, header) = seen[:2]
    assert (first, second) == ("callback", "send")
    assert sent is returned and send_spin == callback_spin and header is not None
    spinner.quietly()
    assert not call.done(), "a response kept back reached the client"
    assert len(seen) == 2

    send(sent, header)
    spinner.until(call.done, "the answer sent later")
    assert call.result().message == "from the callback"


@pytest.mark.parametrize("kind", EXECUTORS)
def test_a_deferred_request_is_answered_later_by_another_callback_and_others_at_once(
        graph, kind):
    server, client, spinner = graph(kind)
    tickets, release = [], []

    def on_request(request, response):
        if not tickets:
            tickets.append(deferred.defer(request, response))
            return tickets[0].placeholder
        response.message = "at once"
        return response

    def answer_when_released():
        if release and not tickets[0].answered:
            deferred.answer(tickets[0], Trigger.Response(success=True, message="later"))

    deferred = DeferredService(server, Trigger, "/workaround_service", on_request)
    server.create_timer(0.02, answer_when_released)
    caller = ready_client(client, spinner)
    first = caller.call_async(Trigger.Request())
    spinner.until(lambda: tickets and tickets[0].header is not None, "the first request's header")
    second = caller.call_async(Trigger.Request())
    spinner.until(second.done, "the second answer")
    assert second.result().message == "at once"
    assert not first.done()

    release.append(True)
    spinner.until(first.done, "the deferred answer")
    assert first.result().success and first.result().message == "later"


@pytest.mark.filterwarnings("ignore:coroutine .* was never awaited:RuntimeWarning")
def test_the_events_executor_still_does_not_await_async_service_callbacks(graph):
    server, client, spinner = graph("events")

    async def on_request(request, response):
        response.message = "awaited"
        return response

    server.create_service(Trigger, "/workaround_service", on_request)
    call = ready_client(client, spinner).call_async(Trigger.Request())
    with pytest.raises(TypeError):  # the coroutine, sent as the response
        spinner.until(call.done, "the async callback's answer")
    spinner.quietly()
    assert not call.done(), ("the EventsExecutor answers async service callbacks now: "
                             "DeferredService may use the public route")


def test_an_apt_installed_jazzy_rclpy_is_taken_as_the_pinned_series_and_another_series_warned(
        monkeypatch):
    # /opt/ros/jazzy has no ros-rclpy wheel: its version is the one in rclpy's package.xml
    monkeypatch.setattr(rclpy_workarounds, "installed_rclpy_version", lambda: None)
    monkeypatch.setattr(rclpy_workarounds, "ament_rclpy_version", lambda: "7.1.9")
    assert rclpy_workarounds.check_rclpy_version()
    monkeypatch.setattr(rclpy_workarounds, "ament_rclpy_version", lambda: "9.0.1")
    with pytest.warns(rclpy_workarounds.RclpyVersionWarning, match="9.0.1"):
        assert not rclpy_workarounds.check_rclpy_version()
