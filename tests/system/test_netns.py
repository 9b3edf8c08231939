"""Test hosts in network namespaces (uas_sim.netns): two hosts talk over the bridge with SUBNET discovery; cutting
host A's link stops delivery at host B (liveliness lost within the lease), restoring it resumes delivery; the root
namespace gets nothing and every namespace is deleted afterwards, also when the test body fails."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ros_harness import wait_until
from uas_sim import qos
from uas_sim.netns import HostNetwork, available, list_namespaces, run_namespaces

pytestmark = pytest.mark.system
BIN = Path(sys.executable).parent

# Host B's peer: prints "msg <x> <t>" per message and "alive <alive_count> <t>" per liveliness change
# (t = CLOCK_MONOTONIC, the same clock in every network namespace).
LISTENER = """
import sys, time, rclpy
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from uas_msgs.msg import AgentState
from uas_sim import qos
rclpy.init()
node = rclpy.create_node("netns_listener")
def on_msg(m):
    print(f"msg {m.position.x} {time.monotonic()}", flush=True)
def on_live(info):
    print(f"alive {info.alive_count} {time.monotonic()}", flush=True)
node.create_subscription(AgentState, "/uav0/state", on_msg, qos.periodic(),
                         event_callbacks=SubscriptionEventCallbacks(liveliness=on_live))
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


@pytest.fixture
def hosts():
    """Two test hosts; skipped with the reason where namespaces cannot be made."""
    ok, why = available()
    if not ok:
        pytest.skip(f"network namespaces unavailable here ({why}); the multi-host tests need root and iproute2")
    net = HostNetwork(2, run_id=f"t{os.getpid()}")
    root_links = _root_links()
    net.create()
    try:
        yield net
    finally:
        net.destroy()
        assert run_namespaces(net.run_id) == [], list_namespaces()
        new = set(_root_links()) - set(root_links)  # others' interfaces may come and go; ours must never appear
        assert not [n for n in new if re.fullmatch(r"p\d+|br0|eth0", n)], new


def _root_links() -> list[str]:
    out = subprocess.run(["ip", "-o", "link", "show"], capture_output=True, text=True, check=True).stdout
    return sorted(re.sub(r"^\d+: ", "", line).split(":")[0].split("@")[0] for line in out.splitlines())


def _events(log: Path, kind: str) -> list[tuple[float, float]]:
    """(value, monotonic time) of every '<kind> <value> <t>' line of the listener's log."""
    found = []
    for line in log.read_text(errors="replace").splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == kind:
            found.append((float(parts[1]), float(parts[2])))
    return found


def test_hosts_are_isolated_and_deleted_even_when_the_body_raises():
    ok, why = available()
    if not ok:
        pytest.skip(f"network namespaces unavailable here ({why}); the multi-host tests need root and iproute2")
    net = HostNetwork(3, run_id=f"e{os.getpid()}", subnet=9)
    with pytest.raises(RuntimeError, match="boom"), net:
        assert sorted(run_namespaces(net.run_id)) == sorted([*(h.namespace for h in net.hosts), net.bridge_namespace])
        for h in net.hosts:
            routes = subprocess.run(["ip", "-n", h.namespace, "route"], capture_output=True, text=True).stdout
            assert "default" not in routes  # nothing can be routed off the bridge
            assert f"src {h.address}" in routes and h.address.startswith("10.77.9.")
        raise RuntimeError("boom")
    assert run_namespaces(net.run_id) == []


def test_link_cut_stops_delivery_and_restore_resumes_it(hosts, processes):
    try:
        processes.start("talker", hosts.exec_argv(0, [str(BIN / "uas-demo"), "talker"]),
                        extra_env=hosts.ros_overrides(0))
        # the project's echo tool on host B receives across the bridge
        echo = processes.start("echo", hosts.exec_argv(1, [str(BIN / "uas-topic"), "echo", "/uav0/state", "-n", "3",
                                                           "--timeout", "30"]), extra_env=hosts.ros_overrides(1))
        wait_until(lambda: echo.popen.poll() is not None, 45, what="uas-topic echo on host B to exit")
        assert echo.popen.returncode == 0, echo.log_tail()
        listener = processes.start("listener", hosts.exec_argv(1, [sys.executable, "-c", LISTENER]),
                                   extra_env=hosts.ros_overrides(1))
        log = listener.log_path
        wait_until(lambda: len(_events(log, "msg")) >= 3 and [v for v, _ in _events(log, "alive")][-1:] == [1.0],
                   30, what="listener on host B receiving with the talker alive")

        t_cut = time.monotonic()
        hosts.cut(0)
        wait_until(lambda: any(v == 0 and t > t_cut for v, t in _events(log, "alive")), 10,
                   what="liveliness lost on host B after the cut")
        t_lost = next(t for v, t in _events(log, "alive") if v == 0 and t > t_cut)
        time.sleep(2.0)  # observe the silence: the talker keeps publishing at 5 Hz on host A
        during = [t for _, t in _events(log, "msg") if t > t_cut + 0.5]
        print(f"liveliness lost {t_lost - t_cut:.2f} s after the cut (lease {qos.LIVELINESS_LEASE_S} s)")
        assert t_lost - t_cut <= qos.LIVELINESS_LEASE_S + 1.0
        assert during == []

        t_restore = time.monotonic()
        hosts.restore(0)
        wait_until(lambda: any(t > t_restore for _, t in _events(log, "msg"))
                   and any(v == 1 and t > t_restore for v, t in _events(log, "alive")), 20,
                   what="delivery and liveliness back on host B after the restore")
        t_back = next(t for _, t in _events(log, "msg") if t > t_restore)
        print(f"messages again {t_back - t_restore:.2f} s after the restore")
    finally:
        processes.close()  # before the namespaces go (the fixture deletes them)



def test_host_environment_uses_subnet_discovery_static_peers_and_no_shared_memory():
    """No namespaces needed: what a process on host 1 of 3 gets."""
    net = HostNetwork(3, run_id="envcheck", subnet=5)
    env = net.environment(1, domain_id=17, base={})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and env["ROS_DOMAIN_ID"] == "17"
    assert env["ROS_STATIC_PEERS"].split(";") == ["10.77.5.1", "10.77.5.3"]
    assert env["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"
    assert net.exec_argv(2, ["true"])[-4:] == ["netns", "exec", "uas2-envcheck", "true"]


@pytest.mark.parametrize(("kwargs", "field"), [({"n_hosts": 0}, "n_hosts"), ({"n_hosts": 2, "subnet": 300}, "subnet"),
                                               ({"n_hosts": 2, "run_id": "a-b"}, "run_id")])
def test_bad_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=rf"netns\.{field}"):
        HostNetwork(**kwargs)
