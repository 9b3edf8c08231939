"""MAVLink ADSB_VEHICLE in/out against a pymavlink peer on loopback: units, validity flags, garbage, round trip."""

import socket
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from uas_sim.geodesy import LocalTangentPlane
from uas_sim.traffic.mavlink_adsb import (
    FLAG_ALTITUDE,
    FLAG_CALLSIGN,
    FLAG_COORDS,
    FLAG_HEADING,
    FLAG_VELOCITY,
    FLAG_VERTICAL_VELOCITY,
    AdsbVehicleDecoder,
    AgentBroadcast,
    MavlinkAdsbListener,
    MavlinkAdsbPublisher,
    MavlinkInConfig,
    MavlinkOutConfig,
    adsb_vehicle_for_agent,
)
from uas_sim.traffic.observation import UNKNOWN_VERTICAL_RATE
from uas_sim.traffic.track import EmitterCategory, Source

LTP = LocalTangentPlane(47.45, 8.56, 430.0)
ALL = FLAG_COORDS | FLAG_ALTITUDE | FLAG_HEADING | FLAG_VELOCITY | FLAG_CALLSIGN | FLAG_VERTICAL_VELOCITY


def _msg(flags=ALL, lat=47.46, lon=8.57, alt_m=1000.0, heading_cdeg=9000, hor_cms=5000, ver_cms=-250, tslc=0):
    return mavlink.MAVLink_adsb_vehicle_message(
        0x4B1805,
        round(lat * 1e7),
        round(lon * 1e7),
        0,
        round(alt_m * 1e3),
        heading_cdeg,
        hor_cms,
        ver_cms,
        b"SWR12A",
        mavlink.ADSB_EMITTER_TYPE_LARGE,
        tslc,
        flags,
        1200,
    )


@pytest.fixture
def listener():
    lst = MavlinkAdsbListener(LTP, MavlinkInConfig(port=0))
    yield lst
    lst.close()


@pytest.fixture
def peer(listener):
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{listener.address[1]}", source_system=42)
    yield conn
    conn.close()


def _poll_until(listener, n, timeout=3.0):
    out, end = [], time.monotonic() + timeout
    while len(out) < n and time.monotonic() < end:
        out += listener.poll(100.0)
        time.sleep(0.01)
    return out


def test_listener_is_bound_to_loopback(listener):
    assert listener.address[0] == "127.0.0.1"


def test_adsb_vehicle_units_to_enu_track(listener, peer):
    """The mavutil peer speaks MAVLink 1 (its default dialect); the listener's v2 parser reads both."""
    m = _msg()
    peer.mav.adsb_vehicle_send(
        m.ICAO_address,
        m.lat,
        m.lon,
        m.altitude_type,
        m.altitude,
        m.heading,
        m.hor_velocity,
        m.ver_velocity,
        b"SWR12A",
        m.emitter_type,
        m.tslc,
        m.flags,
        m.squawk,
    )
    (rep,) = _poll_until(listener, 1)
    np.testing.assert_allclose(rep.pos, LTP.to_enu(47.46, 8.57, 1000.0), atol=0.02)  # degE7 ~ 1 cm
    np.testing.assert_allclose(rep.vel, [50.0, 0.0, -2.5], atol=0.01)  # heading 90 deg, 50 m/s, 2.5 m/s down
    assert rep.source is Source.MAVLINK and rep.icao == 0x4B1805 and rep.callsign == "SWR12A"
    assert rep.category is EmitterCategory.LARGE and rep.time == 100.0


@pytest.mark.parametrize(
    "flags,expect",
    [
        (ALL & ~FLAG_COORDS, "invalid_coords"),
        (ALL & ~FLAG_ALTITUDE, "alt"),
        (ALL & ~FLAG_HEADING, "no_velocity"),
        (ALL & ~FLAG_VELOCITY, "no_velocity"),
        (ALL & ~FLAG_VERTICAL_VELOCITY, "no_vertical_rate"),
        (ALL & ~FLAG_CALLSIGN, "no_callsign"),
    ],
)
def test_validity_flags_are_honoured(listener, flags, expect):
    reports = listener.decoder.decode_datagram(_msg(flags=flags).pack(mavlink.MAVLink(None)), 5.0)
    if expect in ("invalid_coords", "alt"):
        assert reports == [] and listener.counters[expect] == 1
        return
    (rep,) = reports
    if expect == "no_velocity":
        assert rep.vel is None
    elif expect == "no_vertical_rate":
        assert abs(rep.vel[2]) < 0.01 and rep.vel_bound[2] == UNKNOWN_VERTICAL_RATE  # 0 up to the frame tilt
    else:
        assert rep.callsign == ""


def test_stale_reports_are_rejected_and_tslc_ages_the_report(listener):
    mav = mavlink.MAVLink(None)
    assert listener.decoder.decode_datagram(_msg(tslc=30).pack(mav), 50.0) == [] and listener.counters["stale"] == 1
    (rep,) = listener.decoder.decode_datagram(_msg(tslc=2).pack(mav), 50.0)
    assert rep.time == 48.0


