#!/usr/bin/env bash
# The test command of the README: sets everything up (scripts/setup.sh), then
# runs every test of the workspace. Extra arguments go to pytest, e.g.
#   bash scripts/test.sh -k certificate -x
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/workspace_env.sh"
status=0
python -m pytest "$@" || status=$?
if [ "$status" -eq 5 ]; then
  echo "[test] error: pytest collected no tests" >&2
  exit 1
fi
exit "$status"
