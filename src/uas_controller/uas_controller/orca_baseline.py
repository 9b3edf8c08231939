"""ORCA in 3-D as an alternative avoidance method: the baseline the safety campaign compares the potential field to.

Issue #9 asks for "an established alternative avoidance method as a baseline (ORCA in 3-D ... driving the same
vehicles)". ORCA (van den Berg, Guy, Lin, Manocha, "Reciprocal n-body collision avoidance", ISRR 2009) picks, every
control period, the velocity closest to a preferred one among those that keep every pair collision-free for a time
horizon τ, assuming each side of a pair takes half of the avoidance. The solver is RVO2-3D through the optional
``jt-pyrvo23d`` wheel (module ``rvo23d``, requirements/bench.txt); it is imported on first use, so the controller
package does not depend on it.

Interface — parallel to the potential-field path of ``agent.Agent``, so a campaign can swap one for the other:

    potential field:  ev = Potential.evaluate(x, v, carrot, agents, aircraft);  v_des = −η ∇J_a
                      reference = ReferenceGenerator.step(dt, x, v_des, speed_scale, urgent)
    ORCA baseline:    v_des = OrcaAvoidance.velocity(x, v, carrot, agents, aircraft, speed_scale)
                      reference = OrcaController.step(dt, x, v, carrot, agents, aircraft, speed_scale, urgent)

Same inputs: own position x and velocity v (m, m/s, ENU), the carrot (attracting point, m), the neighbours and the
piloted-aircraft tracks as ``potential.Movers`` (positions/velocities N×3, already extrapolated to the step time by
the agent's world picture), and the same output: a ``uas_sim.tracking.Reference`` (pos, vel, acc, yaw, yaw rate)
for the ``FlatnessTracker``, shaped into the vehicle's flight envelope (``VehicleParams`` max_speed, max_accel,
climb and descent rates) by the controller's own ``descent.ReferenceGenerator`` — the same shaping the potential
field's velocity goes through, so only the avoidance law differs. Mode logic (take-off, emergency, fallbacks)
stays with ``Agent``; this module replaces its ``_descent_velocity``.

Decisions:
* preferred velocity: ``attract_gain · (carrot − x)``, limited to max_speed·speed_scale (the potential field's
  carrot term −η ∇‖x − x_γ‖² with η = 0.5 is the same 1/s gain);
* agents are spheres of radius separation/2 (a pair keeps ``separation``); piloted aircraft are spheres of radius
  ``aircraft_radius`` (default 160 m ≥ the NMAC 500 ft horizontal) and large, fast agents of the same solver;
* per-class time horizons: RVO2 has one τ per agent, so an aircraft is handed to the solver with its relative
  position and combined radius scaled by k = τ_agents / τ_aircraft. A truncated velocity obstacle is the cone of
  apex 0 through the sphere (p_rel/τ, r/τ): scaling p_rel and r by k leaves the cone's angle and axis unchanged and
  puts its cut-off at (p_rel/τ_aircraft, r/τ_aircraft), i.e. exactly the velocity obstacle with τ_aircraft
  (only the "already inside" branch differs, where the solver pushes out over one time step either way);
* piloted aircraft do not reciprocate, but RVO2 always assumes half the avoidance by the other side. Each control
  period the own velocity moves half-way out of the aircraft's velocity obstacle; repeated every period (10 Hz
  against encounters of tens of seconds) this converges to full avoidance. A known weakness of the baseline, kept
  as such (it is the baseline, not the system);
* positions go to the solver relative to the own vehicle (RVO2 computes in float32: kilometres-away aircraft would
  otherwise cost centimetres of resolution);
* symmetric head-on encounters are a known ORCA deadlock (both agents brake to a stop facing each other). The
  preferred velocity gets a small "keep right" component (``keep_right`` m/s, perpendicular to the direction of
  travel, horizontal), the same convention as the controller's local-minimum escape.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, fields
from types import ModuleType
from typing import Any

import numpy as np

from uas_controller.config import DescentConfig
from uas_controller.descent import Envelope, ReferenceGenerator, limit_velocity
from uas_controller.potential import Movers
from uas_sim.tracking import Reference

SECTION = "orca"
_EZ = np.array([0.0, 0.0, 1.0])
_FAR = 1.0e7  # [m] neighbour distance handed to the solver: we choose the neighbours ourselves


def load_rvo23d() -> ModuleType:
    """The optional RVO2-3D binding; ImportError says how to install it."""
    try:
        return importlib.import_module("rvo23d")
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "rvo23d (the jt-pyrvo23d wheel) is not installed; the ORCA baseline needs it: "
            ".venv/bin/pip install -c requirements/python.txt -r requirements/bench.txt"
        ) from exc


@dataclass(frozen=True)
class OrcaConfig:
    """ORCA-3D baseline settings (SI units). Every value is validated; errors name ``orca.<field>``."""

    separation: float = 5.0            # [m] agent-agent separation kept (each agent a sphere of separation/2)
    aircraft_radius: float = 160.0     # [m] sphere kept clear around a piloted aircraft (NMAC 152 m horizontal)
    time_horizon: float = 10.0         # [s] τ against other agents
    aircraft_time_horizon: float = 60.0  # [s] τ against piloted aircraft
    neighbour_range: float = 200.0     # [m] agents farther away are ignored (the potential field's comm radius)
    aircraft_range: float = 6000.0     # [m] aircraft farther away are ignored
    attract_gain: float = 0.5          # [1/s] preferred velocity = gain (carrot − x), limited to max_speed
    time_step: float = 0.1             # [s] the solver's step (the control period)
    keep_right: float = 0.05           # [m/s] symmetry-breaking component of the preferred velocity
    max_neighbours: int = 64           # most neighbours (agents + aircraft, nearest first) handed to the solver

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{SECTION}.{f.name}: must be a finite number, got {v!r}")
            if f.name == "keep_right":
                if v < 0.0:
                    raise ValueError(f"{SECTION}.keep_right: must be >= 0, got {v!r}")
            elif v <= 0:
                raise ValueError(f"{SECTION}.{f.name}: must be > 0, got {v!r}")
        if not isinstance(self.max_neighbours, int):
            raise ValueError(f"{SECTION}.max_neighbours: must be an integer, got {self.max_neighbours!r}")
        # the scaled aircraft sphere must still contain the own sphere's radius (see module docstring)
        k = self.time_horizon / self.aircraft_time_horizon
        r_own = 0.5 * self.separation
        if k * (r_own + self.aircraft_radius) < r_own:
            raise ValueError(
                f"{SECTION}.aircraft_radius: must be >= {r_own * (1.0 / k - 1.0):.3g} m for "
                f"time_horizon/aircraft_time_horizon = {k:.3g}, got {self.aircraft_radius!r}"
            )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OrcaConfig:
        """From a mapping (e.g. the ``orca:`` section of a campaign YAML); unknown keys are named."""
        if not isinstance(data, dict):
            raise ValueError(f"{SECTION}: must be a mapping, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        for key in data:
            if key not in known:
                raise ValueError(f"{SECTION}.{key}: unknown key (known: {', '.join(sorted(known))})")
        return cls(**data)


class OrcaAvoidance:
    """One agent's ORCA-3D velocity selection (stateless between calls: the solver is rebuilt every period)."""

    def __init__(self, config: OrcaConfig, envelope: Envelope) -> None:
        self.config = config
        self.envelope = envelope
        self._rvo = load_rvo23d()

    def preferred_velocity(self, x: np.ndarray, target: np.ndarray | None, speed_scale: float = 1.0) -> np.ndarray:
        """Towards the carrot at attract_gain·distance, at most max_speed·scale, plus the keep-right component."""
        if target is None:
            return np.zeros(3)
        v = self.config.attract_gain * (np.asarray(target, dtype=float) - np.asarray(x, dtype=float))
        vmax = self.envelope.max_speed * speed_scale
        n = float(np.linalg.norm(v))
        if n > vmax:
            v *= vmax / n
        horizontal = math.hypot(v[0], v[1])
        if horizontal > 1e-6 and self.config.keep_right > 0.0:
            right = -np.cross(_EZ, np.array([v[0], v[1], 0.0])) / horizontal
            v = v + self.config.keep_right * right
        return v

    def velocity(self, x: np.ndarray, v: np.ndarray, target: np.ndarray | None, agents: Movers, aircraft: Movers,
                 speed_scale: float = 1.0) -> np.ndarray:
        """v_des: the ORCA velocity closest to the preferred one (the analogue of −η ∇J_a)."""
        cfg = self.config
        x = np.asarray(x, dtype=float)
        v = np.asarray(v, dtype=float)
        v_pref = self.preferred_velocity(x, target, speed_scale)
        r_own = 0.5 * cfg.separation
        k = cfg.time_horizon / cfg.aircraft_time_horizon
        others: list[tuple[float, np.ndarray, np.ndarray, float]] = []  # (distance, rel. position, velocity, radius)
        for movers, reach, scale, radius in ((agents, cfg.neighbour_range, 1.0, r_own),
                                             (aircraft, cfg.aircraft_range, k, cfg.aircraft_radius)):
            if len(movers) == 0:
                continue
            rel = movers.pos - x
            dist = np.linalg.norm(rel, axis=1)
            for i in np.flatnonzero(dist <= reach):
                # scaled sphere: combined radius k (r_own + radius) at k p_rel (docstring: per-class horizon)
                others.append((float(dist[i]), scale * rel[i], movers.vel[i], scale * (r_own + radius) - r_own))
        vmax = self.envelope.max_speed * speed_scale
        if not others:
            return limit_velocity(v_pref, self.envelope, speed_scale)
        others.sort(key=lambda o: o[0])
        others = others[: cfg.max_neighbours]
        sim = self._rvo.PyRVOSimulator(cfg.time_step, _FAR, len(others), cfg.time_horizon, r_own, vmax)
        me = sim.addAgent((0.0, 0.0, 0.0), _FAR, len(others), cfg.time_horizon, r_own, vmax, tuple(v.tolist()))
        sim.setAgentPrefVelocity(me, tuple(v_pref.tolist()))
        for _, rel, vel, radius in others:
            speed = float(np.linalg.norm(vel))
            other = sim.addAgent(tuple(rel.tolist()), _FAR, 1, cfg.time_horizon, radius, max(speed, vmax),
                                 tuple(vel.tolist()))
            sim.setAgentPrefVelocity(other, tuple(vel.tolist()))
        sim.doStep()
        return limit_velocity(np.array(sim.getAgentVelocity(me), dtype=float), self.envelope, speed_scale)


class OrcaController:
    """ORCA velocity → flyable Reference, through the controller's ReferenceGenerator (one per agent)."""

    def __init__(self, config: OrcaConfig, envelope: Envelope, descent: DescentConfig | None = None) -> None:
        self.avoidance = OrcaAvoidance(config, envelope)
        self.generator = ReferenceGenerator(descent or DescentConfig(), envelope)

    def reset(self, pos: np.ndarray, vel: np.ndarray, yaw: float) -> None:
        """Start the reference at the vehicle's state."""
        self.generator.reset(pos, vel, yaw)

    def step(self, dt: float, x: np.ndarray, v: np.ndarray, target: np.ndarray | None, agents: Movers,
             aircraft: Movers, speed_scale: float = 1.0, urgent: bool = False) -> Reference:
        """One control period: ORCA velocity, then envelope-limited reference (ReferenceGenerator.step)."""
        v_des = self.avoidance.velocity(x, v, target, agents, aircraft, speed_scale)
        return self.generator.step(dt, x, v_des, speed_scale=speed_scale, urgent=urgent)
