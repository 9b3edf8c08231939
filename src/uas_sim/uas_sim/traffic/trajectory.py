"""Sampled truth trajectories of piloted aircraft and the kinematic builder that makes them.

Why sampled: a flight is a chain of phases (roll, rotation, climb, turn, glide, flare, ...). Integrating each
phase
once at construction on a fine grid (dt = 0.1 s) and interpolating at query time keeps every phase simple,
makes
the velocity exactly the derivative of the position (trapezoidal integration of the sampled velocity), and
makes a
query O(log n). Frame ENU, units SI; course is the aviation track angle, degrees clockwise from north.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uas_sim.traffic.performance import G0


@dataclass(frozen=True)
class TruthState:
    """Truth of one aircraft at one time: pos [m] and vel [m/s] ENU, on_ground flag."""

    pos: np.ndarray
    vel: np.ndarray
    on_ground: bool


class Trajectory:
    """Piecewise-linear interpolation of samples t (n,), pos (n, 3), vel (n, 3), on_ground (n,)."""

    def __init__(self, t: np.ndarray, pos: np.ndarray, vel: np.ndarray, on_ground: np.ndarray) -> None:
        if len(t) < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("trajectory.t: needs >= 2 strictly increasing samples")
        self.t, self.pos, self.vel, self.on_ground = t, pos, vel, on_ground.astype(bool)

    @property
    def start(self) -> float:
        return float(self.t[0])

    @property
    def end(self) -> float:
        return float(self.t[-1])

    def state(self, time: float) -> TruthState | None:
        """Interpolated truth at `time` [s]; None outside [start, end] (the aircraft is not in the
        scenario)."""
        if not self.t[0] <= time <= self.t[-1]:
            return None
        k = min(int(np.searchsorted(self.t, time, side="right")) - 1, len(self.t) - 2)
        w = (time - self.t[k]) / (self.t[k + 1] - self.t[k])
        pos = self.pos[k] + w * (self.pos[k + 1] - self.pos[k])
        vel = self.vel[k] + w * (self.vel[k + 1] - self.vel[k])
        return TruthState(pos, vel, bool(self.on_ground[k] and self.on_ground[k + 1]))


class FlightBuilder:
    """Appends kinematic phases to a trajectory; each phase varies speed, course and climb rate linearly in
    time.

    State: position p [m], ground speed v [m/s], course chi [rad from north, clockwise], climb rate vz [m/s].
    Turns are coordinated: course rate = g tan(bank) / v. Vertical rate changes are limited to
    `vertical_accel`.
    """

    def __init__(
        self,
        t0: float,
        pos,
        course_deg: float,
        speed: float = 0.0,
        climb_rate: float = 0.0,
        on_ground: bool = True,
        ground_z: float | None = None,
        dt: float = 0.1,
        vertical_accel: float = 1.0,
    ) -> None:
        self.dt, self.vertical_accel = dt, vertical_accel
        self.t, self.p = t0, np.asarray(pos, dtype=float).copy()
        self.ground_z = float(self.p[2]) if ground_z is None else ground_z
        self.v, self.chi, self.vz, self.on_ground = speed, math.radians(course_deg), climb_rate, on_ground
        self._samples: list[tuple[float, np.ndarray, np.ndarray, bool]] = [(t0, self.p.copy(), self._vel(), on_ground)]

    # -- state --
    def _vel(self) -> np.ndarray:
        return np.array([self.v * math.sin(self.chi), self.v * math.cos(self.chi), self.vz])

    @property
    def course_deg(self) -> float:
        return math.degrees(self.chi) % 360.0

    @property
    def altitude(self) -> float:
        return float(self.p[2])

    # -- the one integrator --
    def phase(
        self,
        duration: float,
        accel: float = 0.0,
        turn_rate: float = 0.0,
        vz_end: float | None = None,
        on_ground: bool | None = None,
    ) -> FlightBuilder:
        """Fly `duration` [s]: speed += accel*t, course += turn_rate*t [rad/s], climb rate -> vz_end linearly.

        A (near-)zero duration changes nothing but the on_ground flag (no instantaneous jumps of speed or
        climb rate).
        """
        if duration < 0 or not math.isfinite(duration):
            raise ValueError(f"flight.phase.duration: must be finite and >= 0, got {duration}")
        ground = self.on_ground if on_ground is None else on_ground
        if duration < 1e-6:
            self.on_ground = ground
            return self
        vz0 = self.vz
        vz1 = vz0 if vz_end is None else vz_end
        n = max(1, math.ceil(duration / self.dt - 1e-9))
        v0, chi0, elapsed = self.v, self.chi, 0.0
        for k in range(1, n + 1):
            step = duration * k / n - elapsed
            vel_prev = self._vel()
            elapsed = duration * k / n
            s = elapsed / duration
            self.v = max(0.0, v0 + accel * elapsed)
            self.chi = chi0 + turn_rate * elapsed
            self.vz = vz0 + (vz1 - vz0) * s
            self.p = self.p + 0.5 * step * (vel_prev + self._vel())
            if ground:
                self.p[2] = self.ground_z
            self.t += step
            self._samples.append((self.t, self.p.copy(), self._vel(), ground))
        self.on_ground = ground
        return self

    # -- phases used by the flight library --
    def lift_off(self) -> FlightBuilder:
        """Leave the ground (vertical take-off); the next phases are airborne."""
        self.on_ground = False
        return self

    def hold(self, duration: float) -> FlightBuilder:
        return self.phase(duration)

    def change_speed(
        self, to_speed: float, accel: float, vz_end: float | None = None, on_ground: bool | None = None
    ) -> FlightBuilder:
        """Accelerate or decelerate at |accel| to `to_speed`."""
        dv = to_speed - self.v
        if dv == 0:
            return self
        return self.phase(abs(dv) / abs(accel), accel=math.copysign(abs(accel), dv), vz_end=vz_end, on_ground=on_ground)

    def straight(self, distance: float) -> FlightBuilder:
        if self.v <= 0:
            raise ValueError("flight.straight: needs a positive speed")
        return self.phase(distance / self.v)

    def turn(self, delta_deg: float, bank_deg: float) -> FlightBuilder:
        """Coordinated turn by delta_deg (positive = right) at the given bank; vz is kept."""
        if self.v <= 0:
            raise ValueError("flight.turn: needs a positive speed")
        rate = G0 * math.tan(math.radians(bank_deg)) / self.v
        return self.phase(abs(math.radians(delta_deg)) / rate, turn_rate=math.copysign(rate, delta_deg))

    def turn_radius(self, bank_deg: float) -> float:
        return self.v**2 / (G0 * math.tan(math.radians(bank_deg)))

    def set_climb_rate(self, vz: float) -> FlightBuilder:
        """Change the climb rate to vz at the builder's vertical acceleration (straight, constant speed)."""
        return self.phase(abs(vz - self.vz) / self.vertical_accel, vz_end=vz)

    def climb_to(self, altitude: float, rate: float, level_off: bool = True) -> FlightBuilder:
        """Climb (rate > 0) or descend (rate < 0) straight to `altitude` [m]; optionally level off exactly
        there."""
        if (altitude - self.altitude) * rate <= 0:
            return self
        self.set_climb_rate(rate)
        margin = rate**2 / (2 * self.vertical_accel) if level_off else 0.0
        remaining = abs(altitude - self.altitude) - margin
        if remaining > 0:
            self.phase(remaining / abs(rate))
        if level_off:
            self.set_climb_rate(0.0)
        return self

    def build(self) -> Trajectory:
        t = np.array([s[0] for s in self._samples])
        return Trajectory(
            t,
            np.array([s[1] for s in self._samples]),
            np.array([s[2] for s in self._samples]),
            np.array([s[3] for s in self._samples]),
        )
