"""MCAP recording core: definitions, round trip, truncation, playback timing.

The oracle for the schema is an independent decoder: mcap-ros2-support parses our concatenated ros2msg definition
and decodes the CDR bytes rclpy produced; every field must come out equal. (rclpy.serialization needs no ROS
context or graph, so these stay unit tests.)
"""

from __future__ import annotations

import math
import re

import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from ros_harness import populated
from uas_msgs.msg import AgentState, CorridorMap, ReachTube, TrafficTracks
from uas_sim.recorder_node import decode
from uas_sim.recording import (
    SEPARATOR,
    McapRecorder,
    OfferedQos,
    Playback,
    RecordedMessage,
    RecorderConfig,
    ReplayConfig,
    channels,
    field_types,
    is_complete,
    message_definition,
    parse_qos_metadata,
    qos_metadata,
    read_messages,
    topic_list,
)

TYPES = [AgentState, TrafficTracks, CorridorMap, ReachTube, DiagnosticArray]


def _type_name(cls: type) -> str:
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def _plain(v):
    """Message or decoded object -> comparable plain data (field order of the generated class)."""
    if hasattr(v, "get_fields_and_field_types"):
        return {k: _plain(getattr(v, k)) for k in v.get_fields_and_field_types()}
    if isinstance(v, (list, tuple)) or type(v).__name__ in ("array", "ndarray"):
        return [_plain(x) for x in v]
    return v[0] if isinstance(v, bytes) and len(v) == 1 else v   # `byte` fields: b'\x01' here, 1 in mcap-ros2


def _plain_dynamic(v, template):
    """mcap-ros2 decoded object, walked with the generated message as the template of field names."""
    if hasattr(template, "get_fields_and_field_types"):
        return {k: _plain_dynamic(getattr(v, k), getattr(template, k)) for k in template.get_fields_and_field_types()}
    if isinstance(template, (list, tuple)) or type(template).__name__ in ("array", "ndarray"):
        return [_plain_dynamic(x, t) for x, t in zip(v, template, strict=True)]
    return v


def _close(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float):
        return math.isclose(a, b, rel_tol=1e-6) or (math.isnan(a) and math.isnan(b))
    return a == b


def test_field_types_parses_constants_arrays_bounded_strings_and_bare_names():
    text = """# comment
uint8 MODE_IDLE=0   # a constant
string<=8 name
float64[3] v
geometry_msgs/Point[] points
Point32[<=4] local  # same package
builtin_interfaces/Time stamp
geometry_msgs/Point again
"""
    assert field_types(text, "geometry_msgs") == [
        ("geometry_msgs", "Point"), ("geometry_msgs", "Point32"), ("builtin_interfaces", "Time")]


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.__name__)
def test_definition_lists_each_nested_type_once(cls):
    d = message_definition(_type_name(cls))
    assert d.missing == ()
    headers = [ln for ln in d.text.splitlines() if ln.startswith("MSG: ")]
    assert len(headers) == len(set(headers)) >= 1
    assert d.text.count(SEPARATOR) == len(headers)
    assert "MSG: builtin_interfaces/Time" in headers


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.__name__)
def test_independent_decoder_reads_our_schema_and_rclpy_cdr(tmp_path, cls):
    msg = populated(cls, seed=3)
    for status in getattr(msg, "status", ()):  # populated() puts ints into `byte` fields, which rclpy mis-encodes
        status.level = DiagnosticStatus.WARN
    path = tmp_path / "one.mcap"
    with McapRecorder(path) as rec:
        rec.add_channel("/x", _type_name(cls), [OfferedQos()])
        rec.write("/x", serialize_message(msg), 123)
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        (schema, channel, _, dyn), = list(reader.iter_decoded_messages())
    assert (schema.encoding, channel.message_encoding, schema.name) == ("ros2msg", "cdr", _type_name(cls))
    assert _close(_plain(msg), _plain_dynamic(dyn, msg))


