"""Fixtures shared by every test of the workspace: a ROS domain of its own per test.

Each test that touches ROS gets a ROS_DOMAIN_ID nobody else on this machine is
using at the same time (claimed with a lock file, so concurrent pytest runs of
several checkouts never cross), and discovery limited to localhost.
"""
import contextlib
import fcntl
import os
import pathlib
import threading

import pytest

LOCK_DIR = pathlib.Path(os.environ.get("ILC_DOMAIN_LOCK_DIR", "/tmp/ilc_ros_domain_locks"))
# 0 is everybody's default domain; above ~101 Fast DDS ports may reach the
# Linux ephemeral range.
DOMAIN_IDS = range(1, 101)


@contextlib.contextmanager
def claim_domain_id():
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = os.getpid() % len(DOMAIN_IDS)
    for offset in range(len(DOMAIN_IDS)):
        domain_id = DOMAIN_IDS[(start + offset) % len(DOMAIN_IDS)]
        handle = open(LOCK_DIR / f"{domain_id}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        try:
            yield domain_id
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise RuntimeError(f"all ROS domain ids {DOMAIN_IDS.start}-{DOMAIN_IDS.stop - 1} are in use")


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
