"""Every uas_msgs interface survives rclpy publish/subscribe (and the services a call) in one process."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from ros_harness import populated
from uas_sim import qos

MSG_DIR = Path(__file__).resolve().parents[2] / "src" / "uas_msgs" / "msg"
MESSAGES = sorted(p.stem for p in MSG_DIR.glob("*.msg"))


def test_every_message_file_is_generated():
    module = importlib.import_module("uas_msgs.msg")
    assert len(MESSAGES) >= 12
    missing = [name for name in MESSAGES if not hasattr(module, name)]
    assert missing == []


@pytest.mark.parametrize("name", MESSAGES)
def test_message_round_trip_in_process(ros, name):
    cls = getattr(importlib.import_module("uas_msgs.msg"), name)
    sent = populated(cls, seed=7)
    assert sent != cls(), "populated() must change every field"
    node = ros.helper_node(f"rt_{name.lower()}")
    got = []
    pub = node.create_publisher(cls, f"rt/{name}", qos.events())
    node.create_subscription(cls, f"rt/{name}", got.append, qos.events())
    ros.spin_until(lambda: pub.get_subscription_count() == 1, what="matching")
    pub.publish(sent)
    ros.spin_until(lambda: len(got) == 1, what=f"{name} delivery")
    assert got[0] == sent


def test_set_coverage_area_service_in_process(ros):
    from uas_msgs.srv import SetCoverageArea

    node = ros.helper_node("srv_rt")
    seen = []

    def handle(req, resp):
        seen.append(req)
        resp.accepted = req.sensor_range > 0
        resp.reason = "" if resp.accepted else "sensor_range: must be > 0"
        resp.revision = 4
        return resp

    node.create_service(SetCoverageArea, "set_area", handle)
    client = node.create_client(SetCoverageArea, "set_area")
    ros.spin_until(client.service_is_ready, what="service")
    req = populated(SetCoverageArea.Request, seed=3)
    req.sensor_range = -1.0
    future = client.call_async(req)
    ros.spin_until(future.done, what="service response")
    assert seen[0] == req
    assert future.result().accepted is False
    assert "sensor_range" in future.result().reason
