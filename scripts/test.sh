#!/usr/bin/env bash
# Run the whole test suite: set up (first run installs and builds, later runs take seconds),
# source the environment, run pytest on tests/. Extra arguments go to pytest, e.g.
#   ./scripts/test.sh -k launcher -x
#   ./scripts/test.sh tests/test_messages.py
# Exit status: pytest's, except that "no tests collected" (pytest's 5) is reported as a
# failure with its own message rather than passing silently.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

./scripts/setup.sh
# shellcheck source=/dev/null
source scripts/env.sh

set +e
python -m pytest "$@"
status=$?
set -e
if [ "$status" -eq 5 ]; then
    echo "test.sh: pytest collected no tests (exit status 5): check the arguments ($*)" >&2
fi
exit "$status"
