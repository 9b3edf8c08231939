"""Randomized scenarios for the safety campaign (core: no rclpy), reproducible from (seed, index).

Why a generator and not a list of files: the campaign (docs/campaign.md) needs hundreds of different airspaces, and
each must be as valid as a user's file — so the generator writes the scenario *mapping* and hands it to
`scenario.parse_scenario`, which validates it exactly as it validates YAML.

What one scenario holds (ranges in `RandomizeConfig`):
* an area polygon (rotated rectangle, convex blob or L shape) centred 0.8–2 km from the ENU origin, where the GBSAA
  radar sits (its default site; its 250 m minimum range would otherwise blind it over the area);
* 0–4 obstacles (towers: small and tall; hangars: wide and low) inside the area;
* 3–10 agents on the ground inside the area (listed, spaced, clear of obstacles);
* 1–6 piloted aircraft of mixed kinds: departures and approaches (each on its own runway), crossing light
  aircraft, low-level helicopters (most of them radar-only, uncooperative). Each aircraft is built so that it
  passes over an *encounter point* inside the area, at a height near the patrol altitude, at an *encounter time*
  inside the run: the flight is built once with start_time 0, the time it passes the point is looked up on its truth
  trajectory, and start_time is shifted so that it passes at the encounter time. Encounters fall after the agents'
  take-off (`encounter_window`), and approaches and crossers enter the scenario only `appear_lead` seconds before
  their encounter (they "pop up", as low-level traffic does), so the planner's keep-out cannot simply keep the
  agents on the ground: they are airborne when the threat appears. A departure or helicopter may start before
  t = 0 (it is then still on the ground at t = 0). Runways are placed so that no ground roll comes within
  `ground_clearance` of the area (no runway through the patrol area);
* wind within the declared bounds (`RandomizeConfig.wind_*`), passed to the agents' vehicles through the
  scenario's `nodes: {agent: {wind_yaml: ...}}` override (the launcher contract's `wind_yaml`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import yaml
from shapely.affinity import rotate, translate
from shapely.geometry import Point, Polygon, box

from uas_bringup.scenario import Scenario, parse_scenario
from uas_sim.traffic.flights import Runway
from uas_sim.traffic.flights import flight_spec_from_mapping as flight_spec
from uas_sim.traffic.performance import performance_for
from uas_sim.traffic.scenario import build_aircraft
from uas_sim.traffic.track import EmitterCategory

AIRCRAFT_KINDS = ("departure", "approach", "crossing", "helicopter")


@dataclass(frozen=True)
class RandomizeConfig:
    """Ranges of the random scenarios (SI units; (lo, hi) pairs are inclusive uniform ranges)."""

    duration: float = 90.0                               # [s] sim time of one run
    agents: tuple[int, int] = (3, 10)
    aircraft: tuple[int, int] = (1, 6)
    obstacles: tuple[int, int] = (0, 4)
    area_size: tuple[float, float] = (250.0, 600.0)      # [m] characteristic size of the area polygon
    area_offset: tuple[float, float] = (800.0, 2000.0)   # [m] distance of the area centre from the origin (radar)
    sensor_range: tuple[float, float] = (25.0, 50.0)     # [m] corridor width
    patrol_altitude: tuple[float, float] = (20.0, 40.0)  # [m]
    decay_time: tuple[float, float] = (120.0, 300.0)     # [s]
    encounter_window: tuple[float, float] = (45.0, 85.0)  # [s] when aircraft pass their encounter point
    appear_lead: tuple[float, float] = (30.0, 60.0)      # [s] approaches / crossers appear this long before it
    encounter_height: tuple[float, float] = (-25.0, 45.0)  # [m] encounter height relative to the patrol altitude
    min_encounter_height: float = 12.0                   # [m] above ground
    kind_weights: tuple[float, float, float, float] = (0.25, 0.25, 0.25, 0.25)  # AIRCRAFT_KINDS order
    uncooperative_helicopter: float = 0.7                # probability that a helicopter is radar-only
    ground_clearance: float = 250.0                      # [m] ground rolls stay this far from the area
    agent_spacing: float = 15.0                          # [m] minimum distance between agent start points
    wind_steady_max: float = 0.4                         # [m/s^2] horizontal steady wind acceleration bound
    wind_gust_bound_max: float = 0.3                     # [m/s^2] per-axis gust bound
    agent_separation: float = 5.0                        # [m] scenario safety.agent_separation

    def __post_init__(self) -> None:
        pairs = ("agents", "aircraft", "obstacles", "area_size", "area_offset", "sensor_range", "patrol_altitude",
                 "decay_time", "encounter_window", "encounter_height", "appear_lead")
        for name in pairs:
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                raise ValueError(f"randomize.{name}: must be (lo, hi) with lo <= hi, got {(lo, hi)}")
        if self.agents[0] < 1 or self.aircraft[0] < 0 or self.obstacles[0] < 0:
            raise ValueError("randomize.agents/aircraft/obstacles: counts must be >= 1 / >= 0 / >= 0")
        if not self.duration > 0 or self.encounter_window[1] > self.duration:
            raise ValueError(f"randomize.encounter_window: must end within duration ({self.duration} s), "
                             f"got {self.encounter_window}")
        if len(self.kind_weights) != len(AIRCRAFT_KINDS) or min(self.kind_weights) < 0 or sum(self.kind_weights) <= 0:
            raise ValueError(f"randomize.kind_weights: must be {len(AIRCRAFT_KINDS)} weights >= 0, not all 0")
        for name in ("wind_steady_max", "wind_gust_bound_max", "ground_clearance", "agent_spacing"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"randomize.{name}: must be >= 0, got {getattr(self, name)}")


def rng_for(seed: int, index: int) -> np.random.Generator:
    """The one random stream of scenario `index` of campaign `seed` (independent of every other index)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def scenario_seed(seed: int, index: int) -> int:
    """The scenario's own `seed:` field (the nodes derive their streams from it)."""
    return int(np.random.SeedSequence([int(seed), int(index), 1]).generate_state(1)[0] % 2**31)


