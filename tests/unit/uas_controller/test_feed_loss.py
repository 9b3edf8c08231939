"""Agent core under lost feeds (issue #9 fault tests): a traffic feed that stops makes the agent hold (never fly on as
if the sky were empty); a hold for a lost link or traffic feed resumes the path where it was once the feed is back."""

from __future__ import annotations

import numpy as np

from uas_controller.agent import Agent, OwnState
from uas_controller.config import ControllerConfig
from uas_controller.modes import Cause, Mode
from uas_sim.vehicle_params import load_vehicle

ENV = load_vehicle()
ALT = 30.0
DT = 0.05


class Flight:
    """One agent flown on its own references (perfect tracking), fed by the test each step."""

    def __init__(self) -> None:
        self.agent = Agent(0, ControllerConfig(), ENV, np.zeros(3))
        self.agent.set_assignment(np.array([[0.0, 0.0, ALT], [400.0, 0.0, ALT]]), 1, 0.0)
        self.pos, self.vel, self.t = np.zeros(3), np.zeros(3), 0.0
        self.out = None

    def run(self, duration: float, traffic: bool = True, ground: bool = True) -> list[np.ndarray]:
        trace = []
        for _ in range(round(duration / DT)):
            if ground:
                self.agent.note_tube_check(self.t)
            if traffic:
                self.agent.update_tracks([], self.t)  # an empty picture: the sky is known to be empty
            self.out = self.agent.step(self.t, DT, OwnState(self.pos, self.vel))
            self.pos, self.vel = self.out.reference.pos, self.out.reference.vel
            self.t += DT
            trace.append(self.pos.copy())
        return trace


def test_traffic_feed_lost_holds_in_the_air_then_resumes_the_path():
    f = Flight()
    f.run(30.0)
    assert f.out.mode is Mode.PATROL
    x_lost = f.pos.copy()
    timeout = f.agent.config.modes.traffic_timeout
    f.run(timeout - 0.5, traffic=False)
    assert f.out.mode is Mode.PATROL                          # tracks may coast a little ...
    f.run(10.0, traffic=False)
    assert f.out.mode is Mode.DISABLED and f.agent.modes.cause is Cause.TRAFFIC_LOST   # ... then the fail-safe
    assert f.agent.modes.disabled_action == "hold" and np.linalg.norm(f.vel) < 0.5 and f.pos[2] > ALT - 3.0
    held = f.pos.copy()
    assert np.linalg.norm(held[:2] - x_lost[:2]) < 40.0
    trace = f.run(20.0)
    assert f.agent.modes.history[-1].cause is Cause.RECOVERED and f.out.mode is Mode.PATROL
    assert trace[-1][0] > held[0] + 20.0 and abs(trace[-1][1]) < 3.0   # on along the same path, east


def test_lost_link_hold_resumes_when_ground_messages_return():
    f = Flight()
    f.run(30.0)
    f.run(f.agent.config.modes.link_timeout + 2.0, traffic=False, ground=False)
    assert f.out.mode is Mode.DISABLED and f.agent.modes.cause is Cause.LINK_LOST
    held = f.pos.copy()
    f.run(15.0)
    assert f.agent.modes.history[-1].cause is Cause.RECOVERED and f.out.mode is Mode.PATROL
    assert f.pos[0] > held[0] + 10.0
