"""The one place where ilc_ros goes around rclpy's public API, checked for one rclpy version.

Answering a service request later (``ilc_ros.deferred_service``). rclpy sends what a service
callback returns as soon as it returns, and hands the callback no request header it could
answer with later. The public route is an ``async`` callback awaiting an ``rclpy.task.Future``
that another callback completes. Measured on rclpy 7.1.6 (issue 23, a timer completing the
future 0.2 s and 2 s after the request):

* SingleThreadedExecutor: answered, without spinning busily, but only when the completing
  callback is in another callback group: the node's default group is mutually exclusive and
  the waiting callback holds it, so a timer of that group never runs (the node starves);
* EventsExecutor: no route. It calls an ``async`` callback without awaiting it and sends the
  coroutine: ``send_response`` raises TypeError out of ``spin_once``.

Every node may be spun by either executor (its ``executor`` parameter), so the response is
caught where both executors send it: each calls ``Service.send_response(response, header)``
right after the callback returns. :func:`route_service_responses` replaces that method on one
service instance. Nothing else in the workspace replaces an rclpy method or reads a private
rclpy attribute.

``RCLPY_VERSION`` is the rclpy this was measured on (``requirements.txt`` installs it), and
``test/test_rclpy_workarounds.py`` fails on any other: re-measure both executors (the test
does), then move the pin. At run time a patch release of the same series (Jazzy's 7.1, as an
apt-installed /opt/ros/jazzy has it) is taken as the same; another series, or an rclpy whose
version cannot be found, gives an ``RclpyVersionWarning`` at import.
"""

from __future__ import annotations

import importlib.metadata
import pathlib
import warnings
from xml.etree import ElementTree
from typing import Any, Callable, Optional

from rclpy.service import Service

RCLPY_VERSION = "7.1.6"
RCLPY_SERIES = "7.1"  # ROS 2 Jazzy's rclpy
# The PyPI wheel holding the rclpy package (its egg-info inside says another version).
RCLPY_DISTRIBUTION = "ros-rclpy"

# Sends a service response: (response, the request's header).
ResponseSender = Callable[[Any, Any], None]
# Given what the executor is about to send: True keeps it back (it is sent later), False sends it.
ResponseRoute = Callable[[Any, Any], bool]


class RclpyVersionWarning(RuntimeWarning):
    """The installed rclpy is not the one the workarounds of this module were measured on."""


def installed_rclpy_version() -> Optional[str]:
    """The version of the installed rclpy wheel, or None when rclpy came from elsewhere."""
    try:
        return importlib.metadata.version(RCLPY_DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        return None


def ament_rclpy_version() -> Optional[str]:
    """The version in rclpy's package.xml (an apt or source install of ROS 2), or None."""
    try:
        from ament_index_python.packages import get_package_share_directory
        manifest = pathlib.Path(get_package_share_directory("rclpy")) / "package.xml"
        return ElementTree.parse(manifest).getroot().findtext("version")
    except (ImportError, LookupError, OSError, ElementTree.ParseError):
        return None


def check_rclpy_version() -> bool:
    """Whether the installed rclpy is ``RCLPY_VERSION`` or of its series; warns naming both
    versions if not."""
    installed = installed_rclpy_version() or ament_rclpy_version()
    if installed is not None and (installed == RCLPY_VERSION
                                  or installed.startswith(RCLPY_SERIES + ".")):
        return True
    warnings.warn(f"ilc_ros.rclpy_workarounds was measured on rclpy {RCLPY_VERSION}, installed: "
                  f"{installed or 'unknown'}; run test/test_rclpy_workarounds.py before relying "
                  "on deferred service answers", RclpyVersionWarning, stacklevel=2)
    return False


check_rclpy_version()


def route_service_responses(service: Service, route: ResponseRoute) -> ResponseSender:
    """Pass each response the executor sends for ``service`` to ``route`` first.

    ``route(response, header)`` returns True to keep the response back; the caller sends it
    later with the returned sender (rclpy's own ``send_response`` of this service) and the
    header it was given. False sends it at once, as rclpy would have.
    """
    send: ResponseSender = service.send_response

    def send_unless_kept(response, header) -> None:
        if not route(response, header):
            send(response, header)

    service.send_response = send_unless_kept  # the executor calls it right after the callback
    return send
