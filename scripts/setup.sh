#!/usr/bin/env bash
# One-step, idempotent setup: venv, pinned ROS 2 Jazzy wheels + Python deps, uas_msgs (rosidl), the four
# Python packages (editable). Each step re-runs only when its inputs changed (hash stamps in .venv/).
# Usage: scripts/setup.sh            (VENV=path to use another venv location)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv=${VENV:-$root/.venv}
py=${PYTHON:-python3.11}
command -v "$py" >/dev/null 2>&1 || py=python3
log() { printf '[setup] %s\n' "$*"; }
stamp_of() { cat "$@" 2>/dev/null | sha256sum | cut -c1-16; }
step_needed() { [ "$(cat "$venv/.stamp-$1" 2>/dev/null)" != "$2" ]; }
step_done() { echo "$2" > "$venv/.stamp-$1"; }
quiet_pip() {  # pip's output goes to a log, shown only when pip fails
  "$venv/bin/python" -m pip --disable-pip-version-check -q "$@" >"$venv/.pip.log" 2>&1 \
    || { grep -v '^WARNING: Location' "$venv/.pip.log" | tail -30 >&2; echo "[setup] pip $1 failed" >&2; exit 1; }
}

if [ ! -x "$venv/bin/python" ]; then
  "$py" -c 'import sys; assert sys.version_info[:2] == (3, 11), "the ROS 2 Jazzy wheels need CPython 3.11"' \
    || { echo "[setup] needs CPython 3.11 (found $("$py" --version 2>&1))" >&2; exit 1; }
  log "creating venv $venv"
  "$py" -m venv "$venv"
fi

s=$(stamp_of "$root/requirements/ros-jazzy.txt" "$root/requirements/python.txt")
if step_needed deps "$s"; then
  log "installing pinned ROS 2 Jazzy wheels and Python dependencies"
  quiet_pip install -r "$root/requirements/ros-jazzy.txt" -r "$root/requirements/python.txt"
  "$venv/bin/python" -c 'import rclpy, numpy, scipy, shapely' || { echo "[setup] dependency install failed" >&2; exit 1; }
  step_done deps "$s"
fi

s=$(cd "$root/src/uas_msgs" && stamp_of CMakeLists.txt package.xml msg/*.msg srv/*.srv)
if step_needed msgs "$s"; then
  log "building uas_msgs (rosidl) into $venv"
  build=$root/build/uas_msgs-venv
  rm -rf "$build" && mkdir -p "$root/build"
  (
    export VIRTUAL_ENV=$venv PATH=$venv/bin:$PATH
    cmake -S "$root/src/uas_msgs" -B "$build" -DCMAKE_INSTALL_PREFIX="$venv" \
      -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release >"$build.log" 2>&1 \
      && cmake --build "$build" -j"$(nproc)" >>"$build.log" 2>&1 \
      && cmake --install "$build" >>"$build.log" 2>&1
  ) || { echo "[setup] uas_msgs build failed, see $build.log" >&2; tail -20 "$build.log" >&2; exit 1; }
  step_done msgs "$s"
fi

s=$(cd "$root/src" && stamp_of uas_*/setup.py uas_*/setup.cfg uas_*/package.xml)
if step_needed pkgs "$s"; then
  log "installing uas_sim uas_controller uas_planner uas_reach uas_bringup (editable)"
  quiet_pip install --no-deps --no-build-isolation \
    -e "$root/src/uas_sim" -e "$root/src/uas_controller" -e "$root/src/uas_planner" -e "$root/src/uas_reach" \
    -e "$root/src/uas_bringup"
  "$venv/bin/python" -c 'import uas_sim, uas_controller, uas_planner, uas_reach, uas_bringup, uas_msgs.msg' \
    || { echo "[setup] package install failed" >&2; exit 1; }
  step_done pkgs "$s"
fi
log "ready: $venv"
