#!/usr/bin/env bash
# The benchmarks (bench/): model speed, node-graph speed, control latency, recorder
# throughput, the observer's dead reckoning against the Slocum/Spray method, fast time
# (the demo's flights in one process without DDS), the speed through water of real
# Slocum data against a DVL and gliderflight (bench/real_data.py), and Monte Carlo
# campaigns on Dask (bench/campaign_speed.py). Prints a table and writes
# bench/results/latest.json. Sets everything up on first use.
# Options (see python -m bench.run --help): --quick (a few minutes), --smoke, --only NAMES,
# --out FILE.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

./scripts/setup.sh
# shellcheck source=/dev/null
source scripts/env.sh
exec python -m bench.run "$@"
