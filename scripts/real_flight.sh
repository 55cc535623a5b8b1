#!/usr/bin/env bash
# Real flight data end to end (docs/real_gliders.md): fetches the pinned gliderflight and
# dbdreader sdists (cached), imports the gliderflight data set and both dbdreader flights,
# calibrates each on the first half by time (depth rate only), replays every bag through the
# flight observer node as fast as it goes, runs gliderflight's models the same way, and
# writes DIR/speed_through_water.csv, DIR/summary.json and DIR/speed_through_water.png.
# Options (see --help): --out DIR, --quick.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

./scripts/setup.sh
# shellcheck source=/dev/null
source scripts/env.sh
exec python -m glider_bringup.real_flight "$@"
