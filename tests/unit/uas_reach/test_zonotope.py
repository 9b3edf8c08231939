"""Zonotope operations against brute-force oracles (sampled generator coefficients, LP, vertex enumeration)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uas_reach.interval import Interval
from uas_reach.zonotope import Zonotope

RNG = np.random.default_rng(7)


def random_zonotope(rng, n=3, p=5, scale=1.0):
    return Zonotope(rng.normal(size=n) * scale, rng.normal(size=(n, p)))


def directions(n, k=64, rng=RNG):
    d = rng.normal(size=(k, n))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def samples(z, k=500, rng=RNG, extreme=True):
    a = rng.choice([-1.0, 1.0], size=(k, z.n_generators)) if extreme else rng.uniform(-1, 1, (k, z.n_generators))
    return z.c + a @ z.G.T


def test_support_function_matches_vertex_maximum():
    z = random_zonotope(RNG, n=2, p=6)
    v = z.vertices_2d()
    for d in directions(2):
        assert z.support(d) == pytest.approx((v @ d).max(), rel=1e-12, abs=1e-12)


def test_minkowski_sum_and_linear_map_supports():
    z1, z2 = random_zonotope(RNG), random_zonotope(RNG)
    m = RNG.normal(size=(3, 3))
    d = directions(3)
    np.testing.assert_allclose((z1 + z2).support(d), z1.support(d) + z2.support(d), rtol=1e-12)
    np.testing.assert_allclose((m @ z1).support(d), z1.support(d @ m), rtol=1e-12)
    assert (z1 + np.ones(3)).c == pytest.approx(z1.c + 1)


def test_interval_matrix_map_encloses_sampled_matrices():
    z = random_zonotope(RNG)
    mm = RNG.normal(size=(3, 3))
    m = Interval(mm - 0.05, mm + 0.05)
    out = z.map_interval(m)
    pts = samples(z, 50)
    for _ in range(50):
        ms = mm + RNG.uniform(-0.05, 0.05, (3, 3))
        assert out.contains_points(pts @ ms.T).all()


def test_convex_hull_contains_both_operands():
    z1, z2 = random_zonotope(RNG), random_zonotope(RNG, scale=3)
    h = z1.convex_hull(z2)
    d = directions(3)
    assert (h.support(d) >= np.maximum(z1.support(d), z2.support(d)) - 1e-12).all()
    lam = RNG.uniform(0, 1, (200, 1))
    assert h.contains_points(lam * samples(z1, 200) + (1 - lam) * samples(z2, 200)).all()


def test_interval_hull_is_tight_box():
    z = random_zonotope(RNG)
    box = z.interval_hull()
    for i in range(3):
        e = np.eye(3)[i]
        assert box.hi[i] >= z.support(e) and box.hi[i] == pytest.approx(z.support(e))


@pytest.mark.parametrize("method", ["girard", "pca"])
@pytest.mark.parametrize("order", [1, 2, 3.5])
def test_reduce_encloses_and_respects_order(method, order):
    z = random_zonotope(RNG, n=4, p=30)
    red = z.reduce(order, method)
    assert red.n_generators <= order * 4
    d = directions(4, 200)
    assert (red.support(d) >= z.support(d) - 1e-12).all()


def test_pca_is_tighter_than_girard_on_correlated_generators():
    g = np.outer([1.0, 1.0], RNG.normal(size=20)) + 0.01 * RNG.normal(size=(2, 20))
    z = Zonotope([0, 0], g)
    assert z.reduce(1, "pca").area_2d() < 0.5 * z.reduce(1, "girard").area_2d()


def test_split_halves_cover_the_zonotope_and_stay_inside():
    z = random_zonotope(RNG)
    a, b = z.split()
    pts = samples(z, 400, extreme=False)
    assert (a.contains_points(pts) | b.contains_points(pts)).all()
    assert z.contains_zonotope(a) and z.contains_zonotope(b)


def test_point_containment_hrep_agrees_with_lp():
    z = random_zonotope(RNG, n=3, p=6)
    pts = z.c + RNG.normal(size=(150, 3)) * 2.0
    fast = z.contains_points(pts)
    lp = np.array([z._lp_scale(p - z.c) <= 1 + 1e-9 for p in pts])
    assert (fast == lp).all() and fast.any() and not fast.all()


def test_halfspace_closed_form_matches_sampled_minimum():
    z = random_zonotope(RNG)
    a = RNG.normal(size=3)
    low = (samples(z, 2000) @ a).min()  # vertices are attained with +-1 coefficients
    exact = -z.support(-a)
    assert exact <= low + 1e-12
    assert z.intersects_halfspace(a, exact + 1e-9) and not z.intersects_halfspace(a, exact - 1e-6)


def test_known_intersecting_and_separated_pairs():
    unit = Zonotope.box([-1, -1, -1], [1, 1, 1])
    diamond = Zonotope([2.9, 0, 0], [[1, 1, 0], [1, -1, 0], [0, 0, 1]])  # tip at x = 0.9 pokes into the box
    assert unit.intersects(diamond) and unit.intersects(diamond, method="lp")
    far = diamond + np.array([0.2, 0, 0])  # tip at x = 1.1: separated by 0.1
    assert not unit.intersects(far) and not unit.intersects(far, method="lp")
    # separated only along a cross-product direction (the axis and centre pre-checks cannot see it)
    slab = Zonotope([0, 0, 0], [[1, 0], [-1, 0], [0, 0]]).add_box(np.array([0.05, 0.05, 3.0]))
    shifted = slab + np.array([0.5, 0.5, 0.0])
    assert not slab.intersects(shifted)
    assert unit.intersects_box(Interval([0.5, 0.5, 0.5], [3, 3, 3]))
    assert not unit.intersects_box(Interval([1.5, -3, -3], [3, 3, 3]))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 4.0))
def test_lp_hrep_and_precheck_agree(seed, offset):
    rng = np.random.default_rng(seed)
    z1 = random_zonotope(rng, p=4)
    z2 = random_zonotope(rng, p=3) + rng.normal(size=3) * offset
    lp = z1.intersects(z2, method="lp")
    assert z1.intersects(z2, method="hrep") == lp
    if z1.precheck_separated(z2):
        assert not lp  # the pre-check may only prove separation, never contradict the LP
    assert z1.intersects(z2) == lp


def test_invalid_input_raises_named_errors():
    with pytest.raises(ValueError, match="generators"):
        Zonotope([0, 0], np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        Zonotope([np.nan, 0])
    with pytest.raises(ValueError, match="order"):
        Zonotope([0, 0], np.eye(2)).reduce(0.5)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 5.0))
def test_2d_intersection_and_area_agree_with_shapely(seed, offset):
    """Independent oracle: shapely polygons of the vertex lists (distance > 1e-6 or clear overlap only)."""
    from shapely.geometry import Polygon

    rng = np.random.default_rng(seed)
    z1 = Zonotope(rng.normal(size=2), rng.normal(size=(2, 4)))
    z2 = Zonotope(rng.normal(size=2) * offset, rng.normal(size=(2, 3)))
    p1, p2 = Polygon(z1.vertices_2d()), Polygon(z2.vertices_2d())
    assert z1.area_2d() == pytest.approx(p1.area, rel=1e-9)
    gap = p1.distance(p2)
    if gap > 1e-6:
        assert not z1.intersects(z2)
    elif p1.intersection(p2).area > 1e-6:
        assert z1.intersects(z2)
