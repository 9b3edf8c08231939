"""Specification verdicts over tubes: verified / violated / unknown with the margin, time windows, partial tubes."""

import numpy as np
import pytest

from uas_reach.reach_linear import ReachOptions
from uas_reach.reach_nonlinear import NonlinearOptions, SymbolicODE, reach_nonlinear
from uas_reach.specification import Halfspace, Monitor, Requirement, check, check_all
from uas_reach.tube import ReachTube
from uas_reach.zonotope import Zonotope


def line_tube():
    """x1 in [k, k+1] +- 0.1 over [k, k+1] (x1 moves at speed 1), x2 in [-1, 1]; points at k+1."""
    sets = [Zonotope.box([k - 0.1, -1], [k + 1.1, 1]) for k in range(5)]
    points = [Zonotope.box([k + 0.9, -1], [k + 1.1, 1]) for k in range(5)]
    return ReachTube.from_steps(0.0, 1.0, sets, points)


def test_always_constraint_verified_with_its_margin_and_unknown_when_touching():
    tube = line_tube()
    r = check(tube, Requirement(Halfspace.upper(2, 0, 6.0)))
    assert r.verdict == "verified" and r.margin == pytest.approx(6.0 - 5.1)
    r = check(tube, Requirement(Halfspace.upper(2, 0, 4.0)))
    assert r.verdict == "unknown" and r.margin == pytest.approx(4.0 - 5.1)


def test_window_constraints_and_point_in_time_interval():
    tube = line_tube()
    # x1 > 0.85 for t >= 1: the interval [0, 1] only touches the window, its time-point set is used
    assert check(tube, Requirement(Halfspace.lower(2, 0, 0.85), t_from=1.0)).verdict == "verified"
    assert check(tube, Requirement(Halfspace.lower(2, 0, 0.85))).verdict == "unknown"  # fails at t=0
    # x1(3) in [2.8, 3.2]: two requirements at a single time
    at3 = [Requirement(Halfspace.lower(2, 0, 2.8), 3.0, 3.0), Requirement(Halfspace.upper(2, 0, 3.2), 3.0, 3.0)]
    overall, results = check_all(tube, at3)
    assert overall == "verified" and min(r.margin for r in results) == pytest.approx(0.1)


def test_violation_is_proven_only_when_a_whole_set_is_outside():
    tube = line_tube()
    r = check(tube, Requirement(Halfspace.upper(2, 0, 2.0), t_from=3.0, t_to=4.0))
    assert r.verdict == "violated" and r.margin == pytest.approx(2.0 - 2.9)
    overall, _ = check_all(tube, [Requirement(Halfspace.upper(2, 0, 6.0)), r.requirement])
    assert overall == "violated"


def test_partial_tube_cannot_verify_beyond_its_end():
    tube = line_tube()
    assert check(tube, Requirement(Halfspace.upper(2, 0, 9.0)), t_end=10.0).verdict == "unknown"
    assert check(tube, Requirement(Halfspace.upper(2, 0, 9.0), t_from=6.0, t_to=7.0)).verdict == "unknown"


def test_monitor_checks_each_piece_and_agrees_with_the_tube():
    ode = SymbolicODE.from_function(lambda x, w, m: [x[1], (1 - x[0] ** 2) * x[1] - x[0]], 2, 0)
    reqs = [Requirement(Halfspace.upper(2, 1, 2.75)), Requirement(Halfspace.lower(2, 0, 1.0), 0.2, 0.2)]
    mon = Monitor(reqs)
    opts = NonlinearOptions(ReachOptions(0.02, 0.4, 10), remainder="poly", initial_splits=1, max_pieces=4)
    tube = reach_nonlinear(ode, Zonotope.box([1.25, 2.35], [1.55, 2.45]), Zonotope(np.zeros(0)), opts, progress=mon)
    overall, results = mon.result(0.4)
    assert overall == "verified"
    whole = [check(tube, r) for r in reqs]
    for piecewise, union in zip(results, whole, strict=True):
        assert piecewise.margin >= union.margin - 1e-12  # pieces are never looser than their union's enclosure
    assert mon.result(1.0)[0] == "unknown"  # the run stopped at 0.4 s


def test_halfspace_validates():
    with pytest.raises(ValueError, match="halfspace"):
        Halfspace([0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match=r"requirement\.t_from"):
        Requirement(Halfspace([1.0], 1.0), 2.0, 1.0)
