#!/usr/bin/env bash
# Multi-host demo (issue #9, item 3): the system on three test hosts (network namespaces on this machine, nothing
# leaves it), host 2's link cut for 10 s and restored; prints the figures as JSON and leaves the run folder
# (recording.mcap made on host 0, logs/ of every process, multihost.json).
#
#   host 0: recorder, traffic, planner, reach      host 1: agents 0, 1      host 2: agent 2
#
#   sudo bash scripts/multihost_demo.sh [--out runs/multihost-demo] [--domain-id 65]
#
# Needs root and iproute2 (exit 3 with the reason otherwise); ~45 s. The namespaces are deleted at the end, also on
# error or Ctrl-C (`bash scripts/netns_hosts.sh list` shows any left). Details: docs/faults-and-multihost.md;
# the same run is the test tests/system/test_multihost.py.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$REPO/.venv}"
cd "$REPO"
export PYTHONPATH="$REPO/tests${PYTHONPATH:+:$PYTHONPATH}"
exec "$VENV/bin/python" "$REPO/tests/system/test_multihost.py" "$@"
