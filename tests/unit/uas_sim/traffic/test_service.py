"""Traffic service: scripted, replay and MAVLink sources combined into one track picture."""

import socket
import time

import numpy as np
import pytest
import yaml
from pymavlink import mavutil

from uas_sim.traffic.config import DEFAULT_PARAMETERS, config_from_parameters
from uas_sim.traffic.service import TRUTH_ID_BASE, TrafficService
from uas_sim.traffic.track import Source

ORIGIN = [47.4647, 8.5492, 432.0]
FLIGHTS = {
    "runways": [{"name": "28", "threshold": [1500, 0, 432], "course_deg": 280.0, "length": 2500.0}],
    "flights": [
        {"kind": "approach", "runway": "28", "category": "large", "icao": 0x4B1801, "callsign": "SWR1"},
        {"kind": "crossing", "category": "light", "cooperative": False, "start": [-6000, 4000, 900], "course_deg": 90},
    ],
}


def test_sources_combine_into_one_picture(tmp_path):
    csv = tmp_path / "rec.csv"
    csv.write_text(
        "time,icao24,lat,lon,velocity,heading,vertrate,baroaltitude\n"
        + "".join(f"{100 + k},3c6444,{47.48 + 0.0003 * k},8.53,60,0,0,1500\n" for k in range(120))
    )
    params = {
        **DEFAULT_PARAMETERS,
        "origin": ORIGIN,
        "flights_yaml": yaml.safe_dump(FLIGHTS),
        "replay_yaml": yaml.safe_dump([{"file": str(csv), "time_offset": 2.0}]),
        "mavlink_urls": ["udpin:127.0.0.1:0"],
        "radar_yaml": "{site: [0, 0, 440]}",
    }
    service = TrafficService(config_from_parameters(params))
    (listener,) = [s for name, s in service.sources.items() if name.startswith("mavlink")]
    peer = mavutil.mavlink_connection(f"udpout:127.0.0.1:{listener.address[1]}")
    try:
        tracks = []
        for k in range(1, 80):
            now = 0.5 * k
            peer.mav.adsb_vehicle_send(
                0x4B18FF, 474700000 + 1000 * k, 85500000, 0, 1200000, 9000, 3000, 0, b"MAV1", 1, 0, 0x1FF, 0
            )
            time.sleep(0.002)
            tracks = service.tick(now)
        by_icao = {t.icao: t for t in tracks}
        assert by_icao[0x4B1801].source is Source.FUSED  # scripted ADS-B + radar
        assert by_icao[0x3C6444].source is Source.ADSB  # replay: the radar model only sees scripted aircraft
        assert by_icao[0x4B18FF].source is Source.MAVLINK and by_icao[0x4B18FF].callsign == "MAV1"
        radar_only = [t for t in tracks if t.icao is None]
        assert len(radar_only) == 1 and radar_only[0].source is Source.RADAR
        diag = service.diagnostics()
        assert diag["scripted_radar"]["plots"] > 0 and diag["mavlink_127.0.0.1:0"]["adsb_vehicle"] > 0
    finally:
        peer.close()
        service.close()


def test_clock_going_backwards_is_counted_and_keeps_the_picture():
    service = TrafficService(
        config_from_parameters({**DEFAULT_PARAMETERS, "flights_yaml": yaml.safe_dump(FLIGHTS), "origin": ORIGIN})
    )
    for k in range(1, 30):
        service.tick(0.5 * k)
    before = service.tick(15.0)
    after = service.tick(10.0)
    assert service.counters["clock_backwards"] == 1 and [t.track_id for t in after] == [t.track_id for t in before]


def test_declared_bounds_contain_the_truth_for_manoeuvring_airport_traffic():
    """Oracle: the scripted truth. Departures, approaches (flare, roll), a circuit and a helicopter, seen by ADS-B
    and radar: every published track's error stays inside its position / velocity bounds."""
    flights = {
        "runways": [{"name": "28", "threshold": [1500, 0, 0], "course_deg": 280.0, "length": 2500.0}],
        "flights": [
            {"kind": "departure", "runway": "28", "category": "large", "icao": 0xA1, "callsign": "D1"},
            {"kind": "approach", "runway": "28", "category": "small", "icao": 0xA2, "final_distance": 6000.0},
            {
                "kind": "pattern",
                "runway": "28",
                "category": "light",
                "icao": 0xA3,
                "final_distance": 1500.0,
                "aim_distance": 150.0,
                "start_time": 10.0,
            },
            {
                "kind": "helicopter",
                "category": "rotorcraft",
                "cooperative": False,
                "start": [-2000, -2000, 0],
                "waypoints": [[2000, -1000], [3000, 2000]],
                "height": 100.0,
            },
        ],
    }
    service = TrafficService(
        config_from_parameters(
            {
                **DEFAULT_PARAMETERS,
                "origin": ORIGIN,
                "seed": 4,
                "flights_yaml": yaml.safe_dump(flights),
                "radar_yaml": "{site: [0, 0, 15]}",
            }
        )
    )
    by_icao = {a.icao: a for a in service.aircraft if a.cooperative}
    heli = next(a for a in service.aircraft if not a.cooperative)
    checked = 0
    for k in range(1, 2 * 400):
        now = 0.5 * k
        for tr in service.tick(now):
            truth = (by_icao[tr.icao] if tr.icao is not None else heli).state(now)
            if truth is None:  # the aircraft left the scenario; its track is coasting out
                continue
            assert np.all(np.abs(tr.pos - truth.pos) <= tr.pos_bound), (tr, truth)
            assert np.all(np.abs(tr.vel - truth.vel) <= tr.vel_bound), (tr, truth)
            checked += 1
    assert checked > 1500


def test_unreadable_replay_file_and_busy_port_are_configuration_errors(tmp_path):
    with pytest.raises(ValueError, match=r"replay_yaml\[0\]\.file"):
        TrafficService(config_from_parameters({**DEFAULT_PARAMETERS, "replay_yaml": f"[{{file: {tmp_path}/none}}]"}))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        url = f"udpin:127.0.0.1:{busy.getsockname()[1]}"
        with pytest.raises(ValueError, match=r"mavlink_urls\[0\]"):
            TrafficService(config_from_parameters({**DEFAULT_PARAMETERS, "mavlink_urls": [url]}))


def test_truth_sensor_publishes_the_scripted_aircraft_exactly():
    params = {**DEFAULT_PARAMETERS, "origin": ORIGIN, "flights_yaml": yaml.safe_dump(FLIGHTS), "sensors": ["truth"]}
    service = TrafficService(config_from_parameters(params))
    tracks = service.tick(30.0)
    assert service.sources == {} and [t.track_id for t in tracks] == [TRUTH_ID_BASE, TRUTH_ID_BASE + 1]
    for tr, ac in zip(tracks, service.aircraft, strict=True):
        np.testing.assert_array_equal(tr.pos, ac.state(30.0).pos)
        assert tr.source is Source.SIM and tr.cooperative == ac.cooperative and not tr.pos_bound.any()
    assert tracks[0].icao == 0x4B1801 and tracks[1].icao is None
