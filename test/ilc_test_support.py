"""Helpers shared by the tests of every package and of the workspace (imported by name:
pytest.ini's pythonpath puts this directory on sys.path)."""

from __future__ import annotations

import contextlib
import errno
import functools
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

import pytest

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

    def __init__(self, context, *nodes, executor=None, destroy_nodes=False):
        """``executor``: another executor of ``context`` to spin (default: a single-threaded one);
        ``destroy_nodes``: ``close`` destroys the nodes too (a node name used again after)."""
        import rclpy.executors
        self.executor = executor or rclpy.executors.SingleThreadedExecutor(context=context)
        self.nodes, self._destroy_nodes = nodes, destroy_nodes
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
        if self._stop.is_set():
            return
        self._stop.set()
        self.thread.join(timeout=20)
        assert not self.thread.is_alive(), "executor thread did not stop"
        self.executor.shutdown()
        if self._destroy_nodes:
            for node in self.nodes:
                node.destroy_node()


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
        command = [str(self.executable(package, name))] + (
            ["--ros-args", *ros_arguments] if ros_arguments else [])
        process = subprocess.Popen(command, env=self.env, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True)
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


# ------------------------------------------------------------------ a small disk of a test's own
FILLER = ".filler"  # the file fill_disk writes


@functools.lru_cache(maxsize=None)
def private_tmpfs_problem() -> str:
    """Why a tmpfs cannot be mounted in a private mount namespace here ("" when it can): root and
    util-linux's unshare are needed (CI runs as root)."""
    if os.geteuid() != 0:
        return "mounting a tmpfs in a private mount namespace needs root (CI runs as root)"
    if shutil.which("unshare") is None or shutil.which("mount") is None:
        return "no unshare or mount command (util-linux) on this machine"
    with tempfile.TemporaryDirectory() as probe:
        try:
            result = subprocess.run(["unshare", "-m", "--propagation", "private", "mount",
                                     "-t", "tmpfs", "-o", "size=64k", "tmpfs", probe],
                                    capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired) as error:
            return f"unshare -m could not run: {error}"
    if result.returncode != 0:
        return ("unshare -m + mount -t tmpfs failed here: "
                f"{result.stderr.strip() or result.returncode}")
    return ""


def run_on_small_disk(mountpoint, size: str, argv, env=None,
                      timeout: float = 120.0) -> subprocess.CompletedProcess:
    """``argv`` run (output captured, text) in a mount namespace of its own (``unshare -m``,
    private propagation) where a tmpfs of ``size`` (e.g. "400k") is mounted at ``mountpoint``: a
    disk that fills up, seen by that command and its children only, and gone with them. The test
    is skipped, saying why, where that cannot be done."""
    problem = private_tmpfs_problem()
    if problem:
        pytest.skip(problem)
    pathlib.Path(mountpoint).mkdir(parents=True, exist_ok=True)
    script = 'mount -t tmpfs -o "size=$1" tmpfs "$2" && shift 2 && exec "$@"'
    return subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script, "sh",
                           size, str(mountpoint), *map(str, argv)],
                          env=env, capture_output=True, text=True, timeout=timeout)


def fill_disk(directory, leave_bytes: int = 0) -> pathlib.Path:
    """Fill the file system of ``directory`` with one file (``FILLER`` in it), leaving
    ``leave_bytes`` free (in whole blocks of the file system: give a multiple of its block size);
    delete the file to free the space again."""
    filler = pathlib.Path(directory) / FILLER
    with open(filler, "wb", buffering=0) as handle:  # unbuffered: what a write took is on the disk
        for chunk in (b"\0" * 1048576, b"\0" * 4096, b"\0"):
            try:
                while handle.write(chunk):
                    pass
            except OSError as error:  # full: on to a smaller chunk, for the last block
                if error.errno != errno.ENOSPC:
                    raise
        if leave_bytes:
            handle.truncate(max(handle.tell() - int(leave_bytes), 0))
    return filler


def run_json_script(script, *arguments, env=None, timeout=1800.0):
    """(CompletedProcess, its JSON) of ``python <script> ... --json FILE``: the seeded scripts CI
    runs shortened (bag fuzzing, the kill matrix, the soak). Their stdout, the tables, is printed
    for the log of a failing test."""
    with tempfile.TemporaryDirectory(prefix="ilc_script_") as work:
        out = pathlib.Path(work) / "result.json"
        run = subprocess.run([sys.executable, str(ROOT / script), *map(str, arguments),
                              "--json", str(out)],
                             env=env, capture_output=True, text=True, timeout=timeout)
        print(run.stdout)
        assert out.is_file(), (f"{script} wrote no result (exit {run.returncode}):\n"
                               f"{run.stdout[-3000:]}{run.stderr[-3000:]}")
        return run, json.loads(out.read_text())
