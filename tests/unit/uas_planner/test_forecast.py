"""Strategic deconfliction's forecast (forecast.py): the two queries of the seam on known traffic."""

import math

import shapely

from uas_planner.forecast import ForecastTrack, TrafficForecast
from uas_sim.traffic.flights import Runway
from uas_sim.traffic.prediction import TrackState

BAND = (30.0, 30.0)
REGION = shapely.box(-25.0, -25.0, 25.0, 25.0)


def _eastbound(z=30.0, x=-3000.0, category=1):
    return ForecastTrack("ac", TrackState([x, 0.0, z], [50.0, 0.0, 0.0], [10, 10, 8], [1, 1, 0.5], category,
                                          False, 0.0))


def test_a_crossing_conflicts_only_while_it_passes_and_the_region_clears_after():
    f = TrafficForecast([_eastbound()], 0.0, 0.0, 180.0, 10.0, 300.0, 60.0)
    assert f.conflict_free(REGION, BAND, 0.0, 20.0)          # still 2 km away
    assert not f.conflict_free(REGION, BAND, 50.0, 70.0)     # passing overhead at t = 60 s
    t = f.clear_from(REGION, BAND, 40.0)
    assert 70.0 < t < 180.0 and f.conflict_free(REGION, BAND, t, 180.0)
    assert f.intents["ac"] == "straight"


def test_altitude_band_and_distance_separate():
    high = TrafficForecast([_eastbound(z=900.0)], 0.0, 0.0, 120.0, 10.0, 300.0, 60.0)
    assert high.conflict_free(REGION, BAND, 0.0, 120.0)
    far = TrafficForecast([ForecastTrack("ac", TrackState([0, 5000, 30], [0, 50, 0], [10, 10, 8], [1, 1, 0.5], 1,
                                                          False, 0.0))], 0.0, 0.0, 120.0, 10.0, 300.0, 60.0)
    assert far.conflict_free(REGION, BAND, 0.0, 120.0) and far.clear_from(REGION, BAND, 0.0) == 0.0


def test_a_departure_is_forecast_along_its_runway_and_climb_out():
    rwy = Runway("27", (1000.0, 0.0, 0.0), 270.0, 2000.0)
    jet = ForecastTrack("jet", TrackState([990, 0, 0], [0, 0, 0], [10, 10, 8], [1, 1, 0.5], 2, True, 0.0))
    f = TrafficForecast([jet], 0.0, 0.0, 120.0, 10.0, 300.0, 60.0, (rwy,))
    assert f.intents["jet"] == "departure 27"
    beside = shapely.box(-100.0, -500.0, 100.0, -400.0)     # 400 m south of the centreline: clear
    assert f.conflict_free(beside, BAND, 0.0, 120.0)
    on_line = shapely.box(-100.0, -50.0, 100.0, 50.0)       # under the roll: in conflict while it passes low
    assert not f.conflict_free(on_line, BAND, 0.0, 120.0)
    assert math.isfinite(f.clear_from(on_line, BAND, 0.0))   # it climbs away: the region comes back
