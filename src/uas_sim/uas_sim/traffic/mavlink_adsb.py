"""MAVLink ADSB_VEHICLE in (receiver / autopilot -> tracks) and out (our agents -> ground station / ATC display).

Units on the wire (MAVLink common.xml, ADSB_VEHICLE #246): lat/lon degE7, altitude mm above MSL (altitude_type:
0 pressure/QNH, 1 geometric), heading cdeg (0..35999, true track), hor_velocity cm/s, ver_velocity cm/s (up),
tslc s since last communication, flags ADSB_FLAGS_*. Validity rules (honoured here, tested):
- no VALID_COORDS -> rejected ("invalid_coords"); no VALID_ALTITUDE -> rejected unless on the ground;
- VALID_HEADING and VALID_VELOCITY both needed for a horizontal velocity, else a position-only report;
- no VERTICAL_VELOCITY_VALID -> vertical rate unknown (observation.py inflates its sigma);
- VALID_CALLSIGN gates the callsign. tslc > max_age -> rejected ("stale"); report time = receive time - tslc.
Every datagram is parsed on its own with pymavlink's robust parser, so garbage bytes and truncated packets are
counted ("bad_data") and never leak into the next datagram.
"""

from __future__ import annotations

import math
import socket
from collections import Counter
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from uas_sim.geodesy import LocalTangentPlane, velocity_to_track
from uas_sim.traffic.adsb_model import AdsbQuality
from uas_sim.traffic.observation import AdsbObservation, ParseError, check_observation, observation_to_report
from uas_sim.traffic.track import EmitterCategory, Report, Source

FLAG_COORDS = mavlink.ADSB_FLAGS_VALID_COORDS
FLAG_ALTITUDE = mavlink.ADSB_FLAGS_VALID_ALTITUDE
FLAG_HEADING = mavlink.ADSB_FLAGS_VALID_HEADING
FLAG_VELOCITY = mavlink.ADSB_FLAGS_VALID_VELOCITY
FLAG_CALLSIGN = mavlink.ADSB_FLAGS_VALID_CALLSIGN
FLAG_SIMULATED = mavlink.ADSB_FLAGS_SIMULATED
FLAG_VERTICAL_VELOCITY = mavlink.ADSB_FLAGS_VERTICAL_VELOCITY_VALID
MAX_DATAGRAM = 65535


def observation_from_adsb_vehicle(msg, receive_time: float, max_age: float = 10.0) -> AdsbObservation:
    """Decode an ADSB_VEHICLE message (pymavlink object); ParseError names the cause."""
    flags = int(msg.flags)
    if not flags & FLAG_COORDS:
        raise ParseError("invalid_coords: ADSB_FLAGS_VALID_COORDS not set")
    if msg.tslc > max_age:
        raise ParseError(f"stale: tslc {msg.tslc} s > {max_age} s")
    callsign = msg.callsign if isinstance(msg.callsign, str) else bytes(msg.callsign).decode("ascii", "replace")
    has_velocity = flags & FLAG_HEADING and flags & FLAG_VELOCITY
    return check_observation(
        AdsbObservation(
            time=receive_time - msg.tslc,
            icao=int(msg.ICAO_address),
            lat=msg.lat * 1e-7,
            lon=msg.lon * 1e-7,
            alt=msg.altitude * 1e-3 if flags & FLAG_ALTITUDE else None,
            ground_speed=msg.hor_velocity * 1e-2 if has_velocity else None,
            track=msg.heading * 1e-2 if has_velocity else None,
            vertical_rate=msg.ver_velocity * 1e-2 if flags & FLAG_VERTICAL_VELOCITY else None,
            callsign=callsign.rstrip("\x00").strip() if flags & FLAG_CALLSIGN else "",
            category=EmitterCategory.parse(msg.emitter_type),
        )
    )


@dataclass(frozen=True)
class MavlinkInConfig:
    host: str = "127.0.0.1"
    port: int = 14560
    max_age: float = 10.0  # [s] oldest tslc accepted
    quality: AdsbQuality = field(default_factory=AdsbQuality)
    max_datagrams_per_poll: int = 10000

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            raise ValueError(f"mavlink_in.port: must be in [0, 65535], got {self.port}")
        if not self.max_age >= 0:
            raise ValueError(f"mavlink_in.max_age: must be >= 0, got {self.max_age}")


class AdsbVehicleDecoder:
    """Datagram bytes -> ADSB_VEHICLE Reports, with counters per cause (no socket: fuzzable on its own)."""

    def __init__(self, ltp: LocalTangentPlane, config: MavlinkInConfig) -> None:
        self.ltp, self.config = ltp, config
        self.counters: Counter[str] = Counter()

    def decode_datagram(self, data: bytes, receive_time: float) -> list[Report]:
        """All ADSB_VEHICLE reports in one datagram; everything else is counted, nothing raises."""
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        try:
            messages = parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises assorted errors on hostile input; a bad datagram is only counted
            self.counters["bad_data"] += 1
            return []
        if parser.buf_len() > 0:  # a truncated packet at the end of the datagram
            self.counters["bad_data"] += 1
        out = []
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                self.counters["bad_data"] += 1
            elif msg.get_type() == "ADSB_VEHICLE":
                try:
                    obs = observation_from_adsb_vehicle(msg, receive_time, self.config.max_age)
                    out.append(observation_to_report(obs, self.ltp, self.config.quality, Source.MAVLINK, obs.time))
                except ParseError as exc:
                    self.counters[str(exc).split(":")[0]] += 1
                else:
                    self.counters["adsb_vehicle"] += 1
            else:
                self.counters["other_messages"] += 1
        return out