# ---- geometry -----------------------------------------------------------------------------------------------------
def _area(rng: np.random.Generator, cfg: RandomizeConfig) -> Polygon:
    size = rng.uniform(*cfg.area_size)
    shape = rng.choice(["rectangle", "convex", "l_shape"])
    if shape == "rectangle":
        aspect = rng.uniform(0.5, 1.0)
        poly = box(-size / 2, -size * aspect / 2, size / 2, size * aspect / 2)
    elif shape == "convex":
        ang = np.sort(rng.uniform(0, 2 * np.pi, int(rng.integers(5, 10))))
        rad = rng.uniform(0.35, 0.5, ang.size) * size
        poly = Polygon(np.c_[rad * np.cos(ang), rad * np.sin(ang)]).convex_hull
        if poly.area < 0.25 * size**2:  # degenerate blob: fall back to a square
            poly = box(-size / 2, -size / 2, size / 2, size / 2)
    else:
        notch = rng.uniform(0.3, 0.5) * size
        poly = box(-size / 2, -size / 2, size / 2, size / 2).difference(
            box(size / 2 - notch, size / 2 - notch, size / 2 + 1, size / 2 + 1))
    poly = rotate(poly, rng.uniform(0, 180), origin=(0, 0))
    bearing, dist = rng.uniform(0, 2 * np.pi), rng.uniform(*cfg.area_offset)
    poly = translate(poly, dist * math.sin(bearing), dist * math.cos(bearing))
    return Polygon(np.round(np.asarray(poly.exterior.coords)[:-1], 1))


def _obstacles(rng: np.random.Generator, cfg: RandomizeConfig, area: Polygon) -> list[dict]:
    inner = area.buffer(-25.0)
    out: list[dict] = []
    taken: list[Polygon] = []
    for k in range(int(rng.integers(cfg.obstacles[0], cfg.obstacles[1] + 1))):
        for _ in range(50):
            tower = rng.random() < 0.5
            w, d = (rng.uniform(8, 20), rng.uniform(8, 20)) if tower else (rng.uniform(30, 80), rng.uniform(20, 45))
            c = _random_point(rng, inner)
            if c is None:
                break
            fp = rotate(box(c.x - w / 2, c.y - d / 2, c.x + w / 2, c.y + d / 2), rng.uniform(0, 90), origin=c)
            if not inner.contains(fp) or any(fp.distance(t) < 20.0 for t in taken):
                continue
            taken.append(fp)
            height = rng.uniform(30, 70) if tower else rng.uniform(10, 20)
            out.append({"name": f"{'tower' if tower else 'hangar'}_{k}", "kind": "tower" if tower else "hangar",
                        "footprint": np.round(np.asarray(fp.exterior.coords)[:-1], 1).tolist(),
                        "height": round(float(height), 1)})
            break
    return out


def _random_point(rng: np.random.Generator, region: Polygon, tries: int = 200) -> Point | None:
    if region.is_empty:
        return None
    x0, y0, x1, y1 = region.bounds
    for _ in range(tries):
        p = Point(rng.uniform(x0, x1), rng.uniform(y0, y1))
        if region.contains(p):
            return p
    return None


