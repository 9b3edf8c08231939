"""Traffic node: publishes the piloted-aircraft picture on `tracks` (/traffic/tracks) at a fixed rate.

Declare, wire, convert, delegate, publish: the work is in service.py (sources + track manager); this file reads
parameters (config.py), ticks the service on a timer (sim time when use_sim_time), publishes TrafficTracks with the
periodic QoS (deadline + liveliness, uas_sim/qos.py), markers on ~/markers and counters on /diagnostics, and
optionally announces our agents (/uavN/state) as MAVLink ADSB_VEHICLE, and publishes the scripted flights' truth on
/sim/truth (uas_sim/truth.py; `complete` false when a replay or live source also feeds the picture).
"""

from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from uas_msgs.msg import AgentState, TrafficTracks
from uas_sim import qos
from uas_sim.node_main import run_node
from uas_sim.parameters import declare_fixed
from uas_sim.traffic import conversions
from uas_sim.traffic.config import DEFAULT_PARAMETERS, config_from_parameters
from uas_sim.traffic.mavlink_adsb import AgentBroadcast, MavlinkAdsbPublisher
from uas_sim.traffic.service import TrafficService
from uas_sim.truth import Body, SimTruth, TruthPublisher

AGENT_STALE_S = 2.0  # agent states older than this are not announced
DIAGNOSTICS_PERIOD_S = 1.0
MARKERS_PERIOD_S = 1.0  # viewers need no more; markers cost as much as the tracks themselves at 500 aircraft


class TrafficNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("traffic", **{"namespace": "/traffic", **kwargs})  # bare `ros2 run`: the system's names
        cfg = config_from_parameters(declare_fixed(self, DEFAULT_PARAMETERS))  # all fixed: the service is built once
        self.service = TrafficService(cfg)
        # scenario time = ROS time under use_sim_time, else seconds since this node started
        self._offset = 0.0 if self.get_parameter("use_sim_time").value else time.time()
        self._logged: set[str] = set()
        self.deadline_missed = 0
        events = PublisherEventCallbacks(deadline=self._on_deadline, liveliness=self._on_liveliness)
        self._tracks_pub = self.create_publisher(TrafficTracks, "tracks", qos.periodic(), event_callbacks=events)
        self._markers_pub = self.create_publisher(MarkerArray, "~/markers", qos.newest())
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", qos.newest())
        self._truth = TruthPublisher(self, SimTruth.KIND_AIRCRAFT)
        self._truth_complete = all(name.startswith("scripted_") for name in self.service.sources)
        self._agents: dict[int, tuple[float, AgentBroadcast]] = {}
        self._mavlink_out = MavlinkAdsbPublisher(cfg.origin, cfg.mavlink_out) if cfg.mavlink_out else None
        for agent_id in cfg.broadcast_agents:
            self.create_subscription(AgentState, f"/uav{agent_id}/state", self._on_agent_state, qos.periodic())
        self._last_diag = self._last_markers = -1e18
        self.tick_seconds_max = 0.0
        self.create_timer(1.0 / cfg.publish_rate, self._tick)
        self.get_logger().info(
            f"traffic: {len(self.service.aircraft)} scripted aircraft, sources {sorted(self.service.sources)}, "
            f"{cfg.publish_rate} Hz"
        )

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9 - self._offset

    def _tick(self) -> None:
        now = self._now()
        if now <= 0.0 and self._offset == 0.0:  # sim time not started yet
            return
        started = time.perf_counter()
        tracks = self.service.tick(now)
        stamp = conversions.time_msg(now + self._offset)
        self._tracks_pub.publish(conversions.tracks_to_msg(tracks, stamp, self._offset))
        self._truth.publish(now + self._offset, [Body(i, st.pos, st.vel, st.on_ground)
                                                 for i, a in enumerate(self.service.aircraft)
                                                 if (st := a.state(now)) is not None], self._truth_complete)
        if now - self._last_markers >= MARKERS_PERIOD_S:
            self._last_markers = now
            self._markers_pub.publish(conversions.tracks_to_markers(tracks, stamp))
        if self._mavlink_out is not None:
            fresh = [a for t, a in self._agents.values() if now - t <= AGENT_STALE_S]
            self._mavlink_out.send(fresh, now)
        if now - self._last_diag >= DIAGNOSTICS_PERIOD_S:
            self._last_diag = now
            counters = self.service.diagnostics()
            for kind in ("tracker_rejected", "tracker_corrected"):
                for cause in counters[kind]:
                    self._log_once(f"{kind}:{cause}", f"{kind.replace('_', ' ')}: {cause} (counted in /diagnostics)")
            counters["node"] = {
                "deadline_missed": self.deadline_missed,
                "tick_ms_max": round(1e3 * self.tick_seconds_max),
            }
            self._diag_pub.publish(conversions.diagnostics_msg(self.get_name(), counters, stamp))
        self.tick_seconds_max = max(self.tick_seconds_max, time.perf_counter() - started)

    def _on_agent_state(self, msg: AgentState) -> None:
        agent = conversions.agent_state_to_broadcast(msg)
        if agent is None:
            self._log_once("agent_state_nonfinite", "ignoring a non-finite agent state")
            return
        self._agents[agent.agent_id] = (self._now(), agent)

    def _on_deadline(self, event) -> None:
        self.deadline_missed += 1
        self._log_once("deadline", "offered deadline on tracks missed (tick too slow or clock stalled)")

    def _on_liveliness(self, event) -> None:
        self._log_once("liveliness", "liveliness of the tracks publisher lost")

    def _log_once(self, cause: str, text: str) -> None:
        if cause not in self._logged:
            self._logged.add(cause)
            self.get_logger().warning(text)

    def destroy_node(self) -> None:
        self.service.close()
        if self._mavlink_out is not None:
            self._mavlink_out.close()
        super().destroy_node()


def main() -> None:
    sys.exit(run_node(TrafficNode))


if __name__ == "__main__":
    main()
