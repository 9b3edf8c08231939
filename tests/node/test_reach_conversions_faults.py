"""Reach input conversions against the fault-test burst (issue #9): huge values, negative sigmas and wrong frames are
refused (ValueError naming the field, as for NaN) — before this, a state in 'base_link' became a tube in the world.
And the time a track's position refers to: the picture's, not the last sensor report's."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Point, Vector3
from std_msgs.msg import Header

from uas_msgs.msg import AgentState, TrafficTrack, TrafficTracks
from uas_reach import conversions as conv
from uas_reach.aircraft import aircraft_tube, load_aircraft_model
from uas_sim.traffic import conversions as traffic_conv
from uas_sim.traffic.adsb_model import AdsbQuality
from uas_sim.traffic.track import EmitterCategory, Source
from uas_sim.traffic.tracker import TrackManager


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
        conv.aircraft_track(track, 3.0, 0.0)


def test_good_inputs_pass_and_frames_world_or_unspecified():
    for frame in ("world", ""):
        assert conv.agent_snapshot(_state(frame), 3.0).agent_id == 2
        conv.check_frame(Header(frame_id=frame), "traffic_tracks")
    with pytest.raises(ValueError, match=r"traffic_tracks\.header\.frame_id"):
        conv.check_frame(Header(frame_id="map"), "traffic_tracks")
    with pytest.raises(ValueError, match="duplicate track id"):
        conv.check_tracks(TrafficTracks(header=Header(stamp=conv.to_time(3.0)),
                                        tracks=[TrafficTrack(track_id=5), TrafficTrack(track_id=5)]))
    stamped = Header(stamp=conv.to_time(3.0))
    conv.check_tracks(TrafficTracks(header=stamped, tracks=[TrafficTrack(track_id=5), TrafficTrack(track_id=6)]))
    conv.check_tracks(TrafficTracks())   # an empty picture needs no stamp
    with pytest.raises(ValueError, match=r"traffic_tracks\.header\.stamp: unset"):
        conv.check_tracks(TrafficTracks(tracks=[TrafficTrack(track_id=5)]))
    t = conv.aircraft_track(TrafficTrack(position=Point(x=9e5), position_sigma=Vector3(x=1.0, y=1.0, z=1.0)), 3.0, 0.0)
    assert t.position_bound.tolist() == [3.0, 3.0, 3.0]


def test_a_coasted_track_tube_starts_at_the_picture_time_and_holds_the_aircraft():
    """The traffic node coasts every track to the picture's stamp; its last report is older (ADS-B dropouts, a 4 s
    radar scan). Taking last_update as the time of the position propagated it twice: here, 3 s after the last
    report of a 60 m/s aircraft, the tube was centred 180 m ahead (it held the aircraft only because the coasted
    bounds had grown wider still; in campaign run 54 a departure's tube missed it by up to 4.8 m)."""
    quality, tm, vel = AdsbQuality(), TrackManager(), np.array([60.0, 0.0, 0.0])
    for k in range(11):  # reports at 0 ... 5 s, then silence
        t = 0.5 * k
        tm.update([quality.report(t, Source.ADSB, vel * t + [0.0, 0.0, 300.0], vel, icao=0xA1,
                                  category=EmitterCategory.LARGE)], t)
    now = 8.0
    msg = traffic_conv.tracks_to_msg(tm.tracks(now), traffic_conv.time_msg(now))
    (track,) = [conv.aircraft_track(t, 3.0, conv.to_seconds(msg.header.stamp)) for t in msg.tracks]
    assert conv.to_seconds(msg.tracks[0].last_update) == 5.0 and track.stamp == now
    cfg = load_aircraft_model()
    tube = aircraft_tube(track, now, 10, 0.1, cfg)
    truth = vel * np.array([[now], [now + 1.0]]) + [0.0, 0.0, 300.0]
    assert tube.sets[0].contains_point(truth[0]) and tube.sets[-1].contains_point(truth[1])
    assert np.linalg.norm(tube.sets[0].c - truth[0]) < 10.0   # centred on the aircraft (first interval: 0.1 s)
    stale = aircraft_tube(conv.aircraft_track(msg.tracks[0], 3.0, 5.0), now, 10, 0.1, cfg)
    assert np.linalg.norm(stale.sets[0].c - truth[0]) > 150.0  # the old reading: v·3 s ahead
