#!/usr/bin/env bash
# Run the main job (does the setup first when needed). Arguments go to the main command.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/setup.sh" >&2
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
exec "${VENV:-$root/.venv}/bin/uas-launch" "$@"
