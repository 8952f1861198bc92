"""Fixtures shared by every test of the workspace: a ROS domain of its own per test.

Each test that touches ROS gets a ROS_DOMAIN_ID nobody else on this machine is
using at the same time (claimed with a lock file, so concurrent pytest runs of
several checkouts never cross), and discovery limited to localhost.
"""
import os

import pytest

from ilc_ros.ros_domain import claim_domain_id
from ilc_test_support import RosProcesses, SpinningExecutor, call_idempotent_service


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


@pytest.fixture
def ros_processes(ros_env):
    """Start installed executables on this test's domain; whatever still runs is stopped after."""
    processes = RosProcesses(ros_env)
    yield processes
    processes.close()


@pytest.fixture
def call_service():
    """call_service(client, request) -> response of an idempotent service (spins its node)."""
    return call_idempotent_service
