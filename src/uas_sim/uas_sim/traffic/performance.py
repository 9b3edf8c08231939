"""Representative flight performance per emitter category (speeds [m/s], rates [m/s], accelerations [m/s^2]).

Why: scripted flights must have realistic speeds and climb rates for their category (issue 7). Values are
rounded
public figures: C172 POH (Vr 55 kt, Vy 74 kt at ~700 ft/min, approach 65 kt, ground roll ~290 m);
CRJ/business-jet
class (Vr ~130 kt, approach ~130 kt); A320/B737 (Vr ~145 kt, V2+10 ~165 kt, ~2500 ft/min initial climb, Vapp
~135 kt, 250 kt below FL100); B777 class; light twin-engine helicopter (EC135 class, ~110 kt cruise, ~1500
ft/min).
max_speed / max_climb / max_descent are the plausibility limits the tests check trajectories against; they are
not the track manager's rejection limits (TrackerConfig.max_speed is deliberately looser).
"""

from __future__ import annotations

from dataclasses import dataclass

from uas_sim.traffic.track import EmitterCategory

G0 = 9.80665  # standard gravity [m/s^2]


@dataclass(frozen=True)
class Performance:
    """Speeds and rates of one category; every field > 0 (validated)."""

    rotate_speed: float  # Vr: rotation on the takeoff roll [m/s]
    climb_speed: float  # initial climb speed (V2 + margin / Vy) [m/s]
    climb_rate: float  # initial climb rate [m/s]
    cruise_speed: float  # level flight in the terminal area [m/s]
    approach_speed: float  # final approach (Vref + margin) [m/s]
    touchdown_speed: float  # [m/s]
    takeoff_accel: float  # mean longitudinal acceleration on the takeoff roll [m/s^2]
    braking_decel: float  # mean deceleration on the landing roll [m/s^2]
    bank_deg: float  # standard bank angle in turns [deg]
    flare_height: float  # height above the runway where the flare starts [m]
    touchdown_sink: float  # sink rate at touchdown [m/s]
    max_speed: float  # plausibility limit [m/s]
    max_climb: float  # plausibility limit [m/s]
    max_descent: float  # plausibility limit [m/s]

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not value > 0:
                raise ValueError(f"performance.{name}: must be > 0, got {value}")


KT = 0.514444  # knot [m/s]
FPM = 0.00508  # foot per minute [m/s]

PERFORMANCE: dict[EmitterCategory, Performance] = {
    EmitterCategory.LIGHT: Performance(
        rotate_speed=55 * KT,
        climb_speed=74 * KT,
        climb_rate=700 * FPM,
        cruise_speed=100 * KT,
        approach_speed=65 * KT,
        touchdown_speed=55 * KT,
        takeoff_accel=1.4,
        braking_decel=1.8,
        bank_deg=25.0,
        flare_height=4.0,
        touchdown_sink=0.5,
        max_speed=160 * KT,
        max_climb=1000 * FPM,
        max_descent=1200 * FPM,
    ),
    EmitterCategory.SMALL: Performance(
        rotate_speed=125 * KT,
        climb_speed=150 * KT,
        climb_rate=2500 * FPM,
        cruise_speed=220 * KT,
        approach_speed=130 * KT,
        touchdown_speed=120 * KT,
        takeoff_accel=2.3,
        braking_decel=2.5,
        bank_deg=25.0,
        flare_height=9.0,
        touchdown_sink=0.8,
        max_speed=350 * KT,
        max_climb=4000 * FPM,
        max_descent=2500 * FPM,
    ),
    EmitterCategory.LARGE: Performance(
        rotate_speed=145 * KT,
        climb_speed=165 * KT,
        climb_rate=2500 * FPM,
        cruise_speed=250 * KT,
        approach_speed=137 * KT,
        touchdown_speed=130 * KT,
        takeoff_accel=2.0,
        braking_decel=2.0,
        bank_deg=25.0,
        flare_height=9.0,
        touchdown_sink=0.8,
        max_speed=350 * KT,
        max_climb=4000 * FPM,
        max_descent=2500 * FPM,
    ),
    EmitterCategory.HEAVY: Performance(
        rotate_speed=160 * KT,
        climb_speed=175 * KT,
        climb_rate=2000 * FPM,
        cruise_speed=250 * KT,
        approach_speed=145 * KT,
        touchdown_speed=138 * KT,
        takeoff_accel=1.7,
        braking_decel=1.8,
        bank_deg=25.0,
        flare_height=10.0,
        touchdown_sink=0.8,
        max_speed=350 * KT,
        max_climb=3500 * FPM,
        max_descent=2500 * FPM,
    ),
    EmitterCategory.ROTORCRAFT: Performance(
        rotate_speed=1.0,
        climb_speed=60 * KT,
        climb_rate=1000 * FPM,
        cruise_speed=110 * KT,
        approach_speed=60 * KT,
        touchdown_speed=1.0,
        takeoff_accel=1.5,
        braking_decel=1.5,
        bank_deg=20.0,
        flare_height=1.0,
        touchdown_sink=0.3,
        max_speed=150 * KT,
        max_climb=1800 * FPM,
        max_descent=1500 * FPM,
    ),
}


def performance_for(category: EmitterCategory) -> Performance:
    """The table entry for a category; ValueError names the category when there is none."""
    try:
        return PERFORMANCE[category]
    except KeyError:
        raise ValueError(
            f"flight.category: no performance data for {category.name}; use one of {[c.name for c in PERFORMANCE]}"
        ) from None
