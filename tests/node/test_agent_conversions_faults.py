"""Agent input conversions against the fault-test burst (issue #9): huge values and wrong frames are rejected like
NaN (before this, a waypoint at 1e12 m or an assignment in 'base_link' was flown)."""

from __future__ import annotations

import pytest
from geometry_msgs.msg import Point
from std_msgs.msg import Header

from uas_controller import conversions as cv
from uas_msgs.msg import AgentState, Assignment, TrafficTrack, TrafficTracks, TubeAlert, Waypoint


def _assignment(xyz, frame="world") -> Assignment:
    return Assignment(header=Header(frame_id=frame), agent_id=0, revision=3,
                      waypoints=[Waypoint(position=Point(x=xyz[0], y=xyz[1], z=xyz[2]))])


@pytest.mark.parametrize(("msg", "cause"), [
    (_assignment((1e12, 0.0, 8.0)), "implausible waypoint"),
    (_assignment((10.0, 0.0, 8.0), "base_link"), "assignment in frame other than world"),
])
def test_bad_assignments_are_rejected(msg, cause):
    with pytest.raises(cv.BadMessageError, match=cause):
        cv.assignment_from_msg(msg, 0)


def test_bad_states_tracks_and_alerts_are_rejected():
    state = AgentState(header=Header(frame_id="world"), agent_id=1, position=Point(x=-1e9, y=0.0, z=0.0))
    with pytest.raises(cv.BadMessageError, match="implausible position"):
        cv.neighbour_from_msg(state, 1)
    state = AgentState(header=Header(frame_id="map"), agent_id=1)
    with pytest.raises(cv.BadMessageError, match="state in frame"):
        cv.neighbour_from_msg(state, 1)
    tracks = TrafficTracks(header=Header(frame_id="world"), tracks=[TrafficTrack(position=Point(x=0.0, y=2e6))])
    with pytest.raises(cv.BadMessageError, match="implausible track position"):
        cv.tracks_from_msg(tracks)
    bad_sigma = TrafficTrack()
    bad_sigma.position_sigma.x = -5.0
    with pytest.raises(cv.BadMessageError, match="invalid track sigma"):
        cv.tracks_from_msg(TrafficTracks(tracks=[bad_sigma]))
    bad_velocity_sigma = TrafficTrack()
    bad_velocity_sigma.velocity_sigma.z = float("nan")
    with pytest.raises(cv.BadMessageError, match="invalid track sigma"):
        cv.tracks_from_msg(TrafficTracks(tracks=[bad_velocity_sigma]))
    with pytest.raises(cv.BadMessageError, match="unstamped tracks picture"):   # would read as stale: sky empty
        cv.tracks_from_msg(TrafficTracks(header=Header(frame_id="world"), tracks=[TrafficTrack()]))
    with pytest.raises(cv.BadMessageError, match="tracks in frame"):
        cv.tracks_from_msg(TrafficTracks(header=Header(frame_id="base_link")))
    with pytest.raises(cv.BadMessageError, match="alert in frame"):
        cv.alert_from_msg(TubeAlert(header=Header(frame_id="base_link"), agent_id=0, severity=1), 0)


def test_world_and_unspecified_frames_and_plausible_values_pass():
    for frame in ("world", ""):
        wps, rev = cv.assignment_from_msg(_assignment((1e5, -1e5, 30.0), frame), 0)
        assert rev == 3 and wps.shape == (1, 3)
        assert cv.tracks_from_msg(TrafficTracks(header=Header(frame_id=frame))) == []


def test_a_track_carries_its_ground_flag_and_emitter_category_to_the_departure_intent():
    on_runway = TrafficTrack(track_id=7, on_ground=True, emitter_category=TrafficTrack.EMITTER_SMALL,
                             position=Point(x=-1400.0, y=0.0, z=0.0))
    picture = TrafficTracks(header=Header(frame_id="world", stamp=cv.time_msg(12.0)), tracks=[on_runway])
    (track,) = cv.tracks_from_msg(picture)
    assert track[0] == 7 and track[4:6] == (True, TrafficTrack.EMITTER_SMALL)
    assert list(track[6]) == [0.0, 0.0, 0.0]   # position sigma, for the probe's uncertainty-grown cylinder


def test_a_track_carries_its_velocity_sigma_to_the_escape_cylinders():
    radar = TrafficTrack(track_id=2, position=Point(x=-1500.0, y=-900.0, z=26.0))
    radar.position_sigma.x, radar.position_sigma.y, radar.position_sigma.z = 27.0, 8.0, 13.0
    radar.velocity_sigma.x, radar.velocity_sigma.y, radar.velocity_sigma.z = 5.3, 3.7, 2.6
    (track,) = cv.tracks_from_msg(TrafficTracks(header=Header(frame_id="world", stamp=cv.time_msg(3.0)),
                                                tracks=[radar]))
    assert list(track[6]) == [27.0, 8.0, 13.0] and list(track[7]) == pytest.approx([5.3, 3.7, 2.6])


def test_a_track_is_stamped_with_its_picture_time_not_its_last_report():
    """The traffic node coasts tracks to the picture's stamp; the agent extrapolates from the stamp it is given, so
    the older last_update (a 4 s radar scan) would move a helicopter twice (130 m ahead in campaign run 194)."""
    coasted = TrafficTrack(track_id=3, last_update=cv.time_msg(41.0), position=Point(x=10.0, y=0.0, z=30.0))
    picture = TrafficTracks(header=Header(frame_id="world", stamp=cv.time_msg(44.5)), tracks=[coasted])
    (track,) = cv.tracks_from_msg(picture)
    assert track[1] == pytest.approx(44.5)


@pytest.mark.parametrize("speed", [float("nan"), float("inf"), -1.0])
def test_bad_waypoint_speeds_are_rejected(speed):
    msg = _assignment((10.0, 0.0, 30.0))
    msg.waypoints[0].speed = speed
    with pytest.raises(cv.BadMessageError, match="waypoint speed"):
        cv.waypoint_speeds_from_msg(msg)
    msg.waypoints[0].speed = 5.0
    assert cv.waypoint_speeds_from_msg(msg).tolist() == [5.0]
