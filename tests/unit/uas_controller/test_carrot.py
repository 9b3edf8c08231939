"""Moving carrot: advances within range, waits when the agent falls behind, resumes, path end, replacement."""

import numpy as np
import pytest

from uas_controller.carrot import Carrot, CarrotStatus
from uas_controller.config import CarrotConfig

CFG = CarrotConfig(speed=4.0, range=12.0, resume_range=8.0, arrive_tolerance=2.0)
PATH = np.array([[0.0, 0.0, 30.0], [100.0, 0.0, 30.0], [100.0, 50.0, 30.0]])


def test_no_path_gives_no_target():
    c = Carrot(CFG)
    assert c.update(np.zeros(3), 0.1) is None and c.status is CarrotStatus.NO_PATH


def test_advances_at_speed_while_agent_follows_and_stops_at_the_end():
    c = Carrot(CFG)
    c.set_path(PATH, PATH[0])
    for _ in range(100):  # agent sitting on the carrot: 10 s at 4 m/s
        c.update(c.position(), 0.1)
    np.testing.assert_allclose(c.position(), [40.0, 0.0, 30.0], atol=1e-9)
    assert c.status is CarrotStatus.ADVANCING
    for _ in range(1000):
        c.update(c.position(), 0.1)
    np.testing.assert_allclose(c.position(), PATH[-1])
    assert c.status is CarrotStatus.AT_END and c.complete(PATH[-1] + [0, 1.5, 0])
    assert not c.complete(PATH[-1] + [0, 3.0, 0])


def test_waits_when_agent_falls_behind_and_resumes_within_resume_range():
    c = Carrot(CFG)
    c.set_path(PATH, PATH[0])
    agent = PATH[0].copy()
    for _ in range(40):  # agent stays put (yielding): carrot leaves it behind, then waits at range
        c.update(agent, 0.1)
    s_wait = c.arc
    assert c.status is CarrotStatus.WAITING and CFG.range <= s_wait <= CFG.range + CFG.speed * 0.1
    for _ in range(20):
        c.update(agent, 0.1)
    assert c.arc == s_wait
    # hysteresis: within range but not within resume_range → still waiting
    c.update(np.array([s_wait - 10.0, 0.0, 30.0]), 0.1)
    assert c.status is CarrotStatus.WAITING and c.arc == s_wait
    c.update(np.array([s_wait - 7.0, 0.0, 30.0]), 0.1)
    assert c.status is CarrotStatus.ADVANCING and c.arc == pytest.approx(s_wait + 0.4)


def test_frozen_carrot_holds():
    c = Carrot(CFG)
    c.set_path(PATH, PATH[0])
    c.update(PATH[0], 1.0)
    before = c.position()
    for _ in range(10):
        c.update(before, 1.0, frozen=True)
    np.testing.assert_allclose(c.position(), before)
    assert c.status is CarrotStatus.FROZEN


def test_path_replacement_mid_flight_starts_a_transit_from_the_agent():
    c = Carrot(CFG)
    c.set_path(PATH, PATH[0])
    for _ in range(50):
        c.update(c.position(), 0.1)
    agent = c.position() + np.array([0.0, 3.0, 0.0])
    new = np.array([[50.0, 80.0, 40.0], [0.0, 80.0, 40.0]])
    c.set_path(new, agent)
    np.testing.assert_allclose(c.position(), agent)  # no jump of the attracting point
    np.testing.assert_allclose(c.path[1:], new)
    assert c.length == pytest.approx(np.linalg.norm(new[0] - agent) + 50.0)
    for _ in range(2000):
        c.update(c.position(), 0.1)
    np.testing.assert_allclose(c.position(), new[-1])


def test_path_starting_at_the_agent_and_empty_paths():
    c = Carrot(CFG)
    c.set_path(PATH, PATH[0])
    np.testing.assert_allclose(c.path, PATH)  # no duplicate vertex
    c.set_path(np.zeros((0, 3)), PATH[0])
    assert not c.has_path and c.position() is None
    c.set_path(PATH[:1], PATH[0])
    assert c.status is CarrotStatus.AT_END and c.complete(PATH[0])


def test_remaining_path_starts_at_the_carrot():
    c = Carrot(CFG)
    c.set_path(PATH, PATH[0])
    for _ in range(300):  # 120 m along: past the corner
        c.update(c.position(), 0.1)
    np.testing.assert_allclose(c.remaining(), [[100.0, 20.0, 30.0], PATH[2]], atol=1e-9)


def test_advances_at_the_planned_speed_of_each_leg():
    """The planner's Waypoint.speed is the speed towards that waypoint: 5 m/s along the first leg, 2 m/s along the
    second; 0 (not planned) falls back to carrot.speed."""
    c = Carrot(CFG)
    c.set_path(PATH, PATH[0], np.array([5.0, 5.0, 2.0]))
    for _ in range(100):  # 10 s at 5 m/s
        c.update(c.position(), 0.1)
    assert c.arc == pytest.approx(50.0) and c.speed() == 5.0
    for _ in range(110):  # 11 more s: the corner at 100 m after 10 s, then 1 s at 2 m/s
        c.update(c.position(), 0.1)
    assert c.speed() == 2.0 and c.arc == pytest.approx(102.0, abs=0.3)
    c.set_path(PATH, PATH[0], np.zeros(3))
    c.update(c.position(), 1.0)
    assert c.arc == pytest.approx(CFG.speed)
    with pytest.raises(ValueError, match="speeds"):
        c.set_path(PATH, PATH[0], np.array([5.0]))


def test_transit_leg_and_remaining_path_keep_the_planned_speeds():
    c = Carrot(CFG)
    c.set_path(PATH[1:], PATH[0], np.array([3.0, 1.0]))   # transit from the agent to PATH[1] at waypoint 0's 3 m/s
    assert c.speed() == 3.0
    for _ in range(400):  # 40 s at 3 m/s: past the corner at 100 m
        c.update(c.position(), 0.1)
    assert c.speed() == 1.0
    np.testing.assert_allclose(c.remaining_speeds(), [1.0, 1.0])
    resumed = Carrot(CFG)
    resumed.set_path(c.remaining(), c.position() + np.array([0.0, 0.0, 10.0]), c.remaining_speeds())
    assert resumed.speed() == 1.0   # back to the frozen carrot at that leg's speed, then on at it
