"""MAVLink backend of the `Vehicle` interface: fly a real (or SITL) autopilot through position-target setpoints.

What it does (pymavlink, MAVLink 2 "common" dialect):
- connects over UDP or serial (url "udpin:HOST:PORT" (listen, PX4 SITL's offboard port 14540 by default),
  "udpout:HOST:PORT" (send first), or "serial:/dev/ttyX" with `baud`); default host 127.0.0.1;
- announces itself with HEARTBEAT at 1 Hz (MAV_TYPE_ONBOARD_CONTROLLER) and waits up to `heartbeat_timeout` for an
  autopilot's HEARTBEAT (TimeoutError otherwise, socket closed), then asks for LOCAL_POSITION_NED and ATTITUDE at
  `stream_rate` (MAV_CMD_SET_MESSAGE_INTERVAL);
- send_reference(): SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with position, velocity, acceleration, yaw
  and yaw rate (type_mask 0), converted from ENU in frames.py; re-sent at `setpoint_rate` by step() so the
  autopilot's offboard watchdog stays fed;
- step(): drains the link without blocking; LOCAL_POSITION_NED and ATTITUDE become the 12-state (frames.py
  conversions); NaN/Inf messages are rejected and counted in `rejected` (last good state kept);
- faults: "not ready" until both a LOCAL_POSITION_NED and an ATTITUDE have arrived (clears itself); "heartbeat
  lost" when no autopilot HEARTBEAT came for `heartbeat_lost_after` s — latched: a link that flapped is not trusted
  again without a new MavlinkVehicle.

VehicleState.u is NaN (the autopilot does not report its thrust/moments); VehicleState.t is the autopilot's
time_boot_ms / 1000 of the newest state message; position/velocity sigmas are the configured ones (LOCAL_POSITION_NED
carries no covariance).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable

import numpy as np
from pymavlink import mavutil

from uas_sim import frames
from uas_sim.tracking import Reference
from uas_sim.vehicle import Vehicle, VehicleState, check_step_dt

MAVLINK = mavutil.mavlink
_URL_PREFIXES = ("udpin:", "udpout:", "serial:")


def _positive(key: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"mavlink.{key}: must be a finite number > 0, got {value!r}")
    return float(value)


class MavlinkVehicle(Vehicle):
    """A MAVLink autopilot behind the `Vehicle` interface (module docstring)."""

    def __init__(
        self,
        url: str = "udpin:127.0.0.1:14540",
        baud: int = 57600,
        heartbeat_timeout: float = 5.0,
        heartbeat_lost_after: float = 2.0,
        setpoint_rate: float = 20.0,
        stream_rate: float = 50.0,
        source_system: int = 255,
        source_component: int = MAVLINK.MAV_COMP_ID_ONBOARD_COMPUTER,
        position_sigma: float = 0.1,
        velocity_sigma: float = 0.1,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not isinstance(url, str) or not url.startswith(_URL_PREFIXES):
            raise ValueError(f"mavlink.url: must start with one of {', '.join(_URL_PREFIXES)}, got {url!r}")
        if url.startswith("udp") and len(url.split(":")) != 3:
            raise ValueError(f"mavlink.url: UDP urls are udpin:HOST:PORT or udpout:HOST:PORT, got {url!r}")
        self.url = url
        self._hb_lost_after = _positive("heartbeat_lost_after", heartbeat_lost_after)
        self._setpoint_period = 1.0 / _positive("setpoint_rate", setpoint_rate)
        self._sigmas = (float(position_sigma), float(velocity_sigma))
        self._clock = clock
        self.rejected: Counter[str] = Counter()
        self._x = np.zeros(12)
        self._t = 0.0
        self._have_pos = self._have_att = False
        self._ref: Reference | None = None
        self._fault: str | None = None
        self._closed = False
        device = url[len("serial:") :] if url.startswith("serial:") else url
        self._conn = mavutil.mavlink_connection(
            device, baud=baud, source_system=source_system, source_component=source_component
        )
        self._t_start = clock()
        self._last_own_hb = -math.inf
        self._last_setpoint = -math.inf
        try:
            self._wait_for_autopilot(_positive("heartbeat_timeout", heartbeat_timeout))
            self._request_streams(_positive("stream_rate", stream_rate))
        except BaseException:
            self.shutdown()
            raise

    # -- link handling -------------------------------------------------------------------------------------------
    def _send_own_heartbeat(self, now: float) -> None:
        if now - self._last_own_hb >= 1.0:
            self._conn.mav.heartbeat_send(
                MAVLINK.MAV_TYPE_ONBOARD_CONTROLLER, MAVLINK.MAV_AUTOPILOT_INVALID, 0, 0, MAVLINK.MAV_STATE_ACTIVE
            )
            self._last_own_hb = now

    @staticmethod
    def _is_autopilot(msg: object) -> bool:
        return (
            msg.get_type() == "HEARTBEAT"
            and msg.autopilot != MAVLINK.MAV_AUTOPILOT_INVALID
            and msg.type not in (MAVLINK.MAV_TYPE_GCS, MAVLINK.MAV_TYPE_ONBOARD_CONTROLLER)
        )

    def _wait_for_autopilot(self, timeout: float) -> None:
        deadline = self._clock() + timeout
        while (now := self._clock()) < deadline:
            self._send_own_heartbeat(now)
            msg = self._conn.recv_match(type="HEARTBEAT", blocking=True, timeout=min(0.2, deadline - now))
            if msg is not None and self._is_autopilot(msg):
                self.target_system, self.target_component = msg.get_srcSystem(), msg.get_srcComponent()
                self._last_hb = self._clock()
                return
        raise TimeoutError(f"mavlink: no autopilot HEARTBEAT on {self.url} within {timeout} s")

    def _request_streams(self, rate: float) -> None:
        for msg_id in (MAVLINK.MAVLINK_MSG_ID_LOCAL_POSITION_NED, MAVLINK.MAVLINK_MSG_ID_ATTITUDE):
            self._conn.mav.command_long_send(
                self.target_system,
                self.target_component,
                MAVLINK.MAV_CMD_SET_MESSAGE_INTERVAL,
                0,
                msg_id,
                1e6 / rate,  # interval [us]
                0,
                0,
                0,
                0,
                0,
            )

    def _handle(self, msg: object) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA" or msg.get_srcSystem() != self.target_system:
            return
        if kind == "HEARTBEAT":
            if self._is_autopilot(msg):
                self._last_hb = self._clock()
        elif kind == "LOCAL_POSITION_NED":
            vals = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
            if not all(math.isfinite(v) for v in vals):
                self.rejected["LOCAL_POSITION_NED: non-finite"] += 1
                return
            self._x[0:3] = frames.ned_to_enu(vals[0:3])
            self._x[3:6] = frames.ned_to_enu(vals[3:6])
            self._t = max(self._t, msg.time_boot_ms / 1000.0)
            self._have_pos = True
        elif kind == "ATTITUDE":
            vals = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
            if not all(math.isfinite(v) for v in vals):
                self.rejected["ATTITUDE: non-finite"] += 1
                return
            self._x[6:9] = frames.attitude_from_mavlink(*vals[0:3])
            self._x[9:12] = frames.body_rates_frd_to_flu(vals[3:6])
            self._t = max(self._t, msg.time_boot_ms / 1000.0)
            self._have_att = True

    def _send_setpoint(self, now: float) -> None:
        ref = self._ref
        p, v, a = frames.enu_to_ned(ref.pos), frames.enu_to_ned(ref.vel), frames.enu_to_ned(ref.acc)
        self._conn.mav.set_position_target_local_ned_send(
            int((now - self._t_start) * 1000) & 0xFFFFFFFF,
            self.target_system,
            self.target_component,
            MAVLINK.MAV_FRAME_LOCAL_NED,
            0,  # type_mask: use position, velocity, acceleration, yaw and yaw rate
            *p,
            *v,
            *a,
            frames.yaw_enu_to_ned(ref.yaw),
            frames.yaw_rate_enu_to_ned(ref.yaw_rate),
        )
        self._last_setpoint = now

    # -- Vehicle interface ---------------------------------------------------------------------------------------
    def state(self) -> VehicleState:
        return VehicleState(self._t, self._x.copy(), np.full(4, np.nan), *self._sigmas)

    def send_reference(self, ref: Reference) -> None:
        if not isinstance(ref, Reference):
            raise TypeError(f"reference: expected tracking.Reference, got {type(ref).__name__}")
        self._ref = ref
        if self._fault is None and not self._closed:
            self._send_setpoint(self._clock())

    def step(self, dt: float) -> None:
        """Poll: dt is only validated (the autopilot keeps its own time); everything waiting is processed."""
        check_step_dt(dt)
        if self._fault is not None or self._closed:
            return
        while (msg := self._conn.recv_match(blocking=False)) is not None:
            self._handle(msg)
        now = self._clock()
        silent = now - self._last_hb
        if silent > self._hb_lost_after:
            self._fault = f"mavlink: heartbeat lost (no autopilot HEARTBEAT for {silent:.2f} s)"
            return
        self._send_own_heartbeat(now)
        if self._ref is not None and now - self._last_setpoint >= self._setpoint_period:
            self._send_setpoint(now)

    def fault(self) -> str | None:
        if self._fault is not None:
            return self._fault
        if self._closed:
            return "mavlink: shut down"
        if not (self._have_pos and self._have_att):
            return "mavlink: not ready (waiting for LOCAL_POSITION_NED and ATTITUDE)"
        return None

    def shutdown(self) -> None:
        if not self._closed:
            self._closed = True
            self._conn.close()
