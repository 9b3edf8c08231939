"""The flight library: runway departures, approaches, traffic-pattern circuits, crossers, low-level
helicopters.

Each function turns a FlightSpec into a truth Trajectory using the category's Performance (performance.py).
The
geometry follows standard procedures: take-off roll to Vr, rotation, transition to the initial climb; final
approach on a glide slope (3 deg) to an aim point ~300 m past the threshold, flare from flare_height to the
touchdown sink rate, landing roll to taxi speed; rectangular circuit (crosswind at ~500 ft, downwind at ~1000
ft,
descent from abeam the threshold, base leg sized so the final turn rolls out on the centreline).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from uas_sim.traffic.performance import Performance, performance_for
from uas_sim.traffic.track import EmitterCategory
from uas_sim.traffic.trajectory import FlightBuilder, Trajectory

ROTATION_S = 3.0  # time between Vr and lift-off [s]
TAXI_SPEED = 10.0  # speed at which a landing aircraft vacates the runway [m/s]
LINEUP_S = 5.0  # time lined up on the runway before the roll [s]
TOUCH_AND_GO_ROLL_S = 6.0  # time on the wheels during a touch-and-go [s]


@dataclass(frozen=True)
class Runway:
    """A runway direction: threshold (ENU [m], z = elevation), course [deg clockwise from north], length
    [m]."""

    name: str
    threshold: tuple[float, float, float]
    course_deg: float
    length: float

    def __post_init__(self) -> None:
        if len(self.threshold) != 3 or not all(math.isfinite(v) for v in self.threshold):
            raise ValueError(f"runway.{self.name}.threshold: must be 3 finite numbers, got {self.threshold}")
        if not self.length > 0:
            raise ValueError(f"runway.{self.name}.length: must be > 0, got {self.length}")

    @property
    def direction(self) -> np.ndarray:
        c = math.radians(self.course_deg)
        return np.array([math.sin(c), math.cos(c), 0.0])

    @property
    def right(self) -> np.ndarray:
        c = math.radians(self.course_deg)
        return np.array([math.cos(c), -math.sin(c), 0.0])

    @property
    def elevation(self) -> float:
        return float(self.threshold[2])

    def point(self, along: float, lateral: float = 0.0, height: float = 0.0) -> np.ndarray:
        """ENU point `along` the centreline from the threshold, `lateral` to the right, `height` above it."""
        return np.asarray(self.threshold, float) + along * self.direction + lateral * self.right + [0, 0, height]


@dataclass(frozen=True)
class FlightSpec:
    """One scripted flight. Fields not used by its kind keep their defaults (see docs/traffic.md for each
    kind)."""

    kind: str
    start_time: float = 0.0
    category: EmitterCategory = EmitterCategory.LIGHT
    icao: int | None = None
    callsign: str = ""
    cooperative: bool = True
    runway: str = ""
    climb_height: float = 900.0  # departure: level-off height above the runway [m]
    exit_distance: float = 6000.0  # departure: level flight after the climb [m]
    final_distance: float = 8000.0  # approach: start distance from the aim point [m]; pattern: final length
    glide_deg: float = 3.0
    aim_distance: float = 300.0  # glide-slope aim point past the threshold [m]
    circuits: int = 1
    pattern_height: float = 300.0  # [m] above the runway (1000 ft)
    left_hand: bool = True
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)  # crossing / helicopter start (ENU [m])
    course_deg: float = 0.0  # crossing course
    duration: float = 600.0  # crossing duration [s]
    waypoints: tuple[tuple[float, float], ...] = field(default_factory=tuple)  # helicopter (E, N) [m]
    height: float = 150.0  # helicopter cruise height above its start [m] (500 ft)

    def __post_init__(self) -> None:
        if self.kind not in FLIGHT_KINDS:
            raise ValueError(f"flight.kind: must be one of {sorted(FLIGHT_KINDS)}, got {self.kind!r}")
        if self.icao is not None and not 0 <= self.icao < 2**24:
            raise ValueError(f"flight.icao: must be a 24-bit address, got {self.icao}")
        if not 0.5 <= self.glide_deg <= 6.0:
            raise ValueError(f"flight.glide_deg: must be in [0.5, 6], got {self.glide_deg}")
        if self.circuits < 1:
            raise ValueError(f"flight.circuits: must be >= 1, got {self.circuits}")
        if self.kind == "helicopter" and len(self.waypoints) < 1:
            raise ValueError("flight.waypoints: a helicopter needs at least one waypoint")


def _builder_accel(perf: Performance) -> float:
    """Vertical acceleration used for climb-rate changes: ~0.1 g light aircraft, ~0.15 g jets."""
    return 1.0 if perf.climb_rate < 5.0 else 1.5


def _takeoff(b: FlightBuilder, perf: Performance) -> None:
    """Take-off roll to Vr, rotation on the wheels, lift-off and transition to the initial climb."""
    b.change_speed(perf.rotate_speed, perf.takeoff_accel, on_ground=True)
    b.phase(ROTATION_S, accel=perf.takeoff_accel)
    t_tr = perf.climb_rate / b.vertical_accel
    b.phase(t_tr, accel=(perf.climb_speed - b.v) / t_tr, vz_end=perf.climb_rate, on_ground=False)


def _final_and_landing(b: FlightBuilder, perf: Performance, rwy: Runway, spec: FlightSpec, full_stop: bool) -> None:
    """From a point on the extended centreline: glide to the aim point, flare, touch down, roll."""
    aim = rwy.point(spec.aim_distance)
    distance = float(np.dot(aim - b.p, rwy.direction))
    height = b.altitude - rwy.elevation
    b.set_climb_rate(-b.v * height / max(distance, 1.0))  # on the slope through the aim point
    glide_vz = b.vz
    b.phase(max(0.0, (b.altitude - rwy.elevation - perf.flare_height) / -glide_vz))
    t_flare = 2.0 * (b.altitude - rwy.elevation) / (-glide_vz + perf.touchdown_sink)
    b.phase(t_flare, accel=(perf.touchdown_speed - b.v) / t_flare, vz_end=-perf.touchdown_sink)
    b.vz = 0.0
    if full_stop:
        b.change_speed(TAXI_SPEED, perf.braking_decel, on_ground=True)
    else:
        b.phase(TOUCH_AND_GO_ROLL_S, accel=-0.5 * perf.braking_decel, on_ground=True)


def departure(spec: FlightSpec, runways: dict[str, Runway]) -> Trajectory:
    """Line up, take off, climb straight out to climb_height, level off, fly exit_distance."""
    perf, rwy = performance_for(spec.category), _runway(spec, runways)
    b = FlightBuilder(spec.start_time, rwy.point(0.0), rwy.course_deg, vertical_accel=_builder_accel(perf))
    b.hold(LINEUP_S)
    _takeoff(b, perf)
    b.climb_to(rwy.elevation + spec.climb_height, perf.climb_rate)
    b.straight(spec.exit_distance)
    return b.build()


def approach(spec: FlightSpec, runways: dict[str, Runway]) -> Trajectory:
    """Final approach from final_distance on the glide slope, flare, landing roll to taxi speed."""
    perf, rwy = performance_for(spec.category), _runway(spec, runways)
    slope = math.tan(math.radians(spec.glide_deg))
    start = rwy.point(spec.aim_distance - spec.final_distance, height=spec.final_distance * slope)
    b = FlightBuilder(
        spec.start_time,
        start,
        rwy.course_deg,
        perf.approach_speed,
        -perf.approach_speed * slope,
        on_ground=False,
        ground_z=rwy.elevation,
        vertical_accel=_builder_accel(perf),
    )
    _final_and_landing(b, perf, rwy, spec, full_stop=True)
    return b.build()


def pattern(spec: FlightSpec, runways: dict[str, Runway]) -> Trajectory:
    """`circuits` rectangular circuits (touch-and-go between them, full stop after the last one)."""
    perf, rwy = performance_for(spec.category), _runway(spec, runways)
    turn = -90.0 if spec.left_hand else 90.0
    slope = math.tan(math.radians(spec.glide_deg))
    b = FlightBuilder(spec.start_time, rwy.point(0.0), rwy.course_deg, vertical_accel=_builder_accel(perf))
    b.hold(LINEUP_S)
    for k in range(spec.circuits):
        _takeoff(b, perf)
        b.climb_to(rwy.elevation + 0.5 * spec.pattern_height, perf.climb_rate, level_off=False)
        b.turn(turn, perf.bank_deg)  # crosswind
        b.climb_to(rwy.elevation + spec.pattern_height, perf.climb_rate)
        b.turn(turn, perf.bank_deg)  # downwind
        b.change_speed(perf.approach_speed, 0.5)
        abeam = float(np.dot(b.p - rwy.point(0.0), rwy.direction))
        if abeam > 0:
            b.straight(abeam)
        extension = max(0.0, spec.final_distance - spec.aim_distance)
        radius = b.turn_radius(perf.bank_deg)
        base_leg = max(0.0, abs(float(np.dot(b.p - rwy.point(0.0), rwy.right))) - 2.0 * radius)
        path = extension + math.pi * radius + base_leg
        height_at_final = spec.final_distance * slope
        b.set_climb_rate(-(b.altitude - rwy.elevation - height_at_final) * b.v / path)
        b.straight(extension)
        b.turn(turn, perf.bank_deg)  # base
        b.straight(base_leg)
        b.turn(turn, perf.bank_deg)  # final
        _final_and_landing(b, perf, rwy, spec, full_stop=k == spec.circuits - 1)
    return b.build()


def crossing(spec: FlightSpec, runways: dict[str, Runway]) -> Trajectory:
    """Level straight flight at cruise speed through the area (e.g. a light aircraft crossing the zone)."""
    perf = performance_for(spec.category)
    b = FlightBuilder(spec.start_time, spec.start, spec.course_deg, perf.cruise_speed, on_ground=False)
    b.phase(spec.duration)
    return b.build()


def helicopter(spec: FlightSpec, runways: dict[str, Runway]) -> Trajectory:
    """Lift off vertically, climb to `height`, transit the waypoints low-level, decelerate, land at the last
    one."""
    perf = performance_for(spec.category)
    start = np.asarray(spec.start, float)
    first = np.array([*spec.waypoints[0], start[2]])
    b = FlightBuilder(spec.start_time, start, _bearing_deg(start, first), vertical_accel=1.0)
    b.hold(LINEUP_S).lift_off()
    b.climb_to(start[2] + spec.height, perf.climb_rate)
    b.change_speed(perf.cruise_speed, perf.takeoff_accel)
    for k, (e, n) in enumerate(spec.waypoints):
        target = np.array([e, n, b.altitude])
        for _ in range(3):  # turn toward the target; repeat because the turn itself displaces the aircraft
            delta = (_bearing_deg(b.p, target) - b.course_deg + 180.0) % 360.0 - 180.0
            if abs(delta) > 0.01:
                b.turn(delta, perf.bank_deg)
        remaining = float(np.hypot(*(target - b.p)[:2]))
        if k == len(spec.waypoints) - 1:
            stop = b.v**2 / (2.0 * perf.braking_decel)
            b.straight(max(0.0, remaining - stop))
            b.change_speed(0.0, perf.braking_decel)
        else:
            b.straight(remaining)
    b.climb_to(start[2] + 1.0, -perf.max_descent * 0.5)
    b.phase(2.0, vz_end=-1.0)
    b.vz = 0.0
    b.phase(LINEUP_S, on_ground=True)
    return b.build()


def _bearing_deg(frm, to) -> float:
    d = np.asarray(to, float) - np.asarray(frm, float)
    return math.degrees(math.atan2(d[0], d[1])) % 360.0


def _runway(spec: FlightSpec, runways: dict[str, Runway]) -> Runway:
    try:
        return runways[spec.runway]
    except KeyError:
        raise ValueError(f"flight.runway: unknown runway {spec.runway!r}; known {sorted(runways)}") from None


FLIGHT_KINDS: dict[str, Callable[[FlightSpec, dict[str, Runway]], Trajectory]] = {
    "departure": departure,
    "approach": approach,
    "pattern": pattern,
    "crossing": crossing,
    "helicopter": helicopter,
}


def load_runways(items: Sequence[object], name: str = "runways") -> tuple[Runway, ...]:
    """Runways from mappings {name, threshold: [x, y, z], course_deg, length} (flights_yaml's or a scenario's
    `runways`, the agents' runways_yaml); ValueError names the item and the field, e.g. "runways[0].length: missing"."""
    out = []
    for k, item in enumerate(items):
        if not isinstance(item, dict):
            raise ValueError(f"{name}[{k}]: must be a mapping {{name, threshold, course_deg, length}}, got {item!r}")
        try:
            out.append(Runway(str(item["name"]), tuple(float(v) for v in item["threshold"]),
                              float(item["course_deg"]), float(item["length"])))
        except KeyError as e:
            raise ValueError(f"{name}[{k}].{e.args[0]}: missing") from None
        except (TypeError, ValueError) as e:
            raise ValueError(f"{name}[{k}]: {e}") from None
    return tuple(out)


def flight_spec_from_mapping(spec: dict) -> FlightSpec:
    """A FlightSpec from its YAML mapping: category by name (case-insensitive), lists -> tuples for points."""
    if not isinstance(spec, dict):
        raise ValueError(f"flight: must be a mapping, got {type(spec).__name__}")
    unknown = sorted(set(spec) - set(FlightSpec.__dataclass_fields__))
    if unknown:
        raise ValueError(f"flight.{unknown[0]}: unknown key")
    kwargs = dict(spec)
    if "category" in kwargs:
        name = str(kwargs["category"]).upper()
        if name not in EmitterCategory.__members__:
            raise ValueError(f"flight.category: must be one of {list(EmitterCategory.__members__)}, got {name!r}")
        kwargs["category"] = EmitterCategory[name]
    try:
        if "start" in kwargs:
            kwargs["start"] = tuple(float(v) for v in kwargs["start"])
        if "waypoints" in kwargs:
            kwargs["waypoints"] = tuple(tuple(float(v) for v in p) for p in kwargs["waypoints"])
    except (TypeError, ValueError):
        raise ValueError("flight.start/waypoints: must be lists of numbers") from None
    return FlightSpec(**kwargs)


def build_flights(specs: Sequence[FlightSpec], runways: dict[str, Runway]) -> list[Trajectory]:
    return [FLIGHT_KINDS[s.kind](s, runways) for s in specs]
