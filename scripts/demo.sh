#!/usr/bin/env bash
# The demo. For now it runs the glider model alone: the steady -30 deg glide at 0.3 m/s and
# its LQR design, from the glider_dynamics CLI. Sets everything up on first use.
# Extra arguments are appended to the glider_dynamics command line.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

./scripts/setup.sh
# shellcheck source=/dev/null
source scripts/env.sh

if ! python -c 'import importlib.util, sys; sys.exit(importlib.util.find_spec("glider_dynamics.__main__") is None)' 2>/dev/null; then
    echo "demo.sh: the glider_dynamics command line (python -m glider_dynamics) is not available yet in this checkout; the demo needs it" >&2
    exit 1
fi
command=(python -m glider_dynamics equilibrium --glide-angle -30 --speed 0.3 --lqr "$@")
echo "demo.sh: \$ ${command[*]}"
exec "${command[@]}"
