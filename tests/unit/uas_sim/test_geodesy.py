"""geodesy: exact WGS84 formulas vs pyproj (oracle) and vs known points."""

import numpy as np
import pytest
from pyproj import Transformer

from uas_sim.geodesy import (
    WGS84_A,
    WGS84_B,
    LocalTangentPlane,
    ecef_to_geodetic,
    geodetic_to_ecef,
    track_to_velocity,
    velocity_to_track,
)

_TO_ECEF = Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)


def _random_points(n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    return rng.uniform(-89.9, 89.9, n), rng.uniform(-180, 180, n), rng.uniform(-500, 20000, n)


def test_known_points():
    np.testing.assert_allclose(geodetic_to_ecef(0, 0, 0), [WGS84_A, 0, 0], atol=1e-6)
    np.testing.assert_allclose(geodetic_to_ecef(0, 90, 100), [0, WGS84_A + 100, 0], atol=1e-6)
    np.testing.assert_allclose(geodetic_to_ecef(90, 0, 0), [0, 0, WGS84_B], atol=1e-6)
    np.testing.assert_allclose(geodetic_to_ecef(-90, 0, 10), [0, 0, -WGS84_B - 10], atol=1e-6)


def test_forward_matches_pyproj():
    lat, lon, h = _random_points(500)
    x, y, z = _TO_ECEF.transform(lon, lat, h)
    np.testing.assert_allclose(geodetic_to_ecef(lat, lon, h), np.stack([x, y, z], -1), atol=1e-6)


def test_inverse_matches_pyproj_and_round_trips():
    lat, lon, h = _random_points(500, seed=2)
    x, y, z = _TO_ECEF.transform(lon, lat, h)
    lat2, lon2, h2 = ecef_to_geodetic(np.stack([x, y, z], -1))
    np.testing.assert_allclose(lat2, lat, atol=1e-10)
    np.testing.assert_allclose(lon2, lon, atol=1e-10)
    np.testing.assert_allclose(h2, h, atol=1e-6)


def test_enu_axes_at_origin():
    ltp = LocalTangentPlane(47.0, 8.0, 400.0)
    np.testing.assert_allclose(ltp.to_enu(47.0, 8.0, 400.0), 0.0, atol=1e-8)
    np.testing.assert_allclose(ltp.to_enu(47.0, 8.0, 500.0), [0, 0, 100.0], atol=1e-8)
    north = ltp.to_enu(47.001, 8.0, 400.0)
    east = ltp.to_enu(47.0, 8.001, 400.0)
    assert north[1] > 100 and abs(north[0]) < 1e-6
    assert east[0] > 70 and abs(east[1]) < 0.01


def test_enu_distances_match_geodesic_for_short_baselines():
    """Horizontal ENU distance ~= ellipsoidal geodesic (pyproj.Geod) within the flat-earth drop error."""
    from pyproj import Geod

    geod = Geod(ellps="WGS84")
    ltp = LocalTangentPlane(51.47, -0.4543, 25.0)
    rng = np.random.default_rng(3)
    lat = 51.47 + rng.uniform(-0.05, 0.05, 100)
    lon = -0.4543 + rng.uniform(-0.08, 0.08, 100)
    enu = ltp.to_enu(lat, lon, 25.0)
    _, _, dist = geod.inv(np.full(100, -0.4543), np.full(100, 51.47), lon, lat)
    # a chord on the tangent plane is shorter than the arc by d^3/(24 R^2) < 1 mm at 6 km
    np.testing.assert_allclose(np.hypot(enu[:, 0], enu[:, 1]), dist, atol=0.05)


def test_enu_round_trip():
    ltp = LocalTangentPlane(-33.9, 151.2, 10.0)
    enu = np.random.default_rng(4).uniform(-30000, 30000, (200, 3))
    lat, lon, alt = ltp.to_geodetic(enu)
    np.testing.assert_allclose(ltp.to_enu(lat, lon, alt), enu, atol=1e-6)


def test_velocity_rotation_round_trip_and_convergence():
    ltp = LocalTangentPlane(45.0, 7.0, 0.0)
    v_local = track_to_velocity(100.0, 0.0, 0.0)  # due north where the aircraft is
    v = ltp.local_to_enu_velocity(45.0, 7.5, v_local)  # ~39 km east of the origin
    # meridian convergence: gamma ~= dlon * sin(lat) = 0.5 deg * 0.707
    assert np.degrees(np.arctan2(-v[0], v[1])) == pytest.approx(0.5 * np.sin(np.radians(45)), abs=0.01)
    np.testing.assert_allclose(ltp.enu_to_local_velocity(45.0, 7.5, v), v_local, atol=1e-9)


def test_track_velocity_round_trip():
    gs, trk, vz = velocity_to_track(track_to_velocity([50.0, 10.0], [90.0, 359.0], [3.0, -1.0]))
    np.testing.assert_allclose(gs, [50, 10])
    np.testing.assert_allclose(trk, [90, 359])
    np.testing.assert_allclose(vz, [3, -1])


@pytest.mark.parametrize("field,args", [("lat_deg", (91.0, 0.0)), ("lon_deg", (0.0, 181.0)), ("alt_m", (0, 0, np.nan))])
def test_invalid_origin_names_field(field, args):
    with pytest.raises(ValueError, match=field):
        LocalTangentPlane(*args)


def test_enu_matches_proj_topocentric():
    """Oracle: PROJ's own geodetic -> ECEF -> topocentric pipeline at the same origin."""
    lat0, lon0, h0 = 35.0, 139.7, 40.0
    topo = Transformer.from_pipeline(
        "+proj=pipeline +step +proj=cart +ellps=WGS84 "
        f"+step +proj=topocentric +ellps=WGS84 +lat_0={lat0} +lon_0={lon0} +h_0={h0}"
    )
    rng = np.random.default_rng(5)
    lat, lon, h = lat0 + rng.uniform(-0.5, 0.5, 300), lon0 + rng.uniform(-0.5, 0.5, 300), rng.uniform(0, 12000, 300)
    expected = np.stack(topo.transform(lon, lat, h), -1)
    np.testing.assert_allclose(LocalTangentPlane(lat0, lon0, h0).to_enu(lat, lon, h), expected, atol=1e-6)
