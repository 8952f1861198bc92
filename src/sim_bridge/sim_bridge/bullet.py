"""Import pybullet without its build-time banner.

``import pybullet`` prints "pybullet build time: ..." from C code (to stderr in
the 3.2.7 wheel, to stdout in some other builds). A ROS node's stdout/stderr
are its log channels, so both file descriptors are pointed at /dev/null for the
duration of the import only. Import errors still surface: they are Python
exceptions, not text on a stream. The C stdio buffers are flushed before the
descriptors are restored so that nothing buffered leaks out later.

``BulletConnection`` is the one PyBullet client a simulator owns.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile
from typing import Callable, Optional, Sequence

from .errors import SimulatorInputError


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL("libc.so.6").fflush(None)
    except (OSError, AttributeError):  # not glibc: nothing to flush by hand
        pass


@contextlib.contextmanager
def streams_silenced(fds=(1, 2)):
    """Point the given file descriptors at /dev/null inside the block."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError):
            pass
    _flush_c_stdio()
    devnull_fd = os.open(os.devnull, os.O_WRONLY)
    saved = []
    try:
        for fd in fds:
            try:
                saved.append((fd, os.dup(fd)))
            except OSError:  # descriptor closed: nothing to silence
                continue
            os.dup2(devnull_fd, fd)
        yield
    finally:
        _flush_c_stdio()
        for fd, saved_fd in saved:
            os.dup2(saved_fd, fd)
            os.close(saved_fd)
        os.close(devnull_fd)


@contextlib.contextmanager
def stdout_captured():
    """Send fd 1 to a temporary file inside the block; yields a list that holds
    the captured text (one string) once the block has ended. PyBullet's URDF
    parser reports its warnings and errors this way."""
    captured = []
    try:
        sys.stdout.flush()
    except (AttributeError, ValueError):
        pass
    _flush_c_stdio()
    saved_fd = os.dup(1)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 1)
        try:
            yield captured
        finally:
            _flush_c_stdio()
            os.dup2(saved_fd, 1)
            os.close(saved_fd)
            sink.seek(0)
            captured.append(sink.read().decode(errors="replace"))


def import_pybullet():
    """Return the pybullet module, imported with the banner suppressed."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    with streams_silenced():
        import pybullet  # local on purpose: the banner must be caught
    return pybullet


def pybullet_data_path() -> str:
    """Folder of the pybullet_data package (KUKA iiwa and other stock models)."""
    import pybullet_data

    return pybullet_data.getDataPath()


class BulletConnection:
    """One PyBullet DIRECT client: connected once, every call routed to it, closed once.

    Each simulator owns its own client, so two simulators in one process never share a world.
    """

    def __init__(self) -> None:
        self.client: Optional[int] = None  # PyBullet's client id while connected

    def connect(self, gravity: Sequence[float], physics_time_step: float) -> None:
        """Open the client: a world with ``gravity`` (m/s^2) stepped ``physics_time_step`` s."""
        pybullet = import_pybullet()
        client = pybullet.connect(pybullet.DIRECT)
        if client < 0:
            raise RuntimeError("could not connect a PyBullet DIRECT client")
        self.client = client
        self.call(pybullet.setGravity, *gravity)
        self.call(pybullet.setTimeStep, physics_time_step)

    def call(self, function: Callable, *args, **kwargs):
        """``function(*args, **kwargs)`` of pybullet on this client."""
        if self.client is None:
            raise SimulatorInputError("the simulator is closed")
        return function(*args, physicsClientId=self.client, **kwargs)

    @property
    def closed(self) -> bool:
        return self.client is None

    def close(self) -> None:
        if self.client is not None:
            try:
                import_pybullet().disconnect(physicsClientId=self.client)
            finally:
                self.client = None
