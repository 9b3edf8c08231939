#!/bin/bash
# Source ROS and the workspace, then run the command (a `ros2 run ...` line from compose.yaml).
set -e
# shellcheck source=/dev/null
source /opt/ros/jazzy/setup.bash
# shellcheck source=/dev/null
source /ws/install/setup.bash
exec "$@"
