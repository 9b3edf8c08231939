"""ADS-B model: the declared statistics (rate, accuracy by NACp/NACv, hard bounds), dropouts, reproducibility."""

import itertools

import numpy as np
import pytest
from unit.uas_sim.traffic.sensor_fixtures import ring_of_aircraft, straight_aircraft
from unit.uas_sim.traffic.sensor_fixtures import run_sensor as _run

from uas_sim.traffic.adsb_model import AdsbConfig, AdsbQuality, AdsbSensor
from uas_sim.traffic.track import Source


def _errors(reports, aircraft):
    by_icao = {a.icao: a for a in aircraft}
    pos = np.array([r.pos - by_icao[r.icao].state(r.time).pos for r in reports])
    vel = np.array([r.vel - by_icao[r.icao].state(r.time).vel for r in reports])
    return pos, vel


@pytest.mark.parametrize("nacp,nacv", [(9, 2), (10, 3), (7, 1)])
def test_errors_match_declared_sigma_and_stay_inside_bound(nacp, nacv):
    aircraft = ring_of_aircraft(10)
    q = AdsbQuality(nacp=nacp, nacv=nacv)
    sensor = AdsbSensor(aircraft, AdsbConfig(quality=q, outage_rate=0.0))
    reports = _run(sensor, 300.0)
    pos_err, vel_err = _errors(reports, aircraft)
    assert len(reports) > 4000
    np.testing.assert_allclose(pos_err.std(axis=0), q.pos_sigma, rtol=0.05)
    np.testing.assert_allclose(vel_err.std(axis=0), q.vel_sigma, rtol=0.05)
    np.testing.assert_allclose(pos_err.mean(axis=0), 0.0, atol=4 * q.pos_sigma.max() / np.sqrt(len(reports)))
    assert np.all(np.abs(pos_err) <= reports[0].pos_bound) and np.all(np.abs(vel_err) <= reports[0].vel_bound)
    # the 95 % horizontal radius is the NACp EPU
    r95 = np.quantile(np.hypot(pos_err[:, 0], pos_err[:, 1]), 0.95)
    assert r95 == pytest.approx({9: 30.0, 10: 10.0, 7: 185.2}[nacp], rel=0.06)


def test_update_rate_and_dropouts():
    aircraft = ring_of_aircraft(20)
    cfg = AdsbConfig(outage_rate=0.0, drop_probability=0.25)
    reports = _run(AdsbSensor(aircraft, cfg), 200.0)
    rate = len(reports) / (20 * 200.0)
    expected = (1 - cfg.drop_probability) / cfg.interval  # 1.5 Hz
    n = 20 * 200.0 / cfg.interval
    assert rate == pytest.approx(expected, abs=4 * np.sqrt(n * 0.25 * 0.75) / (20 * 200.0))
    assert 1.0 <= rate <= 2.0
    assert all(r.source is Source.ADSB and r.icao is not None and r.callsign for r in reports)


def test_outages_make_long_gaps():
    ac = [straight_aircraft(0xABCDEF, [0, 0, 500], [60, 0, 0], t1=3000.0)]
    cfg = AdsbConfig(outage_rate=1 / 60.0, outage_min=5.0, outage_max=8.0, drop_probability=0.0)
    times = np.array([r.time for r in _run(AdsbSensor(ac, cfg), 3000.0)])
    gaps = np.diff(times)
    long_gaps = gaps[gaps > 2.0]
    assert len(long_gaps) > 20  # ~50 expected in 3000 s
    assert long_gaps.min() >= cfg.outage_min  # an outage lasts at least outage_min
    # most gaps are one outage; back-to-back outages (a new onset right after one ends) are allowed
    assert cfg.outage_min <= np.median(long_gaps) <= cfg.outage_max + 2 * cfg.interval


def test_non_cooperative_aircraft_are_silent_and_seed_reproduces():
    aircraft = ring_of_aircraft(3) + ring_of_aircraft(3, radius=5000, cooperative=False)
    a = _run(AdsbSensor(aircraft, AdsbConfig(seed=5)), 60.0)
    b = _run(AdsbSensor(aircraft, AdsbConfig(seed=5)), 60.0)
    c = _run(AdsbSensor(aircraft, AdsbConfig(seed=6)), 60.0)
    assert {r.icao for r in a} == {a_.icao for a_ in aircraft[:3]}
    assert [(r.time, *r.pos) for r in a] == [(r.time, *r.pos) for r in b]
    assert [(r.time, *r.pos) for r in a] != [(r.time, *r.pos) for r in c]
    assert all(r0.time <= r1.time for r0, r1 in itertools.pairwise(a))


@pytest.mark.parametrize(
    "kwargs,field",
    [({"interval": 0}, "adsb.interval"), ({"jitter": 0.3}, "adsb.jitter"), ({"drop_probability": 1.0}, "adsb.drop")],
)
def test_invalid_config_names_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        AdsbConfig(**kwargs)


def test_invalid_quality_names_field():
    with pytest.raises(ValueError, match=r"adsb\.nacp"):
        AdsbQuality(nacp=12)
