#!/usr/bin/env bash
# Run the whole test suite (does the setup first when needed). Extra arguments go to pytest.
# Exit code: pytest's, except that "no tests collected" (5) counts as a failure.
set -uo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/setup.sh" || exit 1
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( 20 + $$ % 200 ))}
cd "$root"
"${VENV:-$root/.venv}/bin/python" -m pytest "$@"
code=$?
[ "$code" -eq 5 ] && { echo "[test] no tests were collected: failing" >&2; exit 1; }
exit "$code"
