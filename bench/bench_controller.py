"""Benchmark: one agent's control step (Agent.step: picture update, conflict probe, mode machine, carrot, J_a and its
gradient, reference shaping) and the J_a evaluation alone, against the number of neighbours (1–50); and the escape
search of EMERGENCY_AVOID (conflict.best_escape, 50 candidates × 2 hypotheses × 81 samples) against the number
of aircraft. Prints figures.

    .venv/bin/python bench/bench_controller.py [--repeats 400]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from uas_controller.agent import Agent, OwnState
from uas_controller.config import ControllerConfig
from uas_controller.conflict import best_escape, escape_candidates, lookahead_times, speeding_paths, straight_paths
from uas_controller.modes import Mode
from uas_controller.obstacles import Prism
from uas_controller.potential import Movers
from uas_sim.vehicle_params import load_vehicle

COUNTS = (1, 2, 5, 10, 20, 30, 40, 50)
T0 = 100.0  # [s] time of the picture; the agent reaches PATROL before it


def patrolling_agent(neighbours: Movers, aircraft: Movers) -> tuple[Agent, OwnState]:
    """An agent flown (perfect tracking) through TAKEOFF into PATROL on a 200 m path, then given the neighbours
    (all within the communication radius), 2 aircraft tracks and a tower inside the obstacle influence distance."""
    tower = Prism(np.array([[15.0, 5.0], [25.0, 5.0], [25.0, 15.0], [15.0, 15.0]]), 0.0, 60.0, name="tower")
    agent = Agent(0, ControllerConfig(), load_vehicle(), np.zeros(3), [tower])
    agent.set_assignment(np.array([[0.0, 0.0, 30.0], [200.0, 0.0, 30.0]]), 1, 0.0)
    own, t = OwnState(np.zeros(3), np.zeros(3)), 0.0
    while agent.modes.mode is not Mode.PATROL:
        agent.note_tube_check(t)
        ref = agent.step(t, 0.1, own).reference
        own, t = OwnState(ref.pos, ref.vel), t + 0.1
    for i, (p, v) in enumerate(zip(neighbours.pos, neighbours.vel, strict=True)):
        agent.update_neighbour(i + 1, T0, p, v, T0)
    agent.update_tracks([(100 + k, T0, p, v) for k, (p, v) in enumerate(zip(aircraft.pos, aircraft.vel,
                                                                             strict=True))], T0)
    agent.note_tube_check(T0)
    return agent, own


def timed(fn, repeats: int) -> np.ndarray:
    out = np.empty(repeats)
    for k in range(repeats):
        t0 = time.perf_counter()
        fn(k)
        out[k] = time.perf_counter() - t0
    return out * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=400)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print("agent control step vs neighbours (µs per call; 10 Hz control leaves 100 000 µs per period)")
    print(f"{'neighbours':>10} {'step median':>12} {'step p95':>9} {'J_a+grad median':>16} {'J_a+grad p95':>13}")
    aircraft = Movers.of([[-2000.0, 300.0, 300.0], [1500.0, -800.0, 500.0]], [[60.0, 0.0, -3.0], [-50.0, 10.0, 0.0]])
    for n in COUNTS:
        agents = Movers(rng.uniform([-150, -150, 10], [150, 150, 60], size=(n, 3)), rng.normal(size=(n, 3)) * 3)
        agent, own = patrolling_agent(agents, aircraft)

        def step(k: int, agent=agent, own=own) -> None:
            agent.step(T0 + 1e-4 * k, 0.1, own)  # the picture stays fresh: nothing is pruned

        steps = timed(step, args.repeats)
        carrot = agent.carrot.position()

        def evaluate(k: int, agent=agent, agents=agents, own=own, carrot=carrot) -> None:
            agent.potential.evaluate(own.pos, own.vel, carrot, agents, aircraft)

        evals = timed(evaluate, args.repeats)
        print(f"{n:>10} {np.median(steps):>12.0f} {np.percentile(steps, 95):>9.0f} {np.median(evals):>16.0f} "
              f"{np.percentile(evals, 95):>13.0f}")
    env, t = load_vehicle(), lookahead_times(40.0)
    candidates, lands = escape_candidates(env.max_speed, env.max_climb_rate, env.max_descent_rate)
    floor = np.where(lands, 0.0, 2.0)
    print("escape search vs aircraft (µs per call; runs only in EMERGENCY_AVOID)")
    print(f"{'aircraft':>10} {'median':>12} {'p95':>9}")
    both = np.concatenate([t, t])   # constant velocity and the speed-up hypothesis, as Prediction.hypotheses
    for n in (1, 3, 6, 12):
        pos, vel = rng.uniform([-2000, -2000, 0], [2000, 2000, 100], (n, 3)), rng.uniform([-60, -60, -5],
                                                                                             [60, 60, 5], (n, 3))
        paths = np.concatenate([straight_paths(pos, vel, t),
                                speeding_paths(pos, vel, np.full(n, 1.5), np.full(n, 57.0), t)], axis=1)
        # cylinders per aircraft and time, grown by the velocity σ as Prediction.cylinders grows them
        radius, half = 250.0 + 2.0 * np.outer(np.ones(n), both), 50.0 + 1.0 * np.outer(np.ones(n), both)
        search = timed(lambda k, paths=paths, radius=radius, half=half: best_escape(
                           np.array([0.0, 0.0, 30.0]), candidates, paths, both, radius, half, floor, 0.0,
                           previous=k % len(candidates)),
                       args.repeats)
        print(f"{n:>10} {np.median(search):>12.0f} {np.percentile(search, 95):>9.0f}")

if __name__ == "__main__":
    main()
