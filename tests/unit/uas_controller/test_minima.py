"""Stuck detection and the tangential escape, on a configuration that traps plain gradient descent."""

import numpy as np

from uas_controller.config import MinimaConfig, PotentialConfig
from uas_controller.minima import MinimaEscape, escape_direction
from uas_controller.obstacles import Prism
from uas_controller.potential import Movers, Potential

# A wide wall across the straight line from the start to the goal, taller than the flight altitude.
WALL = Prism(np.array([[20.0, -30.0], [24.0, -30.0], [24.0, 30.0], [20.0, 30.0]]), 0.0, 200.0, name="wall")
START = np.array([0.0, 0.0, 30.0])
GOAL = np.array([45.0, 0.0, 30.0])


def descend(escape: MinimaEscape | None, t_end: float = 80.0, dt: float = 0.05) -> np.ndarray:
    """Kinematic gradient descent v = clip(−η∇J, 5 m/s) (+ escape) with a fixed carrot beyond the wall."""
    pot = Potential(PotentialConfig(), 5.0, [WALL])
    x = START.copy()
    for k in range(int(t_end / dt)):
        ev = pot.evaluate(x, np.zeros(3), GOAL, Movers.empty(), Movers.empty())
        v_att, v_rep = -0.5 * ev.grad_attract, -0.5 * ev.grad_repulsive
        v = v_att + v_rep if escape is None else escape.velocity(k * dt, x, GOAL, v_att, v_rep)
        n = np.linalg.norm(v)
        x = x + (v if n <= 5.0 else v * 5.0 / n) * dt
        assert not pot.in_obstacle(x)
    return x


def test_plain_descent_is_trapped_in_front_of_the_wall():
    x = descend(None)
    assert x[0] < 20.0 and np.linalg.norm(x - GOAL) > 20.0


def test_escape_detects_the_trap_and_reaches_the_goal():
    esc = MinimaEscape(MinimaConfig())
    x = descend(esc, t_end=120.0)
    assert esc.escapes >= 1
    assert np.linalg.norm(x - GOAL) < 1.0


def test_no_escape_while_progressing_or_near_the_carrot():
    esc = MinimaEscape(MinimaConfig(window=2.0, min_displacement=1.0, stuck_distance=4.0))
    for k in range(200):  # moving at 1 m/s: progress
        assert not esc.stuck(k * 0.05, np.array([k * 0.05, 0, 0]), np.array([100.0, 0, 0]))
    esc.reset()
    for k in range(200):  # still, but at the carrot: converged, not stuck
        assert not esc.stuck(k * 0.05, np.zeros(3), np.array([1.0, 0, 0]))
    esc.reset()
    flags = [esc.stuck(k * 0.05, np.zeros(3), np.array([10.0, 0, 0])) for k in range(200)]
    assert not any(flags[:39]) and all(flags[41:])  # still and far: stuck once the window is full


def test_escape_direction_keeps_right_in_a_head_on_meeting():
    # agent heading +x, pushed back (−x) by a neighbour ahead: escape to its right (−y)
    np.testing.assert_allclose(escape_direction(np.array([-5.0, 0.0, 0.0])), [0.0, -1.0, 0.0])
    # the neighbour heading −x is pushed +x: its right is +y
    np.testing.assert_allclose(escape_direction(np.array([5.0, 0.0, 0.0])), [0.0, 1.0, 0.0])
    np.testing.assert_allclose(escape_direction(np.array([0.0, 0.0, 3.0])), [0.0, 0.0, 1.0])
