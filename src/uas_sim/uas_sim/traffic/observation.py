"""A decoded ADS-B position/velocity in geodetic terms, and its conversion to a world-ENU Report.

Replay files (OpenSky CSV, SBS-1) and MAVLink ADSB_VEHICLE all decode to AdsbObservation first, so the geodesy,
the unit handling and the "unknown component" rules live once, here:
- altitude unknown: on the ground -> the origin altitude; airborne -> rejected (no 3-D position);
- ground speed or track unknown: a position-only report (the tracker estimates the velocity);
- vertical rate unknown: vz = 0 with sigma = UNKNOWN_VERTICAL_RATE / bound_sigmas and bound UNKNOWN_VERTICAL_RATE.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uas_sim.geodesy import LocalTangentPlane, track_to_velocity
from uas_sim.traffic.adsb_model import AdsbQuality
from uas_sim.traffic.track import EmitterCategory, Report, Source

UNKNOWN_VERTICAL_RATE = 40.0  # [m/s] ~8000 ft/min: hard bound on |vz| when the vertical rate is not reported


class ParseError(ValueError):
    """The one documented error of every traffic parser: the input line / packet / message is unusable."""


@dataclass(frozen=True)
class AdsbObservation:
    """time [s] (recording or receive time), icao (24 bit), lat/lon [deg], alt [m above MSL] or None,
    ground_speed [m/s], track [deg clockwise from true north], vertical_rate [m/s, up] - each None if unknown."""

    time: float
    icao: int
    lat: float
    lon: float
    alt: float | None = None
    ground_speed: float | None = None
    track: float | None = None
    vertical_rate: float | None = None
    callsign: str = ""
    on_ground: bool = False
    category: EmitterCategory = EmitterCategory.NO_INFO


def check_observation(obs: AdsbObservation) -> AdsbObservation:
    """Range checks shared by all decoders; ParseError names the field."""
    if not 0 <= obs.icao < 2**24:
        raise ParseError(f"icao: must be a 24-bit address, got {obs.icao}")
    checks = [
        ("time", obs.time, -math.inf, math.inf),
        ("lat", obs.lat, -90.0, 90.0),
        ("lon", obs.lon, -180.0, 180.0),
        ("alt", obs.alt, -2000.0, 30000.0),
        ("ground_speed", obs.ground_speed, 0.0, 1500.0),
        ("track", obs.track, -360.0, 360.0),
        ("vertical_rate", obs.vertical_rate, -500.0, 500.0),
    ]
    for name, value, lo, hi in checks:
        if value is not None and not (math.isfinite(value) and lo <= value <= hi):
            raise ParseError(f"{name}: out of range [{lo}, {hi}]: {value}")
    return obs


def observation_to_report(
    obs: AdsbObservation, ltp: LocalTangentPlane, quality: AdsbQuality, source: Source, time: float
) -> Report:
    """ENU Report at sim time `time`; ParseError when the altitude of an airborne aircraft is unknown."""
    if obs.alt is None and not obs.on_ground:
        raise ParseError("alt: unknown altitude for an airborne aircraft")
    alt = ltp.alt0_m if obs.alt is None else obs.alt
    pos = ltp.to_enu(obs.lat, obs.lon, alt)
    vel = None
    if obs.ground_speed is not None and obs.track is not None:
        vz = 0.0 if obs.vertical_rate is None else obs.vertical_rate
        vel = ltp.local_to_enu_velocity(obs.lat, obs.lon, track_to_velocity(obs.ground_speed, obs.track, vz))
    rep = quality.report(
        time,
        source,
        pos,
        vel,
        icao=obs.icao,
        callsign=obs.callsign.strip(),
        category=obs.category,
        on_ground=obs.on_ground,
    )
    if vel is not None and obs.vertical_rate is None:
        rep.vel_cov[2, 2] = (UNKNOWN_VERTICAL_RATE / quality.bound_sigmas) ** 2
        rep.vel_bound[2] = UNKNOWN_VERTICAL_RATE
    return rep