def test_garbage_and_truncated_packets_on_the_port(listener, peer):
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    target = listener.address
    good = _msg().pack(mavlink.MAVLink(None, 7, 1))
    raw.sendto(b"\x00\xff garbage \xfd\xfd\xfe", target)
    raw.sendto(good[:25], target)  # truncated
    raw.sendto(good[:-3] + b"\x00\x00\x00", target)  # bad CRC
    raw.sendto(b"\xfd" * 300, target)
    raw.sendto(good + b"trailing junk", target)
    peer.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    raw.sendto(good, target)
    raw.close()
    reports = _poll_until(listener, 2)
    time.sleep(0.05)
    reports += listener.poll(100.0)
    assert len(reports) == 2  # the two intact packets, nothing else
    assert listener.counters["bad_data"] >= 4 and listener.counters["other_messages"] == 1


def test_publish_agents_to_a_pymavlink_ground_station():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
    pub = MavlinkAdsbPublisher(LTP, MavlinkOutConfig(port=port))
    try:
        agent = AgentBroadcast(3, (1200.0, -800.0, 60.0), (3.0, 4.0, 0.5))
        pub.send([agent], now=0.0)
        msg = gcs.recv_match(type="ADSB_VEHICLE", blocking=True, timeout=3.0)
        assert msg is not None
        assert msg.emitter_type == mavlink.ADSB_EMITTER_TYPE_UAV and msg.ICAO_address == 0xF00003
        assert msg.callsign == "UAV3" and msg.flags & FLAG_COORDS and msg.altitude_type == 1
        lat, lon, alt = LTP.to_geodetic(agent.pos)
        assert msg.lat == round(float(lat) * 1e7) and msg.lon == round(float(lon) * 1e7)
        assert msg.altitude == round(float(alt) * 1e3)
        assert msg.hor_velocity == 500 and msg.ver_velocity == 50
        assert abs(msg.heading - 3687) <= 2  # atan2(3, 4) = 36.87 deg (+ convergence ~0.01 deg)
    finally:
        pub.close()
        gcs.close()


def test_round_trip_out_then_in(listener):
    pub = MavlinkAdsbPublisher(LTP, MavlinkOutConfig(port=listener.address[1]))
    agents = [AgentBroadcast(i, (500.0 * i, -300.0 * i, 50.0 + i), (10.0, -5.0 * i, 1.0)) for i in range(1, 4)]
    pub.send(agents, now=0.0)
    pub.close()
    reports = sorted(_poll_until(listener, 3), key=lambda r: r.icao)
    assert [r.icao - 0xF00000 for r in reports] == [1, 2, 3]
    for agent, rep in zip(agents, reports, strict=True):
        np.testing.assert_allclose(rep.pos, agent.pos, atol=0.02)
        np.testing.assert_allclose(rep.vel, agent.vel, atol=0.02)
        assert rep.category is EmitterCategory.UAV
    assert listener.counters["other_messages"] == 1  # the heartbeat


def test_extreme_agent_values_are_clamped_to_the_wire_ranges():
    msg = adsb_vehicle_for_agent(AgentBroadcast(1, (0, 0, 0), (900.0, 0.0, -500.0)), LTP, MavlinkOutConfig())
    assert msg.hor_velocity == 65535 and msg.ver_velocity == -32768
    msg.pack(mavlink.MAVLink(None))


def test_invalid_config_names_field():
    with pytest.raises(ValueError, match=r"mavlink_in\.port"):
        MavlinkInConfig(port=70000)
    with pytest.raises(ValueError, match=r"mavlink_out\.icao_base"):
        MavlinkOutConfig(icao_base=2**24 - 1)


@pytest.mark.fuzz
@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_fuzz_random_datagrams(data):
    for rep in AdsbVehicleDecoder(LTP, MavlinkInConfig()).decode_datagram(data, 0.0):
        assert np.all(np.isfinite(rep.pos))


@pytest.mark.fuzz
@settings(max_examples=300, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(-(2**31), 2**31 - 1),
    st.integers(-(2**31), 2**31 - 1),
    st.integers(-(2**31), 2**31 - 1),
    st.integers(0, 65535),
    st.integers(0, 65535),
    st.integers(-(2**15), 2**15 - 1),
    st.integers(0, 255),
    st.integers(0, 255),
    st.integers(0, 65535),
    st.binary(max_size=9),
)
def test_fuzz_field_values(icao, lat, lon, alt, heading, hor, ver, emitter, tslc, flags, callsign):
    msg = mavlink.MAVLink_adsb_vehicle_message(
        icao, lat, lon, 0, alt, heading, hor, ver, callsign, emitter, tslc, flags, 0
    )
    for rep in AdsbVehicleDecoder(LTP, MavlinkInConfig()).decode_datagram(msg.pack(mavlink.MAVLink(None)), 0.0):
        assert np.all(np.isfinite(rep.pos)) and 0 <= rep.icao < 2**24
