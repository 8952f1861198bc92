"""A ROS_DOMAIN_ID nobody else on this machine is using, claimed with a lock file.

Tests, benchmarks and runners that start their own ROS graph take one each, so
concurrent runs (several pytest sessions, a benchmark beside the tests) never
see each other's nodes. The lock is held for as long as the context lasts.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import pathlib

LOCK_DIR = pathlib.Path(os.environ.get("ILC_DOMAIN_LOCK_DIR", "/tmp/ilc_ros_domain_locks"))
# 0 is everybody's default domain; above ~101 Fast DDS ports may reach the
# Linux ephemeral range.
DOMAIN_IDS = range(1, 101)


@contextlib.contextmanager
def claim_domain_id():
    """Yield a free domain id (searching from a pid-dependent start), locked until the block
    ends."""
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
