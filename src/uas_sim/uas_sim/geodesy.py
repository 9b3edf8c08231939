"""WGS84 geodetic <-> local ENU tangent plane, with the exact ellipsoid formulas.

Why: ADS-B and MAVLink give latitude/longitude/altitude; the stack works in a local ENU frame (x east, y
north,
z up) whose geodetic origin comes from the scenario (DESIGN.md, Conventions). The forward path
(geodetic -> ECEF -> ENU) is closed form; the inverse uses Bowring's ECEF -> geodetic iteration, which
converges
to < 1e-12 rad in 3 passes anywhere outside the Earth's core. Tested against pyproj (EPSG:4979 -> EPSG:4978)
and
against known points in tests/unit/uas_sim/test_geodesy.py.

Altitudes: ADS-B reports barometric or GNSS altitude above mean sea level, not ellipsoidal height. Over a
scenario a
few tens of km wide the geoid undulation is nearly constant, so giving the origin altitude in the same datum
as the
aircraft altitudes cancels it to well under a metre; the frame is then "ENU with up = altitude above the
origin".

All functions take scalars or numpy arrays (broadcast) in degrees and metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

WGS84_A = 6378137.0  # semi-major axis [m]
WGS84_F = 1.0 / 298.257223563  # flattening [-]
WGS84_B = WGS84_A * (1.0 - WGS84_F)  # semi-minor axis [m]
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared [-]
WGS84_EP2 = WGS84_E2 / (1.0 - WGS84_E2)  # second eccentricity squared [-]


def geodetic_to_ecef(lat_deg, lon_deg, h_m) -> np.ndarray:
    """Geodetic (deg, deg, m) -> ECEF [m], shape (..., 3). Exact: N = a / sqrt(1 - e^2 sin^2 phi)."""
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    h = np.asarray(h_m, dtype=float)
    sin_lat = np.sin(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sin_lat**2)
    x = (n + h) * np.cos(lat) * np.cos(lon)
    y = (n + h) * np.cos(lat) * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + h) * sin_lat
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def ecef_to_geodetic(ecef) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF [m] (..., 3) -> (lat deg, lon deg, h m). Bowring's iteration on the parametric latitude."""
    ecef = np.asarray(ecef, dtype=float)
    x, y, z = ecef[..., 0], ecef[..., 1], ecef[..., 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    beta = np.arctan2(z, (1.0 - WGS84_F) * p)  # parametric latitude, first guess
    for _ in range(4):
        lat = np.arctan2(z + WGS84_EP2 * WGS84_B * np.sin(beta) ** 3, p - WGS84_E2 * WGS84_A * np.cos(beta) ** 3)
        beta = np.arctan2((1.0 - WGS84_F) * np.sin(lat), np.cos(lat))
    sin_lat = np.sin(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sin_lat**2)
    # h from the projection on the normal: stable at all latitudes (no division by cos(lat) or sin(lat)).
    h = p * np.cos(lat) + z * sin_lat - n * (1.0 - WGS84_E2 * sin_lat**2)
    return np.degrees(lat), np.degrees(lon), h


@dataclass(frozen=True)
class LocalTangentPlane:
    """Local ENU frame at a geodetic origin (lat0, lon0 in deg, alt0 in m); x east, y north, z up."""

    lat0_deg: float
    lon0_deg: float
    alt0_m: float = 0.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.lat0_deg) or abs(self.lat0_deg) > 90.0:
            raise ValueError(f"origin.lat_deg: must be in [-90, 90], got {self.lat0_deg}")
        if not np.isfinite(self.lon0_deg) or abs(self.lon0_deg) > 180.0:
            raise ValueError(f"origin.lon_deg: must be in [-180, 180], got {self.lon0_deg}")
        if not np.isfinite(self.alt0_m):
            raise ValueError(f"origin.alt_m: must be finite, got {self.alt0_m}")

    @property
    def _origin_ecef(self) -> np.ndarray:
        return geodetic_to_ecef(self.lat0_deg, self.lon0_deg, self.alt0_m)

    @property
    def rotation(self) -> np.ndarray:
        """R (3, 3) with enu = R @ (ecef - ecef0); rows are the east, north, up unit vectors in ECEF."""
        return _enu_basis(self.lat0_deg, self.lon0_deg)

    def to_enu(self, lat_deg, lon_deg, alt_m) -> np.ndarray:
        """Geodetic -> ENU [m], shape (..., 3)."""
        d = geodetic_to_ecef(lat_deg, lon_deg, alt_m) - self._origin_ecef
        return d @ self.rotation.T

    def to_geodetic(self, enu) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """ENU [m] (..., 3) -> (lat deg, lon deg, alt m)."""
        ecef = np.asarray(enu, dtype=float) @ self.rotation + self._origin_ecef
        return ecef_to_geodetic(ecef)

    def local_to_enu_velocity(self, lat_deg, lon_deg, v_local) -> np.ndarray:
        """Velocity in the ENU frame AT (lat, lon) -> velocity in this plane's ENU frame, shape (..., 3).

        Exact rotation through ECEF, so meridian convergence (about 0.4 deg per 50 km east at 45 deg N) is
        handled.
        """
        return np.einsum("...ij,...j->...i", self.rotation @ _enu_basis(lat_deg, lon_deg).swapaxes(-1, -2), v_local)

    def enu_to_local_velocity(self, lat_deg, lon_deg, v_enu) -> np.ndarray:
        """Inverse of local_to_enu_velocity: this plane's ENU velocity -> ENU velocity at (lat, lon)."""
        return np.einsum("...ij,...j->...i", _enu_basis(lat_deg, lon_deg) @ self.rotation.T, v_enu)


def _enu_basis(lat_deg, lon_deg) -> np.ndarray:
    """Rows east, north, up in ECEF at (lat, lon), shape (..., 3, 3)."""
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    z = np.zeros_like(sl * so)
    rows = [[-so + z, co + z, z], [-sl * co, -sl * so, cl + z], [cl * co, cl * so, sl + z]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def track_to_velocity(ground_speed, track_deg, vertical_rate) -> np.ndarray:
    """(ground speed m/s, true track deg clockwise from north, climb m/s) -> local ENU velocity (..., 3)."""
    trk = np.radians(np.asarray(track_deg, dtype=float))
    gs = np.asarray(ground_speed, dtype=float)
    vz = np.asarray(vertical_rate, dtype=float)
    return np.stack(np.broadcast_arrays(gs * np.sin(trk), gs * np.cos(trk), vz), axis=-1)


def velocity_to_track(v_local) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local ENU velocity (..., 3) -> (ground speed m/s, true track deg in [0, 360), climb m/s)."""
    v = np.asarray(v_local, dtype=float)
    track = np.degrees(np.arctan2(v[..., 0], v[..., 1])) % 360.0
    return np.hypot(v[..., 0], v[..., 1]), track, v[..., 2]
