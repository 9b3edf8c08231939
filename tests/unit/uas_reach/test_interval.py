"""Interval arithmetic: every operation must enclose the exact result at sampled points (inclusion property)."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uas_reach import interval as iv
from uas_reach.interval import Interval

finite = st.floats(-50, 50, allow_nan=False, allow_infinity=False)


@st.composite
def interval_and_points(draw):
    a, b = draw(finite), draw(finite)
    lo, hi = min(a, b), max(a, b)
    ts = np.array([*draw(st.lists(st.floats(0, 1), min_size=1, max_size=8)), 0.0, 1.0])
    return Interval(lo, hi), np.clip(lo + ts * (hi - lo), lo, hi)


def _inside(res: Interval, vals: np.ndarray) -> bool:
    return bool(np.all((res.lo <= vals) & (vals <= res.hi)))


@settings(max_examples=150, deadline=None)
@given(interval_and_points(), interval_and_points())
def test_binary_operations_enclose_pointwise_results(xa, yb):
    x, px = xa
    y, py = yb
    gx, gy = np.meshgrid(px, py)
    assert _inside(x + y, gx + gy)
    assert _inside(x - y, gx - gy)
    assert _inside(x * y, gx * gy)
    if y.lo > 1e-3 or y.hi < -1e-3:
        assert _inside(x / y, gx / gy)


@settings(max_examples=150, deadline=None)
@given(interval_and_points())
def test_functions_enclose_pointwise_results(xa):
    x, p = xa
    assert _inside(iv.sin(x), np.sin(p))
    assert _inside(iv.cos(x), np.cos(p))
    assert _inside(x**2, p**2)
    assert _inside(x**3, p**3)
    assert _inside(iv.atan(x), np.arctan(p))
    small = x * 0.1
    assert _inside(iv.exp(small), np.exp(p * 0.1))
    assert _inside(iv.absolute(x), np.abs(p))
    pos = iv.absolute(x) + 0.5
    assert _inside(pos**1.5, (np.abs(p) + 0.5) ** 1.5)
    assert _inside(pos**-0.5, (np.abs(p) + 0.5) ** -0.5)
    assert _inside(pos**-1.5, (np.abs(p) + 0.5) ** -1.5)


def test_sin_cos_reach_extrema_inside_interval():
    s = iv.sin(Interval(1.0, 2.0))
    assert s.hi == 1.0 and s.lo <= np.sin(1.0)
    c = iv.cos(Interval(3.0, 3.3))
    assert c.lo == -1.0
    assert iv.sin(Interval(0.0, 7.0)).lo == -1.0


def test_outward_rounding_strictly_widens_degenerate_results():
    third = Interval(1.0) / Interval(3.0)
    assert Fraction(third.lo) < Fraction(1, 3) < Fraction(third.hi)
    s = Interval(0.1) + Interval(0.2)
    exact = Fraction(0.1) + Fraction(0.2)  # the real sum of the two stored doubles
    assert Fraction(s.lo) < exact < Fraction(s.hi)
    assert s.lo < 0.1 + 0.2 < s.hi


def test_interval_matmul_encloses_sampled_products():
    rng = np.random.default_rng(1)
    am, ar = rng.normal(size=(4, 4)), rng.uniform(0, 0.1, (4, 4))
    bm, br = rng.normal(size=(4, 3)), rng.uniform(0, 0.1, (4, 3))
    a, b = Interval(am - ar, am + ar), Interval(bm - br, bm + br)
    prod = a @ b
    for _ in range(200):
        sa = am + ar * rng.uniform(-1, 1, am.shape)
        sb = bm + br * rng.uniform(-1, 1, bm.shape)
        assert _inside(prod, sa @ sb)


def test_invalid_intervals_and_domains_raise():
    with pytest.raises(ValueError, match="lower bound"):
        Interval(1.0, 0.0)
    with pytest.raises(ValueError, match="NaN"):
        Interval(np.nan, 1.0)
    with pytest.raises(ZeroDivisionError):
        Interval(1.0) / Interval(-1.0, 1.0)
    with pytest.raises(ValueError, match="pole"):
        iv.tan(Interval(1.0, 2.0))
    with pytest.raises(ValueError, match="sqrt"):
        iv.sqrt(Interval(-1.0, 1.0))
