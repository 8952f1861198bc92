#!/usr/bin/env bash
# The main job of the README: a full learning run on the default arm (De Luca,
# Paesano, Ulivi 1989: joints 2 and 3, PD loop, alpha = 0.25, beta = 1/(1+0.008 s)):
# its convergence certificate first, then 12 trials with the error per trial,
# plots in out/. Extra arguments go to `ilc simulate` (e.g. --trials 20).
#
# Until the ROS trial runner lands this runs on the engine's numpy model of the
# arm (`ilc simulate`), not on the PyBullet simulator over ROS topics.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/workspace_env.sh"
scenario=params/deluca_paesano_ulivi_1989.yaml
mkdir -p out
echo "== convergence certificate (ilc analyze $scenario)"
ilc analyze "$scenario" --plot out/deluca_1989_certificate.png
echo
echo "== learning run (ilc simulate $scenario)"
ilc simulate "$scenario" --plot out/deluca_1989_trials.png "$@"
echo
echo "plots: out/deluca_1989_certificate.png (Nyquist, contraction, Bode), out/deluca_1989_trials.png (error per trial)"
