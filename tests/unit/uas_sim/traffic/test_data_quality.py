"""Data quality of real ADS-B (issue #18): a recording with the defects seen in real Zurich (LSZH) data, replayed
through the traffic service as the node would, sim-time driven.

No recorded real data is in the repository, so the fixture is synthetic, written by this module with the defects
reported in issue #18, on LSZH's geometry (field elevation 432 m, OpenSky historical CSV columns, NACp-9 quality
declared, GNSS-grade position noise of 3 m):
- PARKED: a parked airliner at a stand whose rows carry a stale velocity (240.8 m/s, vertical rate -72.2 m/s, on
  ground, position not moving);
- HIGHALT: a taxiing airliner whose on-ground rows carry a pressure altitude of 8140 m;
- POSONLY: a taxiing airliner sending positions only (no velocity), with a 40 s gap (shadowed by a hangar);
- FROZEN: an airborne departure turning at 3 deg/s whose track angle freezes for 24 s (stale velocity message).
Each defect must be corrected and counted by cause, the ground tracks must stay on the aircraft with bounds of the
ground envelope (not 350 m/s), and every aircraft keeps one track id.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uas_sim.geodesy import LocalTangentPlane
from uas_sim.traffic.config import DEFAULT_PARAMETERS, config_from_parameters
from uas_sim.traffic.service import TrafficService
from uas_sim.traffic.tracker import TrackerConfig

ORIGIN = (47.4647, 8.5492, 432.0)   # LSZH aerodrome reference point, field elevation [m]
LTP = LocalTangentPlane(*ORIGIN)
T0 = 1_700_000_000.0                # recording epoch [s]
HEADER = "time,icao24,lat,lon,velocity,heading,vertrate,callsign,onground,baroaltitude,geoaltitude,lastposupdate"


def _truth() -> dict[str, tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """name -> (icao, t (n,) [s], ENU pos (n, 3) [m], ENU vel (n, 3) [m/s]) sampled at 1 s over 300 s."""
    t = np.arange(0.0, 300.0, 1.0)
    out = {}
    stand = np.array([-600.0, 400.0, 0.0])
    out["PARKED"] = (0x4B1801, t, np.tile(stand, (t.size, 1)), np.zeros((t.size, 3)))
    for name, icao, start, speed in (("HIGHALT", 0x4B1802, (-1500.0, -200.0), 8.0),
                                     ("POSONLY", 0x4B1803, (-1500.0, 300.0), 10.0)):
        pos = np.c_[start[0] + speed * t, np.full(t.size, start[1]), np.zeros(t.size)]
        out[name] = (icao, t, pos, np.tile([speed, 0.0, 0.0], (t.size, 1)))
    course = np.radians(90.0 + 3.0 * t)   # 80 m/s climbing turn, 3 deg/s, 8 m/s climb from 500 m
    vel = np.c_[80.0 * np.sin(course), 80.0 * np.cos(course), np.full(t.size, 8.0)]
    step = np.r_[np.zeros((1, 3)), 0.5 * (vel[1:] + vel[:-1])]   # trapezoidal integral of the velocity, dt 1 s
    pos = np.array([-500.0, -800.0, 500.0]) + np.cumsum(step, axis=0)
    out["FROZEN"] = (0x4B1804, t, pos, vel)
    return out


def _rows() -> list[str]:
    rng = np.random.default_rng(18)
    rows = []
    for name, (icao, t, pos, vel) in _truth().items():
        for k, tk in enumerate(t):
            on_ground = name != "FROZEN"
            if name == "PARKED" and k % 10:
                continue   # a parked aircraft is heard every 10 s
            if name == "POSONLY" and (k % 2 or 100 <= tk < 140):
                continue   # every 2 s, and nothing for 40 s
            p = pos[k] + rng.normal(0.0, 3.0, 3) * [1, 1, 0]
            lat, lon, alt = LTP.to_geodetic(p)
            baro = float(alt)   # QNH 1013.25 hPa: pressure altitude = altitude (the QNH is issue #18 item 4)
            v_local = LTP.enu_to_local_velocity(lat, lon, vel[k])
            gs, heading, vrate = math.hypot(v_local[0], v_local[1]), math.degrees(
                math.atan2(v_local[0], v_local[1])) % 360, float(v_local[2])
            if name == "PARKED":
                gs, heading, vrate = 240.8, 281.0, -72.2
            if name == "HIGHALT":
                baro = 8140.0
            if name == "FROZEN" and 120 <= tk < 144:
                heading = math.degrees(math.atan2(vel[120, 0], vel[120, 1])) % 360   # frozen at t = 120 s
            velocity = "" if name == "POSONLY" else f"{gs:.2f}"
            hdg = "" if name == "POSONLY" else f"{heading:.2f}"
            vr = "" if name == "POSONLY" else f"{vrate:.2f}"
            rows.append((T0 + tk, f"{T0 + tk:.0f},{icao:06x},{float(lat):.7f},{float(lon):.7f},{velocity},{hdg},{vr},"
                                  f"{name:<8},{on_ground},{baro:.1f},{float(alt):.1f},{T0 + tk:.3f}"))
    return [HEADER] + [r for _, r in sorted(rows)]


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    """(service, per-aircraft published tracks over time) of the fixture replayed at the node's 2 Hz."""
    path = tmp_path_factory.mktemp("lszh") / "lszh_defects.csv"
    path.write_text("\n".join(_rows()) + "\n")
    params = {**DEFAULT_PARAMETERS, "origin": list(ORIGIN), "sensors": [""],
              "replay_yaml": f"[{{file: '{path}', time_offset: 1.0}}]"}
    svc = TrafficService(config_from_parameters(params))
    truth = _truth()
    by_icao = {icao: name for name, (icao, *_) in truth.items()}
    seen: dict[str, list] = {name: [] for name in truth}
    for k in range(1, 2 * 302):
        now = 0.5 * k
        for tr in svc.tick(now):
            seen[by_icao[tr.icao]].append((now, tr))
    return svc, seen, truth


