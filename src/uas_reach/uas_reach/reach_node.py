"""Reach node: every period, tubes of all agents and aircraft, all pair checks, alerts (core in monitor.py).

Topics (node ``reach`` in namespace ``/reach``): subscribes every ``/uavN/state`` (agents discovered at run time by
polling the graph) and ``/traffic/tracks``; publishes ``tubes`` (one ReachTube per owner), ``alerts`` (every
TubeAlert) and ``/uavN/alert`` (the agent's own), ``~/markers`` and ``/diagnostics`` (compute time, overruns,
fallbacks, rejected inputs). Bad input is rejected, counted and logged once per cause.
"""

from __future__ import annotations

import re
import sys
import time
from dataclasses import fields

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from uas_msgs.msg import AgentState, ReachTube, TrafficTracks, TubeAlert
from uas_sim.node_main import run_node
from uas_sim.qos import events, newest, periodic
from uas_sim.vehicle_params import load_vehicle

from . import conversions as conv
from .aircraft import load_aircraft_model
from .config import ReachConfig
from .models import KinematicEnvelope
from .monitor import ReachMonitor

STATE_TOPIC = re.compile(r"^/uav(\d+)/state$")
FUTURE_TOLERANCE_S = 1.0
TUBES_DEPTH = 200


class ReachNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("reach", **kwargs)
        dyn = ParameterDescriptor(dynamic_typing=True)
        defaults = ReachConfig()
        self.cfg = ReachConfig(
            **{
                f.name: self.declare_parameter(f.name, getattr(defaults, f.name), dyn).value
                for f in fields(ReachConfig)
            }
        )
        v = load_vehicle(self.cfg.vehicle)
        env = KinematicEnvelope(v.max_speed, v.max_accel, v.max_accel, v.max_climb_rate, v.max_descent_rate)
        self.monitor = ReachMonitor(self.cfg, env, load_aircraft_model())
        tubes_qos = newest()
        tubes_qos.depth = TUBES_DEPTH  # one message per owner each period: keep a whole period's worth
        self.tube_pub = self.create_publisher(ReachTube, "tubes", tubes_qos)
        self.alert_pub = self.create_publisher(TubeAlert, "alerts", events())
        self.marker_pub = self.create_publisher(MarkerArray, "~/markers", newest())
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", newest())
        self.create_subscription(TrafficTracks, "/traffic/tracks", self._on_tracks, periodic())
        self.agents: dict[int, tuple] = {}  # id -> (state subscription, alert publisher)
        self.rejected: dict[str, int] = {}
        self.overruns = 0
        self.fallback_periods = 0
        self.create_timer(self.cfg.period, self._cycle)
        self.create_timer(1.0, self._discover)
        self._discover()

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _reject(self, cause: str) -> None:
        self.rejected[cause] = self.rejected.get(cause, 0) + 1
        if self.rejected[cause] == 1:
            self.get_logger().warning(f"rejected input: {cause} (logged once; counted in diagnostics)")

    def _discover(self) -> None:
        for name, _ in self.get_topic_names_and_types():
            m = STATE_TOPIC.match(name)
            if m and int(m.group(1)) not in self.agents:
                i = int(m.group(1))
                sub = self.create_subscription(AgentState, name, lambda msg, i=i: self._on_state(i, msg), periodic())
                self.agents[i] = (sub, self.create_publisher(TubeAlert, f"/uav{i}/alert", events()))
                self.get_logger().info(f"tracking agent {i} ({name})")

    def _on_state(self, topic_id: int, msg: AgentState) -> None:
        try:
            snap = conv.agent_snapshot(msg, self.cfg.sigma_to_bound)
        except ValueError as e:
            return self._reject(str(e).split(":")[0])
        if snap.agent_id != topic_id:
            return self._reject("agent_state.agent_id: does not match its topic")
        if snap.stamp > self._now() + FUTURE_TOLERANCE_S:
            return self._reject("agent_state.header.stamp: in the future")
        if not self.monitor.update_agent(snap):
            self._reject("agent_state.header.stamp: older than the last state")

    def _on_tracks(self, msg: TrafficTracks) -> None:
        try:
            conv.check_tracks(msg)
        except ValueError as e:
            return self._reject(str(e).split(":")[0])
        good, stamp = [], conv.to_seconds(msg.header.stamp)
        for t in msg.tracks:
            try:
                good.append(conv.aircraft_track(t, self.cfg.sigma_to_bound, stamp))
            except ValueError as e:
                self._reject(str(e).split(":")[0])
        self.monitor.update_tracks(good)

    def _cycle(self) -> None:
        now = self._now()
        res = self.monitor.cycle(now, deadline=time.perf_counter() + self.cfg.budget_fraction * self.cfg.period)
        stamp = conv.to_time(now)
        if res.fallback:
            self.fallback_periods += 1
            self.get_logger().warning(
                f"period did not finish in budget: {len(res.fallback)} cached tubes grown and published", once=True
            )
        self.overruns += int(res.overrun)
        in_conflict = {c.agent_id for c in res.conflicts}
        markers = MarkerArray()
        for kind, tubes in ((ReachTube.OWNER_AGENT, res.agent_tubes), (ReachTube.OWNER_AIRCRAFT, res.aircraft_tubes)):
            label = "agent" if kind == ReachTube.OWNER_AGENT else "aircraft"
            for i, tube in tubes.items():
                fb = (label, i) in res.fallback
                self.tube_pub.publish(conv.tube_msg(tube, i, kind, stamp, fb, self.cfg.zonotope_order))
                alert = kind == ReachTube.OWNER_AGENT and i in in_conflict
                markers.markers.append(conv.tube_marker(tube, label, i, stamp, alert))
        for c in res.conflicts:
            self._alert(conv.alert_msg(c, stamp))
        for agent_id, other_id, other_kind in res.cleared:
            self._alert(conv.clear_msg(agent_id, other_id, other_kind, stamp))
        self.marker_pub.publish(markers)
        self._diagnostics(res, stamp)

    def _alert(self, msg: TubeAlert) -> None:
        self.alert_pub.publish(msg)
        if msg.agent_id in self.agents:
            self.agents[msg.agent_id][1].publish(msg)

    def _diagnostics(self, res, stamp) -> None:
        level = DiagnosticStatus.WARN if res.overrun else DiagnosticStatus.OK
        values = {
            "compute_time_ms": f"{res.compute_time * 1e3:.2f}",
            "period_ms": f"{self.cfg.period * 1e3:.0f}",
            "overrun": str(res.overrun),
            "overruns_total": str(self.overruns),
            "fallback_tubes": str(len(res.fallback)),
            "fallback_periods_total": str(self.fallback_periods),
            "agents": str(len(res.agent_tubes)),
            "aircraft": str(len(res.aircraft_tubes)),
            "conflicts": str(len(res.conflicts)),
            **{f"rejected[{k}]": str(v) for k, v in self.rejected.items()},
        }
        status = DiagnosticStatus(
            level=level,
            name="reach",
            hardware_id="uas_reach",
            message="deadline overrun: cached tubes used" if res.overrun else "ok",
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        self.diag_pub.publish(DiagnosticArray(header=conv.header(stamp), status=[status]))


def main() -> None:
    sys.exit(run_node(ReachNode))
