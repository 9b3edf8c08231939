"""Core traffic types: the published Track, the sensor Report that updates it, and their enums.

Why plain dataclasses: the track manager, the sensor models and the parsers exchange these without ROS; the
node
maps them onto uas_msgs/TrafficTrack in conversions.py. Frame: world ENU on the scenario's tangent plane,
units SI.
The enum values equal the TrafficTrack.msg constants (emitter numbering = MAVLink ADSB_EMITTER_TYPE).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class Source(enum.IntEnum):
    """Where a track's information comes from (TrafficTrack.SOURCE_*)."""

    SIM = 0  # scripted truth, no sensor in between
    ADSB = 1  # ADS-B: simulated receiver or recorded replay
    RADAR = 2  # GBSAA radar plots only: no identity
    MAVLINK = 3  # MAVLink ADSB_VEHICLE from an autopilot / receiver
    FUSED = 4  # radar plots associated with a cooperative (ADS-B / MAVLink) track


class EmitterCategory(enum.IntEnum):
    """ADS-B emitter category, MAVLink ADSB_EMITTER_TYPE numbering (TrafficTrack.EMITTER_*)."""

    NO_INFO = 0
    LIGHT = 1  # < 15500 lb, e.g. C172, PA-28
    SMALL = 2  # 15500-75000 lb, regional / business jets
    LARGE = 3  # 75000-300000 lb, A320 / B737
    HIGH_VORTEX_LARGE = 4  # B757
    HEAVY = 5  # > 300000 lb
    HIGHLY_MANEUVERABLE = 6
    ROTORCRAFT = 7
    GLIDER = 9
    LIGHTER_AIR = 10
    PARACHUTE = 11
    ULTRA_LIGHT = 12
    UAV = 14
    SPACE = 15

    @classmethod
    def parse(cls, value: int) -> EmitterCategory:
        """Map any wire value to a member; unassigned codes (8, 13, 16+) become NO_INFO."""
        try:
            return cls(int(value))
        except ValueError:
            return cls.NO_INFO


def _vec3(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,):
        raise ValueError(f"{name}: must have 3 components, got shape {np.shape(value)}")
    return arr


@dataclass
class Report:
    """One sensor report (an ADS-B message or a radar plot) in world ENU.

    pos [m], vel [m/s] or None when the sensor measures no velocity (radar). pos_cov (3, 3) [m^2] and vel_cov
    (3, 3) [(m/s)^2] are the sensor's declared error covariances; pos_bound / vel_bound (3,) are its declared
    hard
    error bounds per axis (what the sensor model guarantees, or what the data's quality indicator implies).
    icao is the 24-bit address (None for radar). time [s] is sim time of the measurement.
    """

    time: float
    source: Source
    pos: np.ndarray
    pos_cov: np.ndarray
    pos_bound: np.ndarray
    vel: np.ndarray | None = None
    vel_cov: np.ndarray | None = None
    vel_bound: np.ndarray | None = None
    icao: int | None = None
    callsign: str = ""
    category: EmitterCategory = EmitterCategory.NO_INFO
    on_ground: bool = False


@dataclass
class Track:
    """One published piloted-aircraft track (maps 1:1 onto uas_msgs/TrafficTrack).

    pos [m] / vel [m/s] ENU; pos_sigma / vel_sigma (3,) 1-sigma per axis, grown while coasting; pos_bound /
    vel_bound (3,) the declared hard error bounds per axis for the reach layer (docs/traffic.md, "Declared
    bounds").
    last_update [s] is the sim time of the last report that updated the track.
    """

    track_id: int
    icao: int | None
    callsign: str
    source: Source
    cooperative: bool
    category: EmitterCategory
    pos: np.ndarray
    vel: np.ndarray
    pos_sigma: np.ndarray
    vel_sigma: np.ndarray
    pos_bound: np.ndarray
    vel_bound: np.ndarray
    last_update: float
    on_ground: bool = False

    def __post_init__(self) -> None:
        for name in ("pos", "vel", "pos_sigma", "vel_sigma", "pos_bound", "vel_bound"):
            setattr(self, name, _vec3(getattr(self, name), f"track.{name}"))