def _truth_at(truth, name: str, t_sim: float) -> np.ndarray:
    _, t, pos, _ = truth[name]
    return np.array([np.interp(t_sim - 1.0, t, pos[:, i]) for i in range(3)])


def test_each_defect_is_corrected_and_counted_by_cause(replay):
    svc, _, _ = replay
    corrected = svc.tracker.corrected
    assert corrected["ground_speed"] == 30          # every PARKED row: 240.8 m/s on the ground
    assert corrected["ground_altitude"] == 300      # every HIGHALT row: 8140 m on the ground
    assert corrected["stale_velocity"] >= 5         # FROZEN: the frozen track angle, once it is provably wrong
    assert set(corrected) == {"ground_speed", "ground_altitude", "stale_velocity"}
    diag = svc.diagnostics()
    assert diag["tracker_corrected"] == dict(corrected) and diag["tracker"]["resumed"] == 1   # POSONLY's gap


def test_ground_aircraft_stay_on_their_tracks_with_ground_envelope_bounds(replay):
    _, seen, truth = replay
    for name in ("PARKED", "HIGHALT", "POSONLY"):
        err = [np.linalg.norm(tr.pos[:2] - _truth_at(truth, name, t)[:2]) for t, tr in seen[name]]
        assert np.median(err) <= 30.0, name                        # issue #18 target: ground median <= 30 m
        for t, tr in seen[name]:
            e = np.abs(tr.pos - _truth_at(truth, name, t))
            assert np.all(e <= tr.pos_bound + 1e-6), (name, t, e, tr.pos_bound)   # declared bounds hold
            assert abs(tr.pos[2]) < 50.0, (name, t, tr.pos)       # on the field, not at 8140 m
            coasted = TrackerConfig().max_accel * (t - tr.last_update)   # the bound grows while coasting
            assert np.all(tr.vel_bound[:2] <= 100.0 + np.abs(tr.vel[:2]) + coasted + 1e-6), (name, tr.vel_bound)
    # position-only on the ground, up to 2 s after a report: bounds of the ground envelope and the position
    # differences, not 350 m/s x 2 s = 700 m (issue #18: 400-900 m within 1-3 s)
    fresh = [tr.pos_bound[:2].max() for t, tr in seen["POSONLY"] if t - tr.last_update <= 2.0]
    assert len(fresh) > 200 and max(fresh) < 250.0


def test_every_aircraft_keeps_one_track_id_through_gaps(replay):
    _, seen, _ = replay
    for name, tracks in seen.items():
        assert len({tr.track_id for _, tr in tracks}) == 1, name
    assert len({tracks[0][1].track_id for tracks in seen.values()}) == 4


def test_a_frozen_velocity_is_caught_and_the_track_recovers_from_the_positions(replay):
    """The check catches the frozen track angle once the 10 s window proves it (about 8 s in, the angle 25 deg
    off): the track drifts up to ~120 m meanwhile (measured), then its velocity restarts from the positions."""
    _, seen, truth = replay
    err = {t: np.linalg.norm(tr.pos - _truth_at(truth, "FROZEN", t)) for t, tr in seen["FROZEN"]}
    assert max(e for t, e in err.items() if t < 121.0) < 15.0              # before the freeze
    assert max(e for t, e in err.items() if 121.0 <= t < 145.0) < 150.0     # while frozen: caught, not at once
    assert max(e for t, e in err.items() if 133.0 <= t < 145.0) < 30.0      # still frozen, track recovered
    assert max(e for t, e in err.items() if 145.0 <= t <= 300.0) < 30.0   # (the truth ends at 300 s)
