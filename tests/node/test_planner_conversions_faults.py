"""Planner track conversion against the fault-test burst (issue #9): a picture with a duplicate id, a non-finite or
huge position or a negative sigma is refused whole (before this, such a track became a keep-out that re-cut the
corridors); good pictures pass, read at the picture's time."""

from __future__ import annotations

import pytest
from geometry_msgs.msg import Point, Vector3

from uas_msgs.msg import TrafficTrack, TrafficTracks
from uas_planner import conversions as conv


def _track(track_id: int, x: float = 100.0, sigma: float = 5.0) -> TrafficTrack:
    return TrafficTrack(track_id=track_id, position=Point(x=x, y=0.0, z=300.0),
                        position_sigma=Vector3(x=sigma, y=sigma, z=sigma))


@pytest.mark.parametrize(("tracks", "cause"), [
    ([_track(1), _track(1, 200.0)], "duplicate track id"),
    ([_track(1), _track(2, float("nan"))], "non-finite or implausible"),
    ([_track(2, 1e12)], "non-finite or implausible"),
    ([_track(3, sigma=-5.0)], "negative or non-finite sigma"),
])
def test_bad_pictures_are_refused_whole(tracks, cause):
    with pytest.raises(ValueError, match=cause):
        conv.tracks(TrafficTracks(tracks=tracks), stamp=12.0)


def test_a_good_picture_passes():
    out = conv.tracks(TrafficTracks(tracks=[_track(1), _track(2, -500.0)]), stamp=12.0)
    assert [t.id for t in out] == ["1", "2"] and out[1].state.position[0] == -500.0
    assert all(t.state.stamp == 12.0 for t in out)
    assert list(out[0].state.position_bound) == [15.0, 15.0, 15.0]   # no declared bound: 3 sigma
