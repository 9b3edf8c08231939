"""Gradient descent on J_a → the reference (p, v, a, ψ, ψ̇) for the flatness PD tracker, inside the envelope.

Seed paper: "Descending the gradient of this sum gives the controller a tendency to 'roll downhill'" and
"The potential function receives information about flight envelope and velocity from separate, hardware-specific
models." The descent direction gives a desired velocity v_des = −η ∇J_a (built by the agent); this module shapes it
into a reference the vehicle can fly:

1. velocity limit: ‖v‖ ≤ max_speed (scaled down in degraded operation), −max_descent_rate ≤ v_z ≤ max_climb_rate;
2. acceleration limit: a = (v_lim − v_ref)/τ clipped to ‖a‖ ≤ max_accel (``urgent``: τ → dt, i.e. the maximum
   available acceleration, used by EMERGENCY_AVOID);
3. integration v_ref += a dt, p_ref += v_ref dt, and a leash keeping p_ref within ``leash`` of the vehicle so the
   reference never runs away from a vehicle that cannot follow (wind, saturation);
4. yaw follows the horizontal direction of travel at a bounded rate.
The velocity-limit set (ball ∩ slab) is convex and v_ref moves towards a point of it by a fraction ≤ 1, so the
reference velocity stays inside the envelope at every step.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from uas_controller.config import DescentConfig
from uas_sim.tracking import Reference


class Envelope(Protocol):
    """The flight-envelope fields of ``uas_sim.vehicle_params.VehicleParams`` (SI units)."""

    max_speed: float
    max_accel: float
    max_climb_rate: float
    max_descent_rate: float


def limit_velocity(v: np.ndarray, envelope: Envelope, speed_scale: float = 1.0) -> np.ndarray:
    """Project a desired velocity into the envelope: scale to ‖v‖ ≤ max_speed·scale, then clamp v_z."""
    v = np.asarray(v, dtype=float)
    vmax = envelope.max_speed * speed_scale
    n = float(np.linalg.norm(v))
    out = v * (vmax / n) if n > vmax else v.copy()
    out[2] = min(max(out[2], -envelope.max_descent_rate * speed_scale), envelope.max_climb_rate * speed_scale)
    return out


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class ReferenceGenerator:
    """Stateful shaping of desired velocities into a flyable reference (one per agent)."""

    def __init__(self, config: DescentConfig, envelope: Envelope) -> None:
        self.config = config
        self.envelope = envelope
        self.pos = np.zeros(3)
        self.vel = np.zeros(3)
        self.acc = np.zeros(3)
        self.yaw = 0.0
        self.yaw_rate = 0.0

    def reset(self, pos: np.ndarray, vel: np.ndarray, yaw: float) -> None:
        """Start the reference at the vehicle's state (startup, or after the vehicle was flown by someone else)."""
        self.pos = np.asarray(pos, dtype=float).copy()
        self.vel = limit_velocity(np.asarray(vel, dtype=float), self.envelope)
        self.acc = np.zeros(3)
        self.yaw = float(yaw)
        self.yaw_rate = 0.0

    def step(self, dt: float, vehicle_pos: np.ndarray, v_des: np.ndarray, speed_scale: float = 1.0,
             urgent: bool = False) -> Reference:
        """Advance the reference by ``dt`` towards the desired velocity and return it."""
        env, cfg = self.envelope, self.config
        v_lim = limit_velocity(v_des, env, speed_scale)
        tau = dt if urgent else max(cfg.velocity_time_constant, dt)
        acc = (v_lim - self.vel) / tau
        n = float(np.linalg.norm(acc))
        if n > env.max_accel:
            acc *= env.max_accel / n
        self.acc = acc
        self.vel = self.vel + acc * dt
        self.pos = self.pos + self.vel * dt
        offset = self.pos - np.asarray(vehicle_pos, dtype=float)
        dist = float(np.linalg.norm(offset))
        if dist > cfg.leash:
            self.pos = np.asarray(vehicle_pos, dtype=float) + offset * (cfg.leash / dist)
        self._step_yaw(dt)
        return self.reference()

    def hold(self, pos: np.ndarray) -> Reference:
        """A stationary reference at ``pos`` (on the ground, or motors idle); yaw kept."""
        self.pos = np.asarray(pos, dtype=float).copy()
        self.vel = np.zeros(3)
        self.acc = np.zeros(3)
        self.yaw_rate = 0.0
        return self.reference()

    def _step_yaw(self, dt: float) -> None:
        cfg = self.config
        if math.hypot(self.vel[0], self.vel[1]) < cfg.yaw_min_speed:
            self.yaw_rate = 0.0
            return
        error = _wrap(math.atan2(self.vel[1], self.vel[0]) - self.yaw)
        self.yaw_rate = min(max(error / max(dt, 1e-6), -cfg.yaw_rate_max), cfg.yaw_rate_max)
        self.yaw = _wrap(self.yaw + self.yaw_rate * dt)

    def reference(self) -> Reference:
        return Reference(pos=self.pos.copy(), vel=self.vel.copy(), acc=self.acc.copy(), yaw=self.yaw,
                         yaw_rate=self.yaw_rate)
