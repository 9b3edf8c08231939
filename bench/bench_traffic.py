"""Benchmark: how many aircraft the traffic node sustains (target: 500 aircraft at 2 Hz without falling behind).

Prints figures, asserts nothing. Scenario: N aircraft (80 % cooperative) crossing a 50 km x 50 km area at random
headings, speeds and altitudes, seen by the ADS-B model (~1.6 Hz each) and one GBSAA radar (4 s scan) at the
centre; the traffic service (sources + track manager) ticks at RATE Hz for DURATION s of sim time, and each tick's
tracks go through the node's message conversion (TrafficTracks every tick, markers at 1 Hz) and CDR
serialisation (what publishing
costs, without DDS). "Falls behind" = a tick takes longer than the tick period.

Run: .venv/bin/python bench/bench_traffic.py [--aircraft 500] [--rate 2] [--duration 60]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from uas_sim.geodesy import LocalTangentPlane
from uas_sim.traffic.config import TrafficConfig
from uas_sim.traffic.flights import FlightSpec
from uas_sim.traffic.radar_model import RadarConfig
from uas_sim.traffic.service import TrafficService
from uas_sim.traffic.track import EmitterCategory


def crossing_flights(n: int, duration: float, seed: int = 0) -> tuple[FlightSpec, ...]:
    rng = np.random.default_rng(seed)
    specs = []
    for k in range(n):
        coop = rng.random() < 0.8
        specs.append(
            FlightSpec(
                kind="crossing",
                category=EmitterCategory.LIGHT,
                icao=0x100000 + k if coop else None,
                callsign=f"B{k:04d}" if coop else "",
                cooperative=coop,
                start=(rng.uniform(-25000, 25000), rng.uniform(-25000, 25000), rng.uniform(300, 3000)),
                course_deg=rng.uniform(0, 360),
                duration=duration + 5.0,
            )
        )
    return tuple(specs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aircraft", type=int, default=500)
    ap.add_argument("--rate", type=float, default=2.0)
    ap.add_argument("--duration", type=float, default=60.0)
    args = ap.parse_args()

    t_build = time.perf_counter()
    cfg = TrafficConfig(
        origin=LocalTangentPlane(47.46, 8.55, 430.0),
        flights=crossing_flights(args.aircraft, args.duration),
        radar=RadarConfig(site=(0.0, 0.0, 10.0), range_max=40000.0),
        publish_rate=args.rate,
    )
    service = TrafficService(cfg)
    t_build = time.perf_counter() - t_build
    try:
        from rclpy.serialization import serialize_message

        from uas_sim.traffic import conversions
    except ImportError:  # core-only environment: measure the service alone
        conversions = None

    period = 1.0 / args.rate
    core, publish, n_tracks, n_reports = [], [], [], 0
    cpu0 = time.process_time()
    for k in range(1, round(args.duration * args.rate) + 1):
        now = k * period
        t0 = time.perf_counter()
        before = service.counters["reports"]
        tracks = service.tick(now)
        t1 = time.perf_counter()
        if conversions is not None:
            stamp = conversions.time_msg(now)
            serialize_message(conversions.tracks_to_msg(tracks, stamp))
            if k % round(args.rate) == 0:  # the node publishes markers at 1 Hz
                serialize_message(conversions.tracks_to_markers(tracks, stamp))
        t2 = time.perf_counter()
        core.append(t1 - t0)
        publish.append(t2 - t1)
        n_tracks.append(len(tracks))
        n_reports += service.counters["reports"] - before
    cpu_per_tick = (time.process_time() - cpu0) / len(core)  # this process only: independent of other load
    core, publish = np.array(core), np.array(publish)
    total = core + publish
    steady = slice(len(total) // 4, None)  # after every radar-only track is confirmed
    print(f"aircraft {args.aircraft}, rate {args.rate} Hz, {args.duration} s sim, flights built in {t_build:.2f} s")
    print(
        f"tracks per tick (steady): mean {np.mean(n_tracks[steady]):.0f}, reports per tick {n_reports / len(total):.0f}"
    )
    for name, arr in (("service tick", core), ("convert+serialize", publish), ("total per tick", total)):
        print(
            f"{name:>18}: mean {1e3 * arr.mean():7.1f} ms  p95 {1e3 * np.percentile(arr, 95):7.1f} ms  "
            f"max {1e3 * arr.max():7.1f} ms"
        )
    utilisation = total[steady].mean() / period
    print(
        f"tick period {1e3 * period:.0f} ms -> utilisation {100 * utilisation:.0f} %, "
        f"ticks over the period: {int(np.sum(total > period))} of {len(total)}"
    )
    print(
        f"sustained: {np.mean(n_tracks[steady]) / total[steady].mean():.0f} tracks/s "
        f"(needed: {args.aircraft * args.rate:.0f} tracks/s); "
        f"max aircraft at {args.rate} Hz ~ {args.aircraft / utilisation:.0f}"
    )
    print(
        f"CPU time per tick {1e3 * cpu_per_tick:.1f} ms -> CPU utilisation {100 * cpu_per_tick / period:.0f} % "
        f"(wall figures above include time the shared machine gave to other processes; "
        f"load average {os.getloadavg()[0]:.1f})"
    )
    rej = service.diagnostics()["tracker_rejected"]
    print(f"tracker: created {service.tracker.created}, dropped {service.tracker.dropped}, rejected {rej or 0}")
    service.close()


if __name__ == "__main__":
    main()
