"""The live Foxglove view (foxglove_live.py) as a Foxglove client sees it: the server advertises each channel with
its ros2msg definition and CDR encoding, streams the very bytes it is given with their log time, broadcasts the
(sim) time, and listens on loopback only."""

from __future__ import annotations

from pathlib import Path

import pytest
from foxglove_client import FoxgloveClient

from uas_sim.foxglove_live import FoxgloveLive
from uas_sim.recording import message_definition

STATE = "uas_msgs/msg/AgentState"


@pytest.fixture
def live():
    server = FoxgloveLive(port=0)
    yield server
    server.close()


def listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as /proc/net/tcp writes them) of TCP sockets listening on `port`."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except FileNotFoundError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:   # 0A = LISTEN
                found.add(addr)
    return found


def test_a_client_sees_the_channel_schema_and_the_cdr_bytes(live):
    live.add_channel("/uav0/state", STATE, message_definition(STATE).text)
    with FoxgloveClient(live.url) as client:
        client.wait(lambda: "/uav0/state" in client.channels, what="advertise")
        assert "time" in client.server_info["capabilities"]
        ch = client.channels["/uav0/state"]
        assert (ch["encoding"], ch["schemaName"], ch["schemaEncoding"]) == ("cdr", STATE, "ros2msg")
        assert ch["schema"] == message_definition(STATE).text and "MSG: geometry_msgs/Point" in ch["schema"]
        client.subscribe("/uav0/state", 3)
        payload = b"\x00\x01\x00\x00" + bytes(range(40))
        client.wait(lambda: (live.write("/uav0/state", payload, 1_234_000_000_000) or
                             client.frames_of("/uav0/state")), what="a message frame")
        frame = client.frames_of("/uav0/state")[0]
        assert (frame.payload, frame.log_time_ns) == (payload, 1_234_000_000_000)
        live.broadcast_time(1_250_000_000_000)
        client.wait(lambda: 1_250_000_000_000 in client.times, what="a time frame")
        # topics appearing later are advertised to connected clients
        live.add_channel("/uav1/state", STATE, message_definition(STATE).text)
        client.wait(lambda: "/uav1/state" in client.channels, what="the second advertise")


def test_it_listens_on_loopback_only(live):
    assert listening_addresses(live.port) == {"0100007F"}   # 127.0.0.1, nothing on other interfaces


def test_a_port_out_of_range_is_rejected_by_name():
    with pytest.raises(ValueError, match="foxglove_port"):
        FoxgloveLive(port=70000)
