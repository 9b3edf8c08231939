"""Ground truth of the simulation backends on /sim/truth (uas_msgs/SimTruth): for evaluation, never for control.

Why a topic: the run report and the live view judge safety on what really happened, as the batch campaign does on
its simulated truth (uas_bringup/safety_metrics.py), not on the estimates the nodes fly on. Who publishes: an agent
node whose vehicle is the simulator (`SimVehicle.true_state()`, at its state rate) and the traffic node for its
scripted flights (at its rate). A real vehicle (MAVLink backend) and replayed or live traffic have no truth here,
so nothing is published for them, and the traffic node's message says `complete=False` when such a source feeds the
picture. QoS: reliable, volatile, a deep queue (the recorder must not drop evaluation samples in a stall).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import Point, Vector3
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from std_msgs.msg import Header

from uas_msgs.msg import SimTruth, TruthBody

__all__ = ["TOPIC", "Body", "SimTruth", "TruthPublisher", "truth_msg", "truth_qos"]

TOPIC = "/sim/truth"
DEPTH = 50  # 5 s of one agent's truth at its 10 Hz state rate: a recorder stalled that long loses nothing


def truth_qos() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


@dataclass(frozen=True)
class Body:
    """One body's truth: id, position (3,) [m ENU], velocity (3,) [m/s ENU], on the ground (aircraft)."""

    ident: int
    position: np.ndarray
    velocity: np.ndarray
    on_ground: bool = False


def truth_msg(stamp_s: float, kind: int, bodies: Iterable[Body], complete: bool = True) -> SimTruth:
    """The SimTruth message of `bodies` of `kind` (SimTruth.KIND_*) at sim time `stamp_s` [s]."""
    out = SimTruth(header=Header(stamp=Time(nanoseconds=round(stamp_s * 1e9)).to_msg(), frame_id="world"),
                   kind=kind, complete=bool(complete))
    for b in bodies:
        (px, py, pz), (vx, vy, vz) = (float(x) for x in b.position), (float(x) for x in b.velocity)
        out.bodies.append(TruthBody(id=int(b.ident), position=Point(x=px, y=py, z=pz),
                                    velocity=Vector3(x=vx, y=vy, z=vz), on_ground=bool(b.on_ground)))
    return out


class TruthPublisher:
    """The /sim/truth publisher of one node, for bodies of one kind (SimTruth.KIND_AGENT or KIND_AIRCRAFT)."""

    def __init__(self, node: Node, kind: int) -> None:
        self._pub = node.create_publisher(SimTruth, TOPIC, truth_qos())
        self.kind = kind

    def publish(self, stamp_s: float, bodies: Iterable[Body], complete: bool = True) -> None:
        self._pub.publish(truth_msg(stamp_s, self.kind, bodies, complete))
