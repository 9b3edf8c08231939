"""Benchmark of the quadrotor model: steps per second of dynamics + tracking controller at 200 Hz physics,
and the tracking quality of the flatness tracker (step, circle, figure-eight).

Prints figures, asserts nothing (team rule: benchmarks are not timed tests). Target from issue #3: >= 10,000
steps/s for one vehicle on one core. One "step" = one tracker.control() + one rk4_step() of h = 5 ms.

    .venv/bin/python bench/bench_quadrotor.py            # full run (~1 min on an idle core)
    .venv/bin/python bench/bench_quadrotor.py --quick    # shorter runs
Each figure is the best of --repeats runs (the machine is shared; the best run is the least disturbed one).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from collections.abc import Callable

import numpy as np

from uas_sim.quadrotor import rk4_step, rk4_step_batch
from uas_sim.reference_trajectories import circle, figure_eight
from uas_sim.tracking import FlatnessTracker, Reference, load_gains
from uas_sim.vehicle import SimVehicle
from uas_sim.vehicle_params import load_vehicle

H = 1.0 / 200.0  # physics step [s]


def best_rate(run: Callable[[int], None], n: int, repeats: int) -> float:
    """Best steps/s over `repeats` runs of run(n)."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(n)
        best = min(best, time.perf_counter() - t0)
    return n / best


def fly(tracker: FlatnessTracker, ref_of_t: Callable[[float], Reference], T: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop from rest at the origin: times (n+1,), states (n+1, 12)."""
    n = round(T / H)
    xs = np.zeros((n + 1, 12))
    for k in range(n):
        xs[k + 1] = rk4_step(xs[k], tracker.control(xs[k], ref_of_t(k * H)), tracker.params, H)
    return np.arange(n + 1) * H, xs


def tracking_quality(tracker: FlatnessTracker) -> None:
    print("\n## tracking quality (Hummingbird, packaged gains, control + RK4 at 200 Hz, no disturbances)")
    for axis, name in enumerate("xyz"):
        target = np.zeros(3)
        target[axis] = 1.0
        t, xs = fly(tracker, lambda _t, target=target: Reference(pos=target), 8.0)
        err = np.linalg.norm(xs[:, :3] - target, axis=1)
        settle = {band: t[np.flatnonzero(err > band)[-1] + 1] for band in (0.05, 0.02)}
        print(
            f"1 m step in {name}: overshoot {max(0.0, 100 * (xs[:, axis].max() - 1)):5.2f} %  "
            f"settling 5 cm {settle[0.05]:.2f} s, 2 cm {settle[0.02]:.2f} s"
        )
    for label, traj, T in (
        ("circle r=2 m, 1 rad/s (2 m/s)", circle, 20.0),
        ("figure-eight a=3 m, 0.8 rad/s (<= 3.4 m/s)", lambda t: figure_eight(t, omega=0.8), 20.0),
        ("figure-eight a=3 m, 1.5 rad/s (beyond tilt)", figure_eight, 20.0),
    ):
        t, xs = fly(tracker, traj, T)
        ref = np.array([traj(tk).pos for tk in t])
        e = np.linalg.norm(xs[:, :3] - ref, axis=1)[t >= 4.0]
        print(f"{label:<44s} after 4 s: rms {100 * np.sqrt(np.mean(e**2)):6.2f} cm, max {100 * e.max():6.2f} cm")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    n1 = 5_000 if args.quick else 40_000
    params, gains = load_vehicle(), load_gains()
    tracker = FlatnessTracker(params, gains)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"# bench_quadrotor  python {platform.python_version()}  numpy {np.__version__}  "
        f"cpus {os.cpu_count()}  load(1 min) {load:.2f}  best of {args.repeats}"
    )

    def dynamics_only(n: int) -> None:
        x, u = np.zeros(12), [params.hover_thrust, 0.01, -0.01, 0.0]
        for _ in range(n):
            x = rk4_step(x, u, params, H)

    def fixed_ref(n: int) -> None:
        x, ref = np.zeros(12), Reference(pos=[1.0, 2.0, 3.0], yaw=0.5)
        for _ in range(n):
            x = rk4_step(x, tracker.control(x, ref), params, H)

    def moving_ref(n: int) -> None:
        x = np.zeros(12)
        for k in range(n):
            x = rk4_step(x, tracker.control(x, circle(k * H)), params, H)

    def sim_vehicle(n: int) -> None:
        v = SimVehicle(params, gains)
        v.send_reference(Reference(pos=[1.0, 2.0, 3.0]))
        for _ in range(n):
            v.step(H)

    print("\n## single vehicle, 200 Hz physics (steps/s; 1 step = 5 ms of flight)")
    for label, fn in (
        ("rk4_step only (dynamics x4)", dynamics_only),
        ("tracker.control + rk4_step, fixed reference", fixed_ref),
        ("tracker.control + rk4_step, new Reference every step", moving_ref),
        ("SimVehicle.step(5 ms) (no disturbances)", sim_vehicle),
    ):
        rate = best_rate(fn, n1, args.repeats)
        print(f"{label:<56s} {rate:10,.0f} steps/s  ({rate * H:6.1f}x real time)")

    print("\n## batched: control_batch + rk4_step_batch over N vehicles (numpy, one core)")
    print(f"{'N':>6s} {'batch steps/s':>14s} {'vehicle-steps/s':>16s} {'us / vehicle-step':>18s}")
    rng = np.random.default_rng(0)
    for n_veh in (1, 10, 100, 1000):
        X = np.zeros((n_veh, 12))
        X[:, :3] = rng.uniform(-50, 50, (n_veh, 3))
        refs = np.zeros((n_veh, 11))
        refs[:, :3] = X[:, :3] + rng.uniform(-1, 1, (n_veh, 3))

        def batched(n: int, X=X, refs=refs) -> None:
            Y = X
            for _ in range(n):
                Y = rk4_step_batch(Y, tracker.control_batch(Y, refs), params, H)

        steps = max(20, (n1 // 4) // max(1, n_veh // 10))
        rate = best_rate(batched, steps, args.repeats)
        print(f"{n_veh:6d} {rate:14,.0f} {rate * n_veh:16,.0f} {1e6 / (rate * n_veh):18.2f}")

    print("\n## N scalar SimVehicles in one process (loop over vehicles)")
    for n_veh in (10, 100):
        fleet = [SimVehicle(params, gains, x0=[i, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]) for i in range(n_veh)]

        def loop(n: int, fleet=fleet) -> None:
            for _ in range(n):
                for v in fleet:
                    v.step(H)

        steps = max(10, n1 // (4 * n_veh))
        rate = best_rate(loop, steps, args.repeats)
        print(f"{n_veh:6d} vehicles: {rate:10,.0f} fleet steps/s  {rate * n_veh:12,.0f} vehicle-steps/s")

    tracking_quality(tracker)


if __name__ == "__main__":
    main()
