"""GBSAA radar model: detection probability, scan timing, polar noise, ENU covariance and bounds, coverage."""

import math

import numpy as np
import pytest
from unit.uas_sim.traffic.sensor_fixtures import ring_of_aircraft, straight_aircraft
from unit.uas_sim.traffic.sensor_fixtures import run_sensor as _run

from uas_sim.traffic.radar_model import RadarConfig, RadarSensor, enu_to_polar, polar_jacobian, polar_to_enu


def _nearest_truth(report, aircraft):
    """Radar plots carry no identity: the truth is the aircraft closest to the plot at its time."""
    states = [a.state(report.time) for a in aircraft]
    return min((s for s in states if s is not None), key=lambda s: np.linalg.norm(s.pos - report.pos))


def test_one_plot_per_scan_with_pd():
    aircraft = ring_of_aircraft(24)
    cfg = RadarConfig(site=(0, 0, 0), pd=0.8)
    reports = _run(RadarSensor(aircraft, cfg), 400.0)
    looks = 24 * 400.0 / cfg.scan_period
    assert len(reports) == pytest.approx(cfg.pd * looks, abs=4 * math.sqrt(looks * 0.8 * 0.2))
    assert all(r.icao is None and r.vel is None for r in reports)
    # every plot of the same aircraft is a whole number of scans after the previous one
    track0 = [r.time for r in reports if np.linalg.norm(r.pos - aircraft[0].state(r.time).pos) < 500]
    ratios = np.diff(track0) / cfg.scan_period
    np.testing.assert_allclose(ratios, np.round(ratios), atol=0.02)


def test_polar_noise_statistics_covariance_and_bound():
    aircraft = ring_of_aircraft(12, radius=15000.0, height=1500.0)
    cfg = RadarConfig(site=(0, 0, 0), pd=1.0)
    sensor = RadarSensor(aircraft, cfg)
    reports = _run(sensor, 1200.0)
    truths = [_nearest_truth(r, aircraft) for r in reports]
    polar_err = np.array([enu_to_polar(r.pos) - enu_to_polar(s.pos) for r, s in zip(reports, truths, strict=True)])
    polar_err[:, 1] = (polar_err[:, 1] + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(polar_err.std(axis=0), cfg.polar_sigma, rtol=0.06)
    enu_err = np.array([r.pos - s.pos for r, s in zip(reports, truths, strict=True)])
    # the declared covariance whitens the errors: Mahalanobis d^2 ~ chi2(3), mean 3 (truncation: slightly less)
    d2 = np.array([e @ np.linalg.solve(r.pos_cov, e) for e, r in zip(enu_err, reports, strict=True)])
    assert d2.mean() == pytest.approx(3.0, rel=0.06)
    assert np.all(np.abs(enu_err) <= np.array([r.pos_bound for r in reports]))


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = np.array([rng.uniform(500, 30000), rng.uniform(-np.pi, np.pi), rng.uniform(0, 1.2)])
        h = np.array([1e-3, 1e-7, 1e-7])
        fd = np.stack(
            [(polar_to_enu(p + h * e) - polar_to_enu(p - h * e)) / (2 * h[i]) for i, e in enumerate(np.eye(3))], 1
        )
        np.testing.assert_allclose(polar_jacobian(p), fd, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(enu_to_polar(polar_to_enu(p)), p, atol=1e-9)


def test_coverage_limits():
    cfg = RadarConfig(site=(0, 0, 0), range_max=20000.0, elevation_max_deg=30.0, elevation_min_deg=0.5)
    far = straight_aircraft(1, [0, 25000, 1000], [0, 10, 0])  # beyond range_max
    overhead = straight_aircraft(2, [300, 300, 2000], [1, 0, 0])  # inside the cone of silence
    low = straight_aircraft(3, [15000, 0, 50], [0, 5, 0])  # below the minimum elevation (0.19 deg)
    seen = straight_aircraft(4, [10000, 0, 800], [0, 5, 0])
    reports = _run(RadarSensor([far, overhead, low, seen], cfg), 200.0)
    assert len(reports) > 40
    assert all(np.linalg.norm(r.pos - seen.state(r.time).pos) < 300 for r in reports)


def test_seed_reproduces():
    aircraft = ring_of_aircraft(5)
    a = _run(RadarSensor(aircraft, RadarConfig(seed=3)), 60.0)
    b = _run(RadarSensor(aircraft, RadarConfig(seed=3)), 60.0)
    assert [(r.time, *r.pos) for r in a] == [(r.time, *r.pos) for r in b]


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"pd": 0.0}, "radar.pd"),
        ({"range_min": 40000.0}, "radar.range_min"),
        ({"scan_period": -1}, "radar.scan_period"),
        ({"elevation_min_deg": 50.0}, "radar.elevation"),
    ],
)
def test_invalid_config_names_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        RadarConfig(**kwargs)
