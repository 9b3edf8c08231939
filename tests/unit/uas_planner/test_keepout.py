"""Keep-out footprints around predicted piloted-aircraft paths."""

import math

import numpy as np
import pytest
import shapely

from uas_planner.keepout import Track, keepout_region, predicted_path


def test_predicted_path_constant_velocity():
    tr = Track("a", (0.0, 0.0, 100.0), (50.0, 0.0, -2.0))
    pts = predicted_path(tr, 60.0, 7.0)
    assert pts[0] == pytest.approx([0, 0, 100]) and pts[-1] == pytest.approx([3000, 0, -20])
    assert np.all(np.diff(pts[:, 0]) > 0)


def test_region_contains_the_predicted_path_buffered():
    tr = Track("a", (0.0, 0.0, 30.0), (40.0, 30.0, 0.0), position_sigma=10.0)
    ko = keepout_region([tr], 60.0, 5.0, 300.0, 76.0, (30.0, 30.0), sigma_scale=3.0)
    for t in np.linspace(0.0, 60.0, 13):
        c = shapely.Point(40.0 * t, 30.0 * t)
        assert ko.contains(c.buffer(0.99 * 330.0))               # R + 3 sigma, minus polygonisation error
    normal = np.array([-30.0, 40.0]) / 50.0                     # across the track, at its middle
    mid = np.array([40.0 * 30, 30.0 * 30])
    assert ko.contains(shapely.Point(*(mid + 325.0 * normal)))
    assert not ko.contains(shapely.Point(*(mid + 335.0 * normal)))


def test_altitude_band_and_bad_tracks():
    high = Track("h", (0.0, 0.0, 1000.0), (50.0, 0.0, 0.0))
    assert keepout_region([high], 60.0, 5.0, 300.0, 76.0, (30.0, 30.0)).is_empty
    landing = Track("l", (0.0, 0.0, 200.0), (60.0, 0.0, -3.0))    # descends through the band after ~31 s
    ko = keepout_region([landing], 60.0, 5.0, 100.0, 76.0, (30.0, 30.0))
    x_enter = 60.0 * (200 - 106) / 3.0                           # where it enters the band (z = 30 + 76)
    assert x_enter - 60.0 * 5.0 - 100.0 <= ko.bounds[0] <= x_enter - 100.0   # conservative by <= one sample
    nan = Track("n", (math.nan, 0.0, 30.0), (0.0, 0.0, 0.0))
    assert keepout_region([nan], 60.0, 5.0, 100.0, 76.0, (30.0, 30.0)).is_empty