def _agents(rng: np.random.Generator, cfg: RandomizeConfig, area: Polygon, obstacles: list[dict]) -> list[dict]:
    free = area.buffer(-10.0)
    for o in obstacles:
        free = free.difference(Polygon(o["footprint"]).buffer(20.0))
    n = int(rng.integers(cfg.agents[0], cfg.agents[1] + 1))
    starts: list[Point] = []
    for _ in range(100 * n):
        if len(starts) == n:
            break
        p = _random_point(rng, free)
        if p is not None and all(p.distance(q) >= cfg.agent_spacing for q in starts):
            starts.append(p)
    return [{"id": i, "start": [round(p.x, 1), round(p.y, 1), 0.0]} for i, p in enumerate(starts)]


# ---- traffic ------------------------------------------------------------------------------------------------------
def _unit(course_deg: float) -> np.ndarray:
    c = math.radians(course_deg)
    return np.array([math.sin(c), math.cos(c)])


def _passing_index(pos: np.ndarray, target: np.ndarray) -> int:
    """Sample of a trajectory where the aircraft passes the encounter point: the horizontally closest one."""
    return int(np.argmin(np.hypot(pos[:, 0] - target[0], pos[:, 1] - target[1])))


def _lead(rng: np.random.Generator, cfg: RandomizeConfig, t_enc: float) -> float:
    """How long before its encounter an aircraft enters the scenario (never before t = 0)."""
    return float(rng.uniform(cfg.appear_lead[0], max(cfg.appear_lead[0], min(cfg.appear_lead[1], t_enc))))


def _flight(rng: np.random.Generator, cfg: RandomizeConfig, kind: str, k: int, target: np.ndarray, height: float,
            t_enc: float, icao: int) -> tuple[dict, dict | None]:
    """(flight mapping, runway mapping or None) passing over `target` at `height` at time `t_enc`."""
    course = round(float(rng.uniform(0, 360)), 1)
    if kind in ("departure", "approach"):
        category = str(rng.choice(["light", "small", "large"], p=[0.5, 0.3, 0.2]))
        spec: dict = {"kind": kind, "runway": f"R{k}", "category": category, "icao": icao,
                      "callsign": f"RND{k}{icao % 100:02d}"}
        if kind == "approach":
            glide = math.tan(math.radians(3.0))
            speed = performance_for(EmitterCategory[category.upper()]).approach_speed
            spec["final_distance"] = round(float(height / glide + _lead(rng, cfg, t_enc) * speed), 0)
        else:
            spec["exit_distance"] = 4000.0
        runway = {"name": f"R{k}", "threshold": [0.0, 0.0, 0.0], "course_deg": course, "length": 2500.0}
        traj = _trajectory(spec, runway)
        # the point of the flight path at the encounter height (climbing through it, or descending through it)
        z = traj.pos[:, 2]
        idx = np.flatnonzero(z >= height) if kind == "departure" else np.flatnonzero((z <= height) & (traj.t > 0))
        i = int(idx[0]) if idx.size else int(np.argmin(np.abs(z - height)))
        offset = traj.pos[i, :2]
        runway["threshold"] = [round(float(target[0] - offset[0]), 1), round(float(target[1] - offset[1]), 1), 0.0]
        spec["start_time"] = round(float(t_enc - traj.t[i]), 2)
        return spec, runway
    if kind == "crossing":
        category = str(rng.choice(["light", "small"], p=[0.8, 0.2]))
        speed = performance_for(EmitterCategory[category.upper()]).cruise_speed
        lead = _lead(rng, cfg, t_enc)
        start = target - lead * speed * _unit(course)
        spec = {"kind": "crossing", "category": category, "icao": icao, "callsign": f"RND{k}{icao % 100:02d}",
                "start": [round(float(start[0]), 1), round(float(start[1]), 1), round(float(height), 1)],
                "course_deg": course, "duration": lead + 60.0, "start_time": round(t_enc - lead, 2)}
        return spec, None
    cooperative = bool(rng.random() >= cfg.uncooperative_helicopter)
    dist = rng.uniform(1000, 1800)
    start = target - dist * _unit(course)
    beyond = target + rng.uniform(1500, 2500) * _unit(course + rng.uniform(-25, 25))
    spec = {"kind": "helicopter", "category": "rotorcraft", "cooperative": cooperative,
            "start": [round(float(start[0]), 1), round(float(start[1]), 1), 0.0],
            "waypoints": [[round(float(target[0]), 1), round(float(target[1]), 1)],
                          [round(float(beyond[0]), 1), round(float(beyond[1]), 1)]],
            "height": round(float(height), 1)}
    if cooperative:
        spec.update(icao=icao, callsign=f"HEL{k}{icao % 100:02d}")
    traj = _trajectory(spec, None)
    i = _passing_index(traj.pos, target)
    spec["start_time"] = round(float(t_enc - traj.t[i]), 2)
    return spec, None


def _trajectory(spec: dict, runway: dict | None):
    runways = {} if runway is None else {runway["name"]: Runway(runway["name"], tuple(runway["threshold"]),
                                                                runway["course_deg"], runway["length"])}
    return build_aircraft([flight_spec({**spec, "start_time": spec.get("start_time", 0.0)})], runways)[0].trajectory