class MavlinkAdsbListener:
    """Non-blocking UDP listener (bound to config.host, 127.0.0.1 by default): ADSB_VEHICLE -> Reports."""

    def __init__(self, ltp: LocalTangentPlane, config: MavlinkInConfig = MavlinkInConfig()) -> None:
        self.decoder = AdsbVehicleDecoder(ltp, config)
        self.counters = self.decoder.counters
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self._sock.bind((config.host, config.port))

    @property
    def address(self) -> tuple[str, int]:
        return self._sock.getsockname()

    def step(self, t0: float, t1: float) -> list[Report]:
        """ReportSource protocol: everything that arrived, stamped with receive time t1 (minus tslc)."""
        return self.poll(t1)

    def poll(self, receive_time: float) -> list[Report]:
        """Drain the socket without blocking."""
        out = []
        for _ in range(self.decoder.config.max_datagrams_per_poll):
            try:
                data = self._sock.recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.counters["socket_error"] += 1
                break
            self.counters["datagrams"] += 1
            out += self.decoder.decode_datagram(data, receive_time)
        return out

    def close(self) -> None:
        self._sock.close()


@dataclass(frozen=True)
class AgentBroadcast:
    """One of our agents to announce: agent_id, pos [m] / vel [m/s] world ENU."""

    agent_id: int
    pos: tuple[float, float, float]
    vel: tuple[float, float, float]


@dataclass(frozen=True)
class MavlinkOutConfig:
    host: str = "127.0.0.1"
    port: int = 14550  # where the ground station listens
    system_id: int = 250
    component_id: int = 156  # MAV_COMP_ID_ADSB
    icao_base: int = 0xF00000  # agent N is announced as icao_base + N (a block outside assigned national ranges)
    callsign_prefix: str = "UAV"
    simulated: bool = True  # sets ADSB_FLAGS_SIMULATED

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            raise ValueError(f"mavlink_out.port: must be in [0, 65535], got {self.port}")
        if not 0 <= self.icao_base < 2**24 - 4096:
            raise ValueError(f"mavlink_out.icao_base: must leave room for 4096 agents, got {self.icao_base}")
        if not 1 <= self.system_id <= 255:
            raise ValueError(f"mavlink_out.system_id: must be in [1, 255], got {self.system_id}")


def adsb_vehicle_for_agent(agent: AgentBroadcast, ltp: LocalTangentPlane, config: MavlinkOutConfig):
    """The ADSB_VEHICLE message (emitter type UAV) announcing one agent."""
    lat, lon, alt = ltp.to_geodetic(agent.pos)
    v_local = ltp.enu_to_local_velocity(lat, lon, agent.vel)
    gs, track, vz = velocity_to_track(v_local)
    flags = FLAG_COORDS | FLAG_ALTITUDE | FLAG_HEADING | FLAG_VELOCITY | FLAG_CALLSIGN | FLAG_VERTICAL_VELOCITY
    if config.simulated:
        flags |= FLAG_SIMULATED
    callsign = f"{config.callsign_prefix}{agent.agent_id}"[:8].encode("ascii", "replace")
    return mavlink.MAVLink_adsb_vehicle_message(
        ICAO_address=config.icao_base + agent.agent_id,
        lat=round(float(lat) * 1e7),
        lon=round(float(lon) * 1e7),
        altitude_type=mavlink.ADSB_ALTITUDE_TYPE_GEOMETRIC,
        altitude=round(float(alt) * 1e3),
        heading=round(float(track) * 100) % 36000,
        hor_velocity=min(round(float(gs) * 100), 65535),
        ver_velocity=max(-32768, min(32767, round(float(vz) * 100))),
        callsign=callsign,
        emitter_type=mavlink.ADSB_EMITTER_TYPE_UAV,
        tslc=0,
        flags=flags,
        squawk=0,
    )


class MavlinkAdsbPublisher:
    """Sends our agents as ADSB_VEHICLE (and a 1 Hz HEARTBEAT, so ground stations list the source) over UDP."""

    def __init__(self, ltp: LocalTangentPlane, config: MavlinkOutConfig = MavlinkOutConfig()) -> None:
        self.ltp, self.config = ltp, config
        self._mav = mavlink.MAVLink(None, srcSystem=config.system_id, srcComponent=config.component_id)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._target = (config.host, config.port)
        self._last_heartbeat = -math.inf
        self.sent = 0

    def send(self, agents: list[AgentBroadcast], now: float) -> None:
        if now - self._last_heartbeat >= 1.0:
            hb = mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_ADSB, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
            )
            self._send(hb)
            self._last_heartbeat = now
        for agent in agents:
            self._send(adsb_vehicle_for_agent(agent, self.ltp, self.config))

    def _send(self, msg) -> None:
        try:
            self._sock.sendto(msg.pack(self._mav), self._target)
            self.sent += 1
        except OSError:  # nobody listening / network down: a ground station is optional
            pass

    def close(self) -> None:
        self._sock.close()
