#!/usr/bin/env bash
# The demo: the paper's section IV experiment (45 deg dive, LQR for the 30 deg dive fed by
# the Kalman observer, switched on at 5 s) flown for 120 s of simulated time by the ROS 2
# node graph in lockstep. Sets everything up on first use (scripts/setup.sh).
# Options (see ./scripts/demo.sh --help): --out DIR, --duration S, --feedback estimate|truth,
# --mission section4|sawtooth|waypoints, --no-bag, --compose none|onboard|all.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

./scripts/setup.sh
# shellcheck source=/dev/null
source scripts/env.sh
exec python -m glider_bringup.demo "$@"
