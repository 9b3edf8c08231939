"""The predicted-conflict probe (conflict.py) on known geometry and against brute-force sampling, and the choice
of the vertical escape sense."""

from __future__ import annotations

import numpy as np
import pytest

from uas_controller.conflict import conflict_entry, vertical_escape_sign

R, H, T = 250.0, 50.0, 40.0
ORIGIN, STILL = np.zeros(3), np.zeros(3)


def entry(pos, vel, x=ORIGIN, v=STILL) -> float:
    return float(conflict_entry(x, v, np.array([pos], float), np.array([vel], float), R, H, T)[0])


def test_known_geometry():
    assert entry([1000.0, 0, 0], [-50.0, 0, 0]) == pytest.approx(15.0)          # head-on: (1000 − 250) / 50
    assert entry([1000.0, 300.0, 0], [-50.0, 0, 0]) == np.inf                   # passes 300 m to the side
    assert entry([1000.0, 0, 100.0], [-50.0, 0, 0]) == np.inf                   # 100 m above, level
    assert entry([1000.0, 0, 100.0], [-50.0, 0, -2.5]) == pytest.approx(20.0)   # descends into the cylinder first
    assert entry([3000.0, 0, 0], [-50.0, 0, 0]) == np.inf                       # enters at 55 s > look-ahead
    assert entry([100.0, 0, 10.0], [50.0, 0, 0]) == 0.0                         # already inside
    assert entry([400.0, 0, 0], [0.0, 0, 0], v=np.array([5.0, 0, 0])) == pytest.approx(30.0)  # we fly at a hover
    assert conflict_entry(ORIGIN, STILL, np.zeros((0, 3)), np.zeros((0, 3)), R, H, T).shape == (0,)


def test_matches_brute_force_sampling():
    rng = np.random.default_rng(4)
    pos = rng.uniform([-3000, -3000, -200], [3000, 3000, 200], (400, 3))
    vel = rng.uniform([-90, -90, -12], [90, 90, 12], (400, 3))
    own_v = np.array([3.0, -2.0, 1.0])
    got = conflict_entry(ORIGIN, own_v, pos, vel, R, H, T)
    ts = np.arange(0.0, T + 1e-9, 0.01)
    for p, w, e in zip(pos, vel, got, strict=True):
        rel = p + np.outer(ts, w - own_v)
        inside = (np.hypot(rel[:, 0], rel[:, 1]) < R) & (np.abs(rel[:, 2]) < H)
        if inside.any():
            assert e == pytest.approx(ts[np.argmax(inside)], abs=0.011)
        else:
            assert e == np.inf or e > T - 0.011   # at most a graze between the last samples


def test_vertical_sense_clears_sooner_and_respects_the_floor():
    # level with the aircraft, floor far below: both senses equal time / descent 1.5 m/s slower -> climb
    assert vertical_escape_sign(60.0, 60.0, 30.0, floor=2.0, climb_rate=2.0, descent_rate=1.5) == 1.0
    # well above it: climbing clears at once
    assert vertical_escape_sign(100.0, 60.0, 30.0, floor=2.0, climb_rate=2.0, descent_rate=1.5) == 1.0
    # 20 m below a 100 m aircraft: 10 m more down (7 s) beats 50 m up (25 s)
    assert vertical_escape_sign(80.0, 100.0, 30.0, floor=2.0, climb_rate=2.0, descent_rate=1.5) == -1.0
    # below a low aircraft whose clearance band reaches under the floor: descending cannot clear, climb
    assert vertical_escape_sign(20.0, 25.0, 30.0, floor=2.0, climb_rate=2.0, descent_rate=1.5) == 1.0
