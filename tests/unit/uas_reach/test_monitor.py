"""ReachMonitor: staleness, conflict bookkeeping, and soundness of the grown cached (fallback) tubes."""

import numpy as np
import pytest

from uas_reach.aircraft import load_aircraft_model
from uas_reach.config import ReachConfig
from uas_reach.models import AgentSnapshot, KinematicEnvelope
from uas_reach.monitor import ReachMonitor, regrid_grown

ENV = KinematicEnvelope(5.0, 3.0, 3.0, 2.0, 1.5)


def snap(i, p, v, t):
    return AgentSnapshot(i, p, v, [0.05] * 3, [0.05] * 3, t)


def test_conflicts_appear_and_clear_and_stale_states_drop():
    m = ReachMonitor(ReachConfig(), ENV, load_aircraft_model())
    m.update_agent(snap(1, [0, 0, 30], [2, 0, 0], 0.0))
    m.update_agent(snap(2, [12, 0, 30], [-2, 0, 0], 0.0))
    r = m.cycle(0.0)
    assert {(c.agent_id, c.other_id) for c in r.conflicts} == {(1, 2), (2, 1)} and not r.cleared
    m.update_agent(snap(2, [12, 0, 300], [0, 0, 0], 0.1))
    m.update_agent(snap(1, [0, 0, 30], [2, 0, 0], 0.1))
    r = m.cycle(0.1)
    assert not r.conflicts and sorted(r.cleared) == [(1, 2, 0), (2, 1, 0)]
    assert not m.update_agent(snap(1, [0, 0, 30], [0, 0, 0], 0.05))  # out of order: rejected
    r = m.cycle(5.0)
    assert r.agent_tubes == {}


def test_fallback_tubes_contain_envelope_motions_from_the_old_state():
    cfg = ReachConfig()
    m = ReachMonitor(cfg, ENV, load_aircraft_model())
    m.update_agent(snap(1, [0, 0, 30], [3, 1, 0], 0.0))
    first = m.cycle(0.0).agent_tubes[1]
    later = m.cycle(0.75, deadline=0.0)  # budget already gone: cached tube, re-gridded and grown
    assert ("agent", 1) in later.fallback and later.overrun
    grown = later.agent_tubes[1]
    assert grown.t_start == pytest.approx(0.75) and grown.t_end == pytest.approx(3.75)
    # reference point masses within the envelope from the old state, plus any error inside E: all inside
    rng = np.random.default_rng(0)
    p = np.array([0, 0, 30.0]) + rng.uniform(-1, 1, (500, 3)) * (m.error.position + 0.05)
    v = np.array([3, 1, 0.0]) + rng.uniform(-1, 1, (500, 3)) * 0.05
    dt = 0.01
    for step in range(375):
        t = (step + 1) * dt
        a = rng.choice([-1, 1], (500, 3)) * 3.0 / np.sqrt(3)
        p, v = p + v * dt + 0.5 * a * dt * dt, v + a * dt
        v[:, :2] *= np.minimum(1, 5.0 / np.linalg.norm(v[:, :2], axis=1, keepdims=True))
        v[:, 2] = np.clip(v[:, 2], -1.5, 2.0)
        if t >= 0.75:
            for k in grown.indices_covering(t):
                assert grown.sets[k].contains_points(p).all()
    assert len(first) == len(grown)


def test_regrid_beyond_horizon_grows_by_speed():
    m = ReachMonitor(ReachConfig(), ENV, load_aircraft_model())
    m.update_agent(snap(1, [0, 0, 30], [0, 0, 0], 0.0))
    tube = m.cycle(0.0).agent_tubes[1]
    out = regrid_grown(tube, 1.0, 30, 0.1, np.array([5.0, 5.0, 2.0]), np.zeros(3))
    last = tube.sets[-1].interval_hull()
    grown = out.sets[-1].interval_hull()
    np.testing.assert_allclose(grown.hi - last.hi, [5.0, 5.0, 2.0], atol=1e-6)  # 1 s beyond the cached end


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match=r"reach\.period"):
        ReachConfig(period=0.0)
    with pytest.raises(ValueError, match=r"reach\.time_step"):
        ReachConfig(time_step=5.0)
    with pytest.raises(ValueError, match=r"reach\.vehicle"):
        ReachConfig(vehicle="")
