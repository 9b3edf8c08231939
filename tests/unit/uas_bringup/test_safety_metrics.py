"""Pairwise safety metrics on known geometry: straight passes with a chosen miss distance give known counts."""

from __future__ import annotations

import numpy as np
import pytest

from uas_bringup.safety_metrics import (
    PairSeries,
    closest,
    cylinder_margin,
    episodes,
    in_cylinder,
    in_sphere,
    truth_pairs,
    violations,
)

NMAC = in_cylinder(152.0, 30.0)


def straight_pass(miss: float, dz: float, speed: float = 50.0, dt: float = 0.1, span: float = 40.0) -> PairSeries:
    """A point at the origin and one flying along x at `speed`, `miss` m to the side, `dz` m above."""
    t = np.arange(-span / 2, span / 2 + dt / 2, dt)
    pa = np.zeros((t.size, 3))
    pb = np.c_[speed * t, np.full(t.size, miss), np.full(t.size, dz)]
    return PairSeries.from_positions(0, 1, t, pa, pb)


@pytest.mark.parametrize(("miss", "dz", "expected"), [(100.0, 0.0, 1), (151.0, 29.0, 1), (160.0, 0.0, 0),
                                                       (0.0, 31.0, 0), (0.0, -29.9, 1)])
def test_one_straight_pass_is_one_encounter_iff_it_enters_the_cylinder(miss, dz, expected):
    s = straight_pass(miss, dz)
    n, inside = episodes(NMAC(s), s.t)
    assert n == expected
    if expected:
        chord = 2.0 * np.sqrt(152.0**2 - miss**2) / 50.0   # time inside the circle of radius 152 m
        assert inside == pytest.approx(chord, abs=0.1 + 1e-9)
    else:
        assert inside == 0.0


def test_entries_are_rising_edges_and_a_start_inside_counts():
    t = np.arange(8.0)
    assert episodes(np.array([0, 1, 1, 0, 1, 0, 0, 1], bool), t) == (3, 3.0)  # the last sample holds for 0 s
    assert episodes(np.array([1, 1, 0, 0, 0, 0, 0, 0], bool), t)[0] == 1
    assert episodes(np.zeros(0, bool), np.zeros(0)) == (0, 0.0)


def test_violations_sum_over_pairs_and_list_them():
    pairs = [straight_pass(50.0, 0.0), straight_pass(300.0, 0.0), straight_pass(10.0, 5.0)]
    pairs[2].a, pairs[2].b = 3, 7
    v = violations(pairs, NMAC, "aircraft")
    assert v["count"] == 2
    assert [(p["agent"], p["aircraft"]) for p in v["by_pair"]] == [(0, 1), (3, 7)]
    # first entry: x = 50 t reaches the 152 m circle at 50 m miss when t = -sqrt(152² - 50²) / 50 (0.1 s samples)
    assert v["by_pair"][0]["first_s"] == pytest.approx(-np.sqrt(152.0**2 - 50.0**2) / 50.0, abs=0.1)
    wc = violations(pairs, in_cylinder(610.0, 76.0), "aircraft")
    assert wc["count"] == 3


def test_sphere_is_three_dimensional():
    s = straight_pass(3.0, 4.0, speed=1.0, dt=0.01, span=20.0)   # closest 5 m exactly
    assert violations([s], in_sphere(5.0 + 1e-6))["count"] == 1
    assert violations([s], in_sphere(5.0 - 1e-6))["count"] == 0


def test_closest_approach_matches_the_miss_distance():
    pairs = [straight_pass(120.0, 20.0), straight_pass(80.0, 60.0)]
    c = closest(pairs, "agent", "aircraft")
    assert c["distance"] == pytest.approx(np.hypot(80.0, 60.0), abs=1e-6)
    assert (c["horizontal"], c["vertical"]) == pytest.approx((80.0, 60.0), abs=1e-6)
    assert c["time"] == pytest.approx(0.0, abs=1e-9)
    assert closest([]) is None


def test_from_positions_keeps_only_valid_samples():
    t = np.arange(4.0)
    p = np.zeros((4, 3))
    q = np.c_[np.arange(4.0), np.zeros(4), np.zeros(4)]
    s = PairSeries.from_positions(1, 2, t, p, q, valid=np.array([False, True, False, True]))
    assert list(s.t) == [1.0, 3.0] and list(s.d3) == [1.0, 3.0]
    assert PairSeries.from_positions(1, 2, t, p, q, valid=np.zeros(4, bool)) is None


def test_truth_pairs_follow_the_campaigns_airspace_rules():
    """An agent is in the airspace above AIRBORNE_HEIGHT; an agent pair counts while either is (a collision with a
    parked agent is one), an agent–aircraft pair while the agent is and the aircraft is present (not NaN)."""
    t = np.arange(4.0)
    flying = np.array([[0, 0, 10.0]] * 4)
    landing = np.array([[3, 0, 10.0], [3, 0, 5.0], [3, 0, 0.4], [3, 0, 0.0]])   # below 0.5 m from t = 2
    parked = np.array([[0, 4, 0.0]] * 4)
    aircraft = np.array([[0, 50, 10.0], [np.nan] * 3, [0, 50, 10.0], [0, 50, 10.0]])   # absent at t = 1
    aa, ac = truth_pairs(t, {0: flying, 1: landing, 2: parked}, {5: aircraft})
    by = {(s.a, s.b): s.t.tolist() for s in aa}
    assert by == {(0, 1): [0, 1, 2, 3], (0, 2): [0, 1, 2, 3], (1, 2): [0, 1]}   # both parked from t = 2: none
    assert {(s.a, s.b): s.t.tolist() for s in ac} == {(0, 5): [0, 2, 3], (1, 5): [0]}
    assert closest(aa, "a", "b")["distance"] == pytest.approx(3.0)
    with_unknown = flying.copy()
    with_unknown[3] = np.nan                                                    # e.g. a gap in recorded truth
    aa, _ = truth_pairs(t, {0: with_unknown, 2: parked}, {})
    assert aa[0].t.tolist() == [0, 1, 2]


def test_cylinder_margin_is_below_one_exactly_inside():
    t = np.arange(3.0)
    # horizontal 300, 152, 76 m at 60, 30, 15 m vertical: max(dh/152, dv/30) = 2, 1, 0.5
    pa = np.zeros((3, 3))
    pb = np.array([[300.0, 0.0, 60.0], [152.0, 0.0, 30.0], [76.0, 0.0, 15.0]])
    s = PairSeries.from_positions(0, 1, t, pa, pb)
    assert cylinder_margin([s], 152.0, 30.0) == pytest.approx(0.5)
    assert cylinder_margin([PairSeries.from_positions(0, 1, t[:2], pa[:2], pb[:2])], 152.0, 30.0) == 1.0
    assert not in_cylinder(152.0, 30.0)(PairSeries.from_positions(0, 1, t[1:2], pa[1:2], pb[1:2])).any()
    assert cylinder_margin([], 152.0, 30.0) is None
