"""Aircraft tubes before and after issue #17: horizontal area and volume of the reach layer's aircraft set at 2, 4
and 8 s, per-axis acceleration boxes (models.kinematic_position_sets, the previous aircraft_tube) against the
turn-limited prediction (uas_reach.aircraft.aircraft_tube), and CPU time per tube (8 s at 0.2 s).

    .venv/bin/python bench/bench_aircraft_prediction.py
"""

from __future__ import annotations

import time

import numpy as np

from uas_reach.aircraft import aircraft_tube, load_aircraft_model
from uas_reach.models import kinematic_position_sets, step_times
from uas_sim.traffic.flights import Runway
from uas_sim.traffic.prediction import TrackState

CASES = [  # name, category, radar-only, position, velocity, position bound, velocity bound, on the ground
    ("jet on final, ADS-B", 3, False, [-3000, 0, 160], [70, 0, -3.7], [50, 50, 30], [9, 9, 2], False),
    ("jet diagonal climb-out, ADS-B", 2, False, [0, 0, 300], [55, 55, 12], [50, 50, 30], [9, 9, 2], False),
    ("take-off roll at 50 m/s, ADS-B", 2, False, [500, 0, 0], [-50, 0, 0], [50, 50, 30], [9, 9, 2], True),
    ("light aircraft in a turn, ADS-B", 1, False, [0, 0, 300], [30, 30, 0], [50, 50, 30], [9, 9, 2], False),
    ("radar-only helicopter", 0, True, [0, -1200, 70], [57, 0, 0], [100, 100, 40], [20, 20, 8], False),
]
RUNWAY = Runway("27", (1000.0, 0.0, 0.0), 270.0, 2000.0)


def area(z) -> float:
    g = z.G[:2]
    return 4.0 * sum(abs(np.linalg.det(g[:, [i, j]])) for i in range(g.shape[1]) for j in range(i + 1, g.shape[1]))


def height(z) -> float:
    return float(2 * np.abs(z.G[2]).sum())


def main() -> None:
    cfg = load_aircraft_model()
    cfg = type(cfg)(cfg.envelopes, cfg.default, cfg.radar_min_position_bound, cfg.radar_min_velocity_bound,
                    cfg.prediction_step, cfg.ground_z, (RUNWAY,))
    n, dt = 40, 0.2
    print(f"{'case':34s} {'t [s]':>5s} {'area box':>11s} {'area new':>11s} {'ratio':>6s} {'vol ratio':>9s}")
    for name, cat, radar, p, v, pb, vb, ground in CASES:
        tr = TrackState(p, v, pb, vb, cat, ground, 0.0, track_id=1, radar_only=radar)
        ph = np.maximum(tr.position_bound, cfg.radar_min_position_bound) if radar else tr.position_bound
        vh = np.maximum(tr.velocity_bound, cfg.radar_min_velocity_bound) if radar else tr.velocity_bound
        boxes = kinematic_position_sets(tr.position, ph, tr.velocity, vh, cfg.envelopes.get(cat, cfg.default),
                                        step_times(n, dt))
        started = time.process_time()
        reps = 5
        for _ in range(reps):
            tube = aircraft_tube(tr, 0.0, n, dt, cfg)
        cpu = (time.process_time() - started) / reps
        for t in (2.0, 4.0, 8.0):
            k = round(t / dt) - 1
            a0, a1 = area(boxes[k]), area(tube.sets[k])
            v0, v1 = a0 * height(boxes[k]), a1 * height(tube.sets[k])
            print(f"{name:34s} {t:5.1f} {a0:11.0f} {a1:11.0f} {a1 / a0:6.2f} {v1 / v0:9.2f}")
        print(f"{'':34s} CPU per 8 s tube: {1e3 * cpu:.1f} ms")


if __name__ == "__main__":
    main()
