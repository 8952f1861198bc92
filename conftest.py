"""Fixtures shared by every test of the workspace: a ROS domain of its own per test.

Each test that touches ROS gets a ROS_DOMAIN_ID nobody else on this machine is
using at the same time (claimed with a lock file, so concurrent pytest runs of
several checkouts never cross), and discovery limited to localhost.
"""
import contextlib
import os
import pathlib
import signal
import subprocess
import threading

import pytest

from ilc_learner.ros_domain import claim_domain_id

@pytest.fixture
def ros_domain_id():
    """A ROS_DOMAIN_ID of this test's own."""
    with claim_domain_id() as domain_id:
        yield domain_id


@pytest.fixture
def ros_env(ros_domain_id):
    """Environment for child processes: this test's domain, localhost discovery."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(ros_domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def ros_context(ros_domain_id):
    """An initialised rclpy context on this test's domain, shut down afterwards."""
    rclpy = pytest.importorskip("rclpy")
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    try:
        yield context
    finally:
        context.try_shutdown()


class SpinningExecutor:
    """A SingleThreadedExecutor spinning in a thread that is joined on close.

    The MultiThreadedExecutor of rclpy 7.1.6 collapses at kHz rates and an
    executor left spinning in a daemon thread aborts the interpreter at exit,
    hence one thread, always joined.
    """

    def __init__(self, context, *nodes):
        import rclpy.executors
        self.executor = rclpy.executors.SingleThreadedExecutor(context=context)
        for node in nodes:
            self.executor.add_node(node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        import rclpy.executors
        with contextlib.suppress(rclpy.executors.ExternalShutdownException):
            self.executor.spin()

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=10)
        assert not self.thread.is_alive(), "executor thread did not stop"


@pytest.fixture
def spin(ros_context):
    """spin(node, ...) starts an executor thread for the nodes; all are joined at teardown."""
    started = []

    def start(*nodes):
        spinner = SpinningExecutor(ros_context, *nodes)
        started.append(spinner)
        return spinner

    yield start
    for spinner in started:
        spinner.close()


class RosProcesses:
    """Installed executables started the way ``ros2 run`` starts them, stopped with Ctrl-C."""

    def __init__(self, env):
        self.env = env
        self.started = []

    @staticmethod
    def executable(package: str, name: str) -> pathlib.Path:
        from ament_index_python.packages import get_package_prefix
        return pathlib.Path(get_package_prefix(package)) / "lib" / package / name

    def start(self, package: str, name: str, *ros_arguments) -> subprocess.Popen:
        command = [str(self.executable(package, name))] + (["--ros-args", *ros_arguments] if ros_arguments else [])
        process = subprocess.Popen(command, env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                   text=True)
        self.started.append(process)
        return process

    @staticmethod
    def stop(process: subprocess.Popen):
        """Ctrl-C, then (exit code, output); killed if it does not stop within 20 s."""
        try:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
            output, _ = process.communicate(timeout=20)
        finally:
            if process.poll() is None:
                process.kill()
                process.communicate()
        return process.returncode, output

    def close(self):
        for process in self.started:
            if process.poll() is None:
                self.stop(process)


@pytest.fixture
def ros_processes(ros_env):
    """Start installed executables on this test's domain; whatever is still running is stopped after."""
    processes = RosProcesses(ros_env)
    yield processes
    processes.close()


def call_idempotent_service(client, request, timeout=10.0, resend_after=2.0):
    """The response of an idempotent service, asking again when it is slow to come: right after
    discovery a server in another process can get the request before it has matched the
    client's response reader, and then the answer is lost."""
    import time
    assert client.wait_for_service(timeout_sec=timeout), f"service {client.srv_name} not available"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        future = client.call_async(request)
        resend_at = min(time.monotonic() + resend_after, deadline)
        while not future.done() and time.monotonic() < resend_at:
            time.sleep(0.01)
        if future.done():
            return future.result()
    raise AssertionError(f"no response from {client.srv_name} within {timeout} s")


@pytest.fixture
def call_service():
    """call_service(client, request) -> response of an idempotent service (spin the client's node)."""
    return call_idempotent_service
