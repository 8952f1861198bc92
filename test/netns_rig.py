"""Two hosts on one machine (issue 18, a learner on another host): two network namespaces joined by
a veth pair, each with its own address and its own ``lo``, and nothing else. A process started in
one of them sees only that namespace's interfaces, so DDS discovery with default settings finds the
other host over the veth link only, as it would over a lab's Ethernet; the file system is shared,
as an NFS mount of the trial directory at the same path would share it.

    with two_hosts() as hosts:                 # skipped, saying why, when it cannot be done here
        hosts.a.command(["ip", "addr"])        # argv that runs in host A (``ip netns exec``)
        spec = hosts.b.runs(process_spec)      # an ilc_bringup ProcessSpec that starts in host B
        hosts.link_down(); hosts.link_up()

Only addresses of the test's own /30 are used, inside its own namespaces: no route leads out of
them. Names carry the pid and a counter, so concurrent runs never meet; everything is removed on
exit, on failure too (the processes still in a namespace are killed by their ids first).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import itertools
import os
import shutil
import signal
import subprocess
import time
from typing import Iterator, List, Sequence

import pytest

SUBNET_PREFIX = 30            # 10.231.7.0/30: the two ends, and nothing else on the link
ADDRESSES = ("10.231.7.1", "10.231.7.2")
IP_TIMEOUT_SEC = 30.0
_serial = itertools.count(1)


def run_ip(*arguments: str) -> str:
    """``ip ARGUMENTS`` (stdout); AssertionError with ip's own message when it fails."""
    result = subprocess.run(["ip", *arguments], capture_output=True, text=True,
                            timeout=IP_TIMEOUT_SEC)
    assert result.returncode == 0, (f"ip {' '.join(arguments)}: "
                                    f"{result.stderr.strip() or result.returncode}")
    return result.stdout


@functools.lru_cache(maxsize=None)
def netns_problem() -> str:
    """Why two network namespaces cannot be made here ("" when they can): root and iproute2's
    ``ip netns`` with veth links are needed (CI runs as root)."""
    if os.geteuid() != 0:
        return "network namespaces (ip netns) need root (CI runs as root)"
    if shutil.which("ip") is None:
        return "no ip command (iproute2) on this machine"
    probe = f"ilcprobe{os.getpid()}"
    try:
        made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True,
                              timeout=IP_TIMEOUT_SEC)
        if made.returncode != 0:
            return f"ip netns add failed here: {made.stderr.strip() or made.returncode}"
        link = subprocess.run(["ip", "-n", probe, "link", "add", "p0", "type", "veth",
                               "peer", "name", "p1"],
                              capture_output=True, text=True, timeout=IP_TIMEOUT_SEC)
        if link.returncode != 0:
            return ("no veth links here (ip link add type veth): "
                    f"{link.stderr.strip() or link.returncode}")
    except (OSError, subprocess.TimeoutExpired) as error:
        return f"ip netns could not run: {error}"
    finally:
        subprocess.run(["ip", "netns", "delete", probe], capture_output=True,
                       timeout=IP_TIMEOUT_SEC)
    return ""


@dataclasses.dataclass(frozen=True)
class Host:
    """One end of the link: a network namespace, its veth interface and that interface's
    address."""

    namespace: str
    interface: str
    address: str

    def command(self, argv: Sequence) -> List[str]:
        """``argv`` run inside this host (the environment passes through ``ip netns exec``, which
        execs it: the pid is the command's own, and signals reach it)."""
        return ["ip", "netns", "exec", self.namespace, *map(str, argv)]

    def runs(self, spec) -> "InHost":
        """An ilc_bringup ProcessSpec started inside this host (for
        ilc_bringup.processes.Children)."""
        return InHost(spec, self)

    def pids(self) -> List[int]:
        """The processes running inside this host."""
        return [int(pid) for pid in run_ip("netns", "pids", self.namespace).split()]


@dataclasses.dataclass(frozen=True)
class InHost:
    """A ProcessSpec that starts in ``host``: its command prefixed, everything else the spec's own
    (what Children reads of a spec: its name, whether it may be restarted, ...)."""

    spec: object
    host: Host

    def command(self) -> List[str]:
        return self.host.command(self.spec.command())

    def __getattr__(self, name: str):
        if name == "spec":   # not set yet (a copy being made): no recursion
            raise AttributeError(name)
        return getattr(self.spec, name)


@dataclasses.dataclass(frozen=True)
class TwoHosts:
    """Hosts A and B and the veth link between them (its state set from A's end)."""

    a: Host
    b: Host

    def link_down(self) -> None:
        run_ip("-n", self.a.namespace, "link", "set", self.a.interface, "down")

    def link_up(self) -> None:
        run_ip("-n", self.a.namespace, "link", "set", self.a.interface, "up")

    def link_is_up(self) -> bool:
        """Whether B's end has a carrier (A's end is up and the pair is joined)."""
        state = run_ip("-n", self.b.namespace, "-o", "link", "show", self.b.interface)
        return "LOWER_UP" in state.split(">")[0]


def _hosts(tag: str) -> TwoHosts:
    return TwoHosts(Host(f"ilc{tag}a", f"ilc{tag}a", ADDRESSES[0]),
                    Host(f"ilc{tag}b", f"ilc{tag}b", ADDRESSES[1]))


def _make(hosts: TwoHosts) -> None:
    a, b = hosts.a, hosts.b
    for host in (a, b):
        run_ip("netns", "add", host.namespace)
    # made inside the namespaces: the pair never appears among this machine's own interfaces
    run_ip("link", "add", a.interface, "netns", a.namespace, "type", "veth",
           "peer", "name", b.interface, "netns", b.namespace)
    for host in (a, b):
        run_ip("-n", host.namespace, "addr", "add", f"{host.address}/{SUBNET_PREFIX}",
               "dev", host.interface)
        run_ip("-n", host.namespace, "link", "set", "lo", "up")
        run_ip("-n", host.namespace, "link", "set", host.interface, "up")


def _remove(hosts: Sequence[Host]) -> None:
    """Kill what still runs in the hosts (by pid: only the test starts anything there), then delete
    them; the veth pair goes with them."""
    existing = set(network_names())
    hosts = [host for host in hosts if host.namespace in existing]
    deadline = time.monotonic() + 10.0
    for host in hosts:
        while host.pids() and time.monotonic() < deadline:
            for pid in host.pids():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            time.sleep(0.05)
        run_ip("netns", "delete", host.namespace)


@contextlib.contextmanager
def two_hosts() -> Iterator[TwoHosts]:
    """Two hosts joined by a veth pair, removed at the end; the test is skipped, saying why, where
    network namespaces cannot be made."""
    problem = netns_problem()
    if problem:
        pytest.skip(problem)
    hosts = _hosts(f"{os.getpid()}x{next(_serial)}")
    # an interface name has at most 15 characters
    assert len(hosts.a.namespace) <= 15, hosts.a.namespace
    try:
        _make(hosts)
        yield hosts
    finally:
        _remove([hosts.a, hosts.b])


def network_names() -> List[str]:
    """The network namespaces on this machine (``ip netns list``): for a test that checks it left
    none."""
    return [line.split()[0] for line in run_ip("netns", "list").splitlines() if line.strip()]
