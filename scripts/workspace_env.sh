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
