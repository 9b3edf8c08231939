"""Departure intent (runway_intent.py): which ground tracks count as departing, and the predicted take-off against
the simulator's scripted departures of the same category."""

from __future__ import annotations

import numpy as np
import pytest

from uas_controller.runway_intent import DepartureIntent
from uas_sim.traffic.flights import LINEUP_S, FlightSpec, Runway, departure
from uas_sim.traffic.performance import PERFORMANCE
from uas_sim.traffic.track import EmitterCategory

RWY = Runway("R27", (100.0, -50.0, 12.0), 60.0, 3000.0)   # course 060, elevation 12 m
INTENT = DepartureIntent((RWY,))
TS = np.arange(0.0, 40.01, 0.5)


def truth(category: EmitterCategory):
    return departure(FlightSpec(kind="departure", runway="R27", category=category, icao=1), {"R27": RWY})


def along(p: np.ndarray) -> np.ndarray:
    return (np.atleast_2d(p) - np.asarray(RWY.threshold)) @ RWY.direction


@pytest.mark.parametrize("category", [EmitterCategory.LIGHT, EmitterCategory.SMALL, EmitterCategory.LARGE])
def test_from_the_start_of_the_roll_the_prediction_follows_the_departure_and_never_above_it(category):
    flight = truth(category)
    s, ts = flight.state(LINEUP_S), np.arange(0.0, 60.01, 0.5)   # brakes released; a jet rolls ~40 s
    predicted = INTENT.path(RWY, s.pos, s.vel, int(category), ts)
    actual = np.array([flight.state(LINEUP_S + t).pos for t in ts])
    d = predicted - actual
    assert np.hypot(d[:, 0], d[:, 1]).max() < 20.0
    # the pull-up is modelled at 0.1 g (jets pull ~0.15 g): the predicted aircraft is lower, nearer the agents
    assert np.all(d[:, 2] <= 0.5) and np.all(d[:, 2] > -30.0)
    assert actual[-1, 2] > RWY.elevation + 50.0      # it did climb


def test_standing_on_the_runway_the_take_off_is_predicted_now_the_earliest_it_can_be():
    flight = truth(EmitterCategory.SMALL)
    s = flight.state(0.5)                            # lined up, waiting
    predicted = INTENT.path(RWY, s.pos, s.vel, int(EmitterCategory.SMALL), TS)
    actual = np.array([flight.state(0.5 + t).pos for t in TS])
    assert np.all(along(predicted) >= along(actual) - 1.0)
    assert np.all(np.abs((predicted - np.asarray(RWY.threshold)) @ RWY.right) < 1e-6)   # on the centreline


def test_which_ground_tracks_are_departing():
    on = RWY.point(800.0, lateral=20.0)
    assert INTENT.runway_of(on, np.zeros(3)) is RWY                               # standing on it
    assert INTENT.runway_of(on, 30.0 * RWY.direction) is RWY                      # rolling along it
    assert INTENT.runway_of(on, -30.0 * RWY.direction) is None                    # rolling the other way
    assert INTENT.runway_of(on, 30.0 * RWY.right) is None                         # crossing it
    assert INTENT.runway_of(RWY.point(800.0, lateral=150.0), np.zeros(3)) is None  # on a taxiway beside it
    assert INTENT.runway_of(RWY.point(-300.0), np.zeros(3)) is None                # short of the line-up point
    assert INTENT.runway_of(RWY.point(3100.0), np.zeros(3)) is None                # past the runway end
    assert DepartureIntent().runway_of(on, np.zeros(3)) is None                    # no runways published
    opposite = Runway("R09", tuple(RWY.point(3000.0)), 240.0, 3000.0)
    both = DepartureIntent((RWY, opposite))
    assert both.runway_of(RWY.point(50.0), np.zeros(3)) is RWY                     # nearest threshold
    assert both.runway_of(RWY.point(2950.0), np.zeros(3)) is opposite


def test_an_unknown_category_climbs_at_the_shallowest_gradient_of_the_table():
    shallowest = min(PERFORMANCE.values(), key=lambda p: p.climb_rate / p.climb_speed)
    by_category = {c: INTENT.path(RWY, RWY.point(0.0), np.zeros(3), int(c), TS) for c in PERFORMANCE}
    unknown = INTENT.path(RWY, RWY.point(0.0), np.zeros(3), int(EmitterCategory.NO_INFO), TS)
    match = [c for c, p in by_category.items() if PERFORMANCE[c] == shallowest]
    assert np.allclose(unknown, by_category[match[0]])
    assert INTENT.path(RWY, RWY.point(0.0), np.zeros(3), 200, TS).shape == (len(TS), 3)   # out of range: no crash
