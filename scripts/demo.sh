#!/usr/bin/env bash
# The main job of the README: the learning run over ROS on the default arm (De Luca, Paesano,
# Ulivi 1989: joints 2 and 3 of the geared arm, PD loop, alpha = 0.25, beta = 1/(1 + 0.008 s)):
# the PyBullet simulator and the controller in one process, the learner in another, 12 trials,
# one line per trial, the table and the plots in runs/<scenario>-<time>/.
# Extra arguments go to `ilc run` (e.g. --trials 20, --processes separate, --json).
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/workspace_env.sh"
exec ilc run params/deluca_paesano_ulivi_1989.yaml "$@"
