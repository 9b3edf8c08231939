"""Reach input conversions against the fault-test burst (issue #9): huge values, negative sigmas and wrong frames are
refused (ValueError naming the field, as for NaN) — before this, a state in 'base_link' became a tube in the world."""

from __future__ import annotations

import pytest
from geometry_msgs.msg import Point, Vector3
from std_msgs.msg import Header

from uas_msgs.msg import AgentState, TrafficTrack, TrafficTracks
from uas_reach import conversions as conv


def _state(frame: str = "world", x: float = 1.0) -> AgentState:
    return AgentState(header=Header(frame_id=frame), agent_id=2, position=Point(x=x, y=2.0, z=3.0))


@pytest.mark.parametrize(("msg", "field"), [(_state("base_link"), "agent_state.header.frame_id"),
                                            (_state(x=1e12), "agent_state.position")])
def test_bad_agent_states_are_refused_naming_the_field(msg, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        conv.agent_snapshot(msg, 3.0)


@pytest.mark.parametrize(("track", "field"), [
    (TrafficTrack(position=Point(x=2e6)), "track.position"),
    (TrafficTrack(position_sigma=Vector3(x=-5.0)), "track.position_sigma"),
    (TrafficTrack(velocity_sigma=Vector3(z=float("nan"))), "track.velocity_sigma"),
])
def test_bad_tracks_are_refused_naming_the_field(track, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        conv.aircraft_track(track, 3.0)


def test_good_inputs_pass_and_frames_world_or_unspecified():
    for frame in ("world", ""):
        assert conv.agent_snapshot(_state(frame), 3.0).agent_id == 2
        conv.check_frame(Header(frame_id=frame), "traffic_tracks")
    with pytest.raises(ValueError, match=r"traffic_tracks\.header\.frame_id"):
        conv.check_frame(Header(frame_id="map"), "traffic_tracks")
    with pytest.raises(ValueError, match="duplicate track id"):
        conv.check_tracks(TrafficTracks(tracks=[TrafficTrack(track_id=5), TrafficTrack(track_id=5)]))
    conv.check_tracks(TrafficTracks(tracks=[TrafficTrack(track_id=5), TrafficTrack(track_id=6)]))
    t = conv.aircraft_track(TrafficTrack(position=Point(x=9e5), position_sigma=Vector3(x=1.0, y=1.0, z=1.0)), 3.0)
    assert t.position_bound.tolist() == [3.0, 3.0, 3.0]
