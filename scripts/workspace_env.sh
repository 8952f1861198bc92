# Sourced by the scripts of the README: set the workspace up (scripts/setup.sh),
# then enter it (install/setup.bash) with discovery kept on this machine.
# Usage: source "$(dirname "${BASH_SOURCE[0]}")/workspace_env.sh"
ilc_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$ilc_root/scripts/setup.sh"
# colcon's setup scripts read unset variables
set +u
# shellcheck disable=SC1091
source "$ilc_root/install/setup.bash"
set -u
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
cd "$ilc_root"
# One BLAS thread per process: our vectors (a trial, <= ~10^5 samples) gain nothing from
# OpenBLAS's threads, and on a busy 2-core machine its spinning threads made a norm-optimal
# update 3-5x slower (numpy's and scipy's OpenBLAS each start one per core per process).
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}
