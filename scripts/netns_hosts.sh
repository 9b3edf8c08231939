#!/usr/bin/env bash
# Test hosts on this machine: network namespaces uas<i>-<run> on a bridge in namespace uasbr-<run>, addresses
# 10.77.<subnet>.<i+1>/24, no route out (nothing leaves the machine). Needs root and iproute2.
# Implementation and details: src/uas_sim/uas_sim/netns.py; how to use it: docs/evidence.md ("Test hosts").
#
#   bash scripts/netns_hosts.sh --hosts 3 run -- CMD...     create, run CMD (UAS_NETNS_RUN set), always delete
#   bash scripts/netns_hosts.sh --hosts 3 --run demo up     create and keep (delete with 'down')
#   bash scripts/netns_hosts.sh --run demo exec 1 .venv/bin/uas-topic list   a ROS command on host 1 (SUBNET discovery)
#   bash scripts/netns_hosts.sh --run demo cut 1            pull host 1's cable at the bridge;  restore 1  plugs it in
#   bash scripts/netns_hosts.sh --run demo down             delete the run's namespaces
#   bash scripts/netns_hosts.sh list                        the project's namespaces still present
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$REPO/.venv}"
cd "$REPO"
exec "$VENV/bin/python" -m uas_sim.netns "$@"
