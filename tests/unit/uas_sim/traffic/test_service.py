"""Traffic service: scripted, replay and MAVLink sources combined into one track picture."""

import time

import yaml
from pymavlink import mavutil

from uas_sim.traffic.config import DEFAULT_PARAMETERS, config_from_parameters
from uas_sim.traffic.service import TrafficService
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
