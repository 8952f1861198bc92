#!/usr/bin/env bash
# The test command of the README: sets everything up (scripts/setup.sh), then
# runs every test of the workspace. Extra arguments go to pytest, e.g.
#   bash scripts/test.sh -k certificate -x
# Two workers (pytest-xdist), each test file on one of them (its module fixtures set up once):
# most ROS tests wait on processes, discovery and trials, so two share the 2-core machine well.
# Every ROS test claims its own domain id with a lock file (ilc_ros.ros_domain), so the workers
# never hear each other. ILC_TEST_WORKERS=0 runs in this process alone.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/workspace_env.sh"
status=0
workers="${ILC_TEST_WORKERS:-2}"
if [ "$workers" = "0" ]; then
  python -m pytest "$@" || status=$?
else
  python -m pytest -n "$workers" --dist loadfile "$@" || status=$?
fi
if [ "$status" -eq 5 ]; then
  echo "[test] error: pytest collected no tests" >&2
  exit 1
fi
exit "$status"
