"""Helpers shared by the tests of every package and of the workspace (imported by name: the root
conftest puts this directory on sys.path)."""

from __future__ import annotations

import contextlib
import pathlib
import signal
import subprocess
import threading
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
PARAMS = ROOT / "params"


def wait_until(predicate, timeout=30.0, what="condition", processes=()):
    """Poll ``predicate`` until it holds; fail naming ``what`` after ``timeout`` s, or at once
    with its output when one of ``processes`` (Popen) has died meanwhile."""
    deadline = time.monotonic() + timeout
    while not predicate():
        for process in processes:
            assert process.poll() is None, f"a process died: {process.communicate()[0]}"
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)

class SpinningExecutor:
    """A SingleThreadedExecutor spinning in a thread that is joined on close.

    The MultiThreadedExecutor of rclpy 7.1.6 collapses at kHz rates and an
    executor left spinning in a daemon thread aborts the interpreter at exit,
    hence one thread, always joined. The thread stops spinning before the
    executor is shut down: shutting it down under a running spin_once destroys
    the guard condition that spin_once may be triggering (InvalidHandle).
    """

    POLL_SEC = 0.05

    def __init__(self, context, *nodes):
        import rclpy.executors
        self.executor = rclpy.executors.SingleThreadedExecutor(context=context)
        for node in nodes:
            self.executor.add_node(node)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        import rclpy.executors
        with contextlib.suppress(rclpy.executors.ExternalShutdownException):
            while not self._stop.is_set():
                self.executor.spin_once(timeout_sec=self.POLL_SEC)

    def close(self):
        self._stop.set()
        self.thread.join(timeout=10)
        assert not self.thread.is_alive(), "executor thread did not stop"
        self.executor.shutdown()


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


def call_idempotent_service(client, request, timeout=10.0, resend_after=2.0):
    """The response of an idempotent service, asking again when it is slow to come: right after
    discovery a server in another process can get the request before it has matched the
    client's response reader, and then the answer is lost."""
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