def _ground_clear(spec: dict, runway: dict | None, area: Polygon, clearance: float) -> bool:
    """No ground roll (or helicopter ground time) within `clearance` of the area."""
    traj = _trajectory(spec, runway)
    ground = traj.pos[traj.on_ground]
    if ground.size == 0:
        return True
    ground = ground[:: max(1, len(ground) // 200)]
    return min(area.distance(Point(p[0], p[1])) for p in ground) >= clearance


def _traffic(rng: np.random.Generator, cfg: RandomizeConfig, area: Polygon, patrol_altitude: float
             ) -> tuple[list[dict], list[dict]]:
    flights, runways = [], []
    icaos = rng.choice(np.arange(0x100000, 0xEFFFFF), size=cfg.aircraft[1] + 1, replace=False)
    weights = np.asarray(cfg.kind_weights, float) / sum(cfg.kind_weights)
    inner = area.buffer(-0.1 * math.sqrt(area.area))
    for k in range(int(rng.integers(cfg.aircraft[0], cfg.aircraft[1] + 1))):
        kind = str(rng.choice(AIRCRAFT_KINDS, p=weights))
        for attempt in range(20):
            p = _random_point(rng, inner if not inner.is_empty else area)
            if p is None:
                raise ValueError("randomize: the area has no interior point")
            height = max(cfg.min_encounter_height, patrol_altitude + rng.uniform(*cfg.encounter_height))
            t_enc = rng.uniform(*cfg.encounter_window)
            spec, runway = _flight(rng, cfg, kind if attempt < 15 else "crossing", k, np.array([p.x, p.y]), height,
                                   t_enc, int(icaos[k]))
            if _ground_clear(spec, runway, area, cfg.ground_clearance):
                flights.append(spec)
                if runway is not None:
                    runways.append(runway)
                break
    return flights, runways


def _wind(rng: np.random.Generator, cfg: RandomizeConfig) -> dict:
    steady = rng.uniform(0, cfg.wind_steady_max)
    direction = rng.uniform(0, 2 * np.pi)
    gust_bound = rng.uniform(0, cfg.wind_gust_bound_max)
    return {"wind": {"steady": [round(steady * math.cos(direction), 3), round(steady * math.sin(direction), 3), 0.0],
                     "gust_sigma": round(gust_bound / 2.5, 3), "gust_time_constant": round(rng.uniform(1, 5), 2),
                     "gust_bound": round(gust_bound, 3)}}


def random_scenario_data(seed: int, index: int, config: RandomizeConfig | None = None) -> dict:
    """The scenario mapping (what a YAML file would hold) of scenario `index` of campaign `seed`."""
    cfg = config or RandomizeConfig()
    rng = rng_for(seed, index)
    area = _area(rng, cfg)
    obstacles = _obstacles(rng, cfg, area)
    agents = _agents(rng, cfg, area, obstacles)
    patrol_altitude = round(float(rng.uniform(*cfg.patrol_altitude)), 1)
    extent = max(area.bounds[2] - area.bounds[0], area.bounds[3] - area.bounds[1])
    sensor_range = round(float(min(rng.uniform(*cfg.sensor_range), extent / 2)), 1)
    flights, runways = _traffic(rng, cfg, area, patrol_altitude)
    wind = _wind(rng, cfg)
    return {
        "schema_version": 1,
        "name": f"random-{seed}-{index}",
        "description": f"campaign seed {seed}, run {index}: {len(agents)} agents, {len(flights)} aircraft, "
                       f"{len(obstacles)} obstacles",
        "origin": {"lat": 52.46, "lon": 5.52, "alt": 0.0},
        "duration": cfg.duration,
        "seed": scenario_seed(seed, index),
        "area": {"polygon": [list(map(float, p)) for p in area.exterior.coords[:-1]], "obstacles": obstacles,
                 "sensor_range": sensor_range, "orientation_deg": round(float(rng.uniform(0, 180)), 1),
                 "decay_time": round(float(rng.uniform(*cfg.decay_time)), 0), "patrol_altitude": patrol_altitude},
        "agents": {"vehicle": "hummingbird", "backend": "sim", "list": agents},
        "traffic": {"runways": runways, "flights": flights},
        "safety": {"agent_separation": cfg.agent_separation, "uncertified": True},
        "nodes": {"agent": {"wind_yaml": yaml.safe_dump(wind)}},
    }


def random_scenario(seed: int, index: int, config: RandomizeConfig | None = None) -> Scenario:
    """Scenario `index` of campaign `seed`, validated by `parse_scenario` like a user's file."""
    return parse_scenario(random_scenario_data(seed, index, config), source=f"random:{seed}:{index}")