def test_round_trip_order_bytes_and_types(tmp_path):
    path = tmp_path / "run.mcap"
    sent = []
    with McapRecorder(path, chunk_size=4096) as rec:
        rec.add_channel("/uav0/state", "uas_msgs/msg/AgentState", [OfferedQos(deadline_ns=10**9)])
        rec.add_channel("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
        for k in range(200):
            if k % 3:
                m = AgentState(agent_id=k, mode=k % 7)
                m.position.x = float(k)
                topic = "/uav0/state"
            else:
                m = DiagnosticArray(status=[DiagnosticStatus(
                    name="reach", values=[KeyValue(key="compute_ms", value=str(k))])])
                topic = "/diagnostics"
            rec.write(topic, serialize_message(m), 10**9 + k * 10**7)
            sent.append((topic, m))
    assert is_complete(path)
    got = list(read_messages(path))
    assert [r.topic for r in got] == [t for t, _ in sent]
    assert [r.log_time_ns for r in got] == sorted(r.log_time_ns for r in got)
    assert all(decode(r) == m for r, (_, m) in zip(got, sent, strict=True))
    assert [r.topic for r in read_messages(path, ["/diagnostics"])] == ["/diagnostics"] * 67
    ch = channels(path)
    assert ch["/uav0/state"].type_name == "uas_msgs/msg/AgentState"
    assert ch["/uav0/state"].offers[0].deadline_ns == 10**9


def test_unclosed_and_truncated_files_yield_a_prefix_of_what_was_written(tmp_path):
    """A SIGKILLed recorder leaves no summary; every flushed chunk must still be readable, in order."""
    path = tmp_path / "killed.mcap"
    rec = McapRecorder(path, chunk_size=1 << 20)
    rec.add_channel("/clock", "rosgraph_msgs/msg/Clock")
    for k in range(100):
        rec.write("/clock", serialize_message(Clock(clock=Time(sec=k))), k * 10**9)
        if k % 10 == 9:
            rec.flush()
    rec._file.flush()  # the process dies here: no finish(), no summary
    assert not is_complete(path)
    assert [decode(r).clock.sec for r in read_messages(path)] == list(range(100))
    data = path.read_bytes()
    lengths = []
    for cut in (len(data) // 3, 2 * len(data) // 3, len(data) - 7):
        (tmp_path / "cut.mcap").write_bytes(data[:cut])
        secs = [decode(r).clock.sec for r in read_messages(tmp_path / "cut.mcap")]
        assert secs == list(range(len(secs)))   # a prefix, nothing invented
        lengths.append(len(secs))
    assert 0 < lengths[0] < lengths[1] <= lengths[2] <= 100


def test_missing_definitions_fall_back_to_what_exists(tmp_path):
    share = tmp_path / "share" / "demo_msgs" / "msg"
    share.mkdir(parents=True)
    (share / "Thing.msg").write_text("uint8 A=1\nmissing_msgs/Gone g\nPart p\n")
    (share / "Part.msg").write_text("float64 x\n")
    d = message_definition("demo_msgs/msg/Thing", [tmp_path])
    assert d.missing == ("missing_msgs/msg/Gone",)
    assert d.text.startswith("uint8 A=1\n") and f"{SEPARATOR}\nMSG: demo_msgs/Part\nfloat64 x\n" in d.text
    assert message_definition("nothing/msg/Here", [tmp_path]).missing == ("nothing/msg/Here",)


def test_qos_metadata_round_trip():
    offers = [OfferedQos("best_effort", "transient_local", depth=3, deadline_ns=1_500_000_000),
              OfferedQos(liveliness_lease_ns=7)]
    assert parse_qos_metadata(qos_metadata(offers)) == offers
    assert parse_qos_metadata("{not: [a list") == []


def _recs(times_s):
    return [RecordedMessage("/t", "std_msgs/msg/Empty", round(t * 1e9), 0, b"") for t in times_s]


def test_playback_keeps_relative_timing_scaled_by_rate():
    pb = Playback(_recs([10.0, 10.5, 12.0]), rate=2.0)
    assert [len(pb.due(t)) for t in (0.0, 0.2, 0.25, 0.9, 1.0)] == [1, 0, 1, 0, 1]
    assert pb.finished and pb.due(100.0) == []


def test_playback_loop_restarts_after_one_period():
    pb = Playback(_recs([0.0, 1.0, 2.0]), loop=True)
    assert len(pb.due(2.0)) == 3 and not pb.finished
    assert pb.due(2.9) == [] and len(pb.due(3.0)) == 1 and pb.loops == 1   # period = 2 s + mean gap 1 s
    assert len(pb.due(9.0)) == 6 and pb.loops == 3   # 4, 5 | 6, 7, 8 | 9


@pytest.mark.parametrize("kwargs, field", [
    ({"output": ""}, "recorder.output"), ({"poll_period": 0.0}, "recorder.poll_period"),
    ({"flush_period": -1.0}, "recorder.flush_period"), ({"chunk_size": 10}, "recorder.chunk_size"),
    ({"topics": ("rel",)}, "recorder.topics"), ({"foxglove_port": 70000}, "recorder.foxglove_port"),
    ({"foxglove_port": -2}, "recorder.foxglove_port"), ({"foxglove_host": ""}, "recorder.foxglove_host")])
def test_recorder_config_errors_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=re.escape(field)):
        RecorderConfig(**kwargs)


def test_replay_config_errors_name_the_field(tmp_path):
    with pytest.raises(ValueError, match=r"replay\.input"):
        ReplayConfig(input=str(tmp_path / "none.mcap"))
    (tmp_path / "f.mcap").write_bytes(b"")
    with pytest.raises(ValueError, match=r"replay\.rate"):
        ReplayConfig(input=str(tmp_path / "f.mcap"), rate=0.0)
    with pytest.raises(ValueError, match=r"replay\.wait_for"):
        ReplayConfig(input=str(tmp_path / "f.mcap"), topics=("/a",), wait_for=("/b",))


def test_topic_list():
    assert topic_list(" /a, /b  /c ") == ("/a", "/b", "/c") and topic_list("") == ()
