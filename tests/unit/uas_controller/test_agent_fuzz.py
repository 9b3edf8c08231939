"""Property: whatever finite picture the agent is given (coincident neighbours, aircraft on top of it, positions
inside an obstacle, huge velocities), one step returns a finite reference inside the flight envelope."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uas_controller.agent import Agent, Alert, OwnState
from uas_controller.config import ControllerConfig
from uas_controller.modes import Mode
from uas_controller.obstacles import Prism
from uas_sim.vehicle_params import load_vehicle

pytestmark = pytest.mark.fuzz
ENV = load_vehicle()
TOWER = Prism(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]), 0.0, 40.0, name="tower")
coord = st.floats(-3000.0, 3000.0, allow_nan=False)
small = st.floats(-30.0, 30.0, allow_nan=False)
speed = st.floats(-300.0, 300.0, allow_nan=False)
vec = st.tuples(coord, coord, coord)
near = st.tuples(small, small, small)
vel = st.tuples(speed, speed, speed)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(own=near, own_vel=st.tuples(small, small, small), neighbours=st.lists(st.tuples(near, vel), max_size=6),
       aircraft=st.lists(st.tuples(vec, vel), max_size=3), mode=st.sampled_from(list(Mode)),
       alert=st.booleans(), escape=near, dt=st.floats(1e-3, 1.0))
def test_one_step_gives_a_finite_reference_in_the_envelope(own, own_vel, neighbours, aircraft, mode, alert, escape,
                                                           dt):
    agent = Agent(0, ControllerConfig(), ENV, np.zeros(3), [TOWER])
    agent.set_assignment(np.array([[0.0, 0.0, 30.0], [100.0, 0.0, 30.0]]), 1, 0.0)
    agent.modes.mode = mode
    t = 1.0
    for i, (p, v) in enumerate(neighbours):
        agent.update_neighbour(i + 1, t, np.array(p), np.array(v), t)
    agent.update_tracks([(10 + k, t, np.array(p), np.array(v)) for k, (p, v) in enumerate(aircraft)], t)
    if alert:
        agent.update_alert(Alert(1, True, 3, t, np.array(escape)), t)
    out = agent.step(t, dt, OwnState(np.array(own), np.array(own_vel)))
    ref = out.reference
    assert np.all(np.isfinite(ref.as_array()))
    assert np.linalg.norm(ref.vel) <= ENV.max_speed + 1e-9
    assert -ENV.max_descent_rate - 1e-9 <= ref.vel[2] <= ENV.max_climb_rate + 1e-9
    assert np.linalg.norm(ref.acc) <= ENV.max_accel + 1e-9
