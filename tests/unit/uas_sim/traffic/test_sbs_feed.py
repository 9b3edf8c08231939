"""Live SBS-1 feed: a BaseStation server on loopback, lines split across sends, garbage, disconnect, reconnect."""

import socket
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uas_sim.geodesy import LocalTangentPlane
from uas_sim.traffic.sbs_feed import SbsFeedConfig, SbsFeedSource

LTP = LocalTangentPlane(51.47, -0.4543, 25.0)
LINES = [
    b"MSG,1,1,1,4CA2D6,1,2024/05/01,12:00:00.000,2024/05/01,12:00:00.000,RYR42X  ,,,,,,,,,,,0\r\n",
    b"MSG,4,1,1,4CA2D6,1,2024/05/01,12:00:00.500,2024/05/01,12:00:00.500,,,200,90.0,,,0,,,,,0\r\n",
    b"MSG,3,1,1,4CA2D6,1,2024/05/01,12:00:01.000,2024/05/01,12:00:01.000,,3000,,,51.48,-0.4543,,,0,0,0,0\r\n",
]


@pytest.fixture
def server():
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    srv.settimeout(3.0)
    yield srv
    srv.close()


def _step_until(feed, t, predicate, timeout=3.0):
    out, end = [], time.monotonic() + timeout
    while time.monotonic() < end:
        out += feed.step(t, t + 0.5)
        t += 0.5
        if predicate(out):
            break
        time.sleep(0.01)
    return out, t


def test_feed_lines_become_reports_and_garbage_is_counted(server):
    feed = SbsFeedSource(LTP, SbsFeedConfig(port=server.getsockname()[1], retry=0.1))
    feed.step(0.0, 0.5)  # connect
    conn, _ = server.accept()
    try:
        data = b"".join(LINES)
        conn.sendall(b"garbage\r\n" + data[:50])
        _step_until(feed, 0.5, lambda out: feed.counters["lines"] >= 1, timeout=1.0)
        conn.sendall(data[50:] + b"MSG,3,1,1,4CA2D6,1,bad,bad,,,,3000,,,1,1,,,,,,\r\n" + b"x" * 5000 + b"\n")
        reports, _ = _step_until(feed, 1.0, lambda out: len(out) >= 1)
    finally:
        conn.close()
    (rep,) = reports
    assert rep.callsign == "RYR42X" and rep.icao == 0x4CA2D6 and rep.time >= 1.0
    np.testing.assert_allclose(rep.pos, LTP.to_enu(51.48, -0.4543, 3000 * 0.3048), atol=1e-6)
    np.testing.assert_allclose(rep.vel, [200 * 1852 / 3600, 0.0, 0.0], atol=0.05)
    assert feed.counters["sbs"] == 1 and feed.counters["time"] == 1 and feed.counters["line_too_long"] == 1
    feed.close()


def test_refused_connection_is_retried_and_a_dropped_feed_reconnects(server):
    port = server.getsockname()[1]
    server.close()  # nobody listens: refused
    feed = SbsFeedSource(LTP, SbsFeedConfig(port=port, retry=1.0))
    t = 0.0
    for _ in range(6):
        assert feed.step(t, t + 0.5) == []
        t += 0.5
        time.sleep(0.01)
    assert feed.counters["connect_failed"] >= 2 and feed.counters["connect_attempts"] <= 3
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.bind(("127.0.0.1", port))
    srv.listen(1)
    srv.settimeout(3.0)
    try:
        _step_until(feed, t, lambda out: feed._sock is not None, timeout=2.0)
        conn, _ = srv.accept()
        conn.sendall(b"".join(LINES))
        reports, t = _step_until(feed, t + 1.0, lambda out: len(out) >= 1)
        assert len(reports) == 1
        conn.close()
        _step_until(feed, t, lambda out: feed.counters["disconnected"] >= 1)
        assert feed.counters["disconnected"] == 1
    finally:
        srv.close()
        feed.close()


def test_invalid_config_names_field():
    with pytest.raises(ValueError, match=r"sbs_feed\.port"):
        SbsFeedConfig(port=0)


@pytest.mark.fuzz
@settings(max_examples=150, deadline=None)
@given(st.lists(st.one_of(st.binary(max_size=300), st.sampled_from(LINES), st.just(b"\n")), max_size=8))
def test_fuzz_stream_bytes_never_raise(chunks):
    feed = SbsFeedSource(LTP, SbsFeedConfig())
    a, b = socket.socketpair()
    a.setblocking(False)
    feed._sock, feed._connected = a, True  # a connected stream without a server
    try:
        for chunk in chunks:
            b.sendall(chunk)
            for rep in feed.step(0.0, 1.0):
                assert np.all(np.isfinite(rep.pos))
    finally:
        b.close()
        feed.close()
