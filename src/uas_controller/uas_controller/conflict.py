"""Predicted conflicts with piloted aircraft: straight-line (constant velocity) probe of a protected cylinder.

Why, beside the reach layer: its tubes are sound but short (8 s); a quadrotor at 5 m/s horizontal and 2 m/s
vertical needs 15–30 s to leave a 152 m / 30 m NMAC cylinder (safety campaign, docs/campaign.md). Detect-and-avoid
logics (DAIDALUS, ACAS sXu) therefore also probe the current velocities over a longer look-ahead; this is that
probe. It is a prediction, not a proof: the tubes stay the safety check, the probe buys the time they cannot.

Geometry: relative position r = p_aircraft − p_agent, relative velocity w = v_aircraft − v_agent. The horizontal
distance ‖r_h + w_h t‖ is below R on the root interval of a quadratic, |r_z + w_z t| is below H on a linear
interval; the aircraft is in conflict when both intervals and [0, lookahead] overlap, and enters at the start of
the overlap.
"""

from __future__ import annotations

import numpy as np


def _horizontal_window(r: np.ndarray, w: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    a = w[:, 0] ** 2 + w[:, 1] ** 2
    b = 2.0 * (r[:, 0] * w[:, 0] + r[:, 1] * w[:, 1])
    c = r[:, 0] ** 2 + r[:, 1] ** 2 - radius ** 2
    lo, hi = np.full(len(r), np.inf), np.full(len(r), -np.inf)
    still = a < 1e-12
    lo[still & (c < 0.0)], hi[still & (c < 0.0)] = -np.inf, np.inf
    disc = b * b - 4.0 * a * c
    moving = ~still & (disc > 0.0)
    root = np.sqrt(np.where(moving, disc, 0.0))
    safe_a = np.where(moving, a, 1.0)
    lo[moving] = ((-b - root) / (2.0 * safe_a))[moving]
    hi[moving] = ((-b + root) / (2.0 * safe_a))[moving]
    return lo, hi


def _vertical_window(rz: np.ndarray, wz: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.full(len(rz), np.inf), np.full(len(rz), -np.inf)
    level = np.abs(wz) < 1e-9
    inside = level & (np.abs(rz) < height)
    lo[inside], hi[inside] = -np.inf, np.inf
    climbing = ~level
    safe = np.where(climbing, wz, 1.0)
    t1, t2 = (-height - rz) / safe, (height - rz) / safe
    lo[climbing] = np.minimum(t1, t2)[climbing]
    hi[climbing] = np.maximum(t1, t2)[climbing]
    return lo, hi


def conflict_entry(x: np.ndarray, v: np.ndarray, pos: np.ndarray, vel: np.ndarray, horizontal: float,
                   vertical: float, lookahead: float) -> np.ndarray:
    """Per aircraft (rows of pos, vel): the time [s, ≥ 0] at which it enters the cylinder (radius `horizontal`,
    half-height `vertical`) around the agent (x, v) within `lookahead`, or +inf if it does not. Already inside: 0."""
    pos, vel = np.atleast_2d(np.asarray(pos, float)), np.atleast_2d(np.asarray(vel, float))
    if pos.shape[0] == 0 or lookahead <= 0.0:
        return np.full(pos.shape[0], np.inf)
    r, w = pos - np.asarray(x, float), vel - np.asarray(v, float)
    h_lo, h_hi = _horizontal_window(r, w, horizontal)
    v_lo, v_hi = _vertical_window(r[:, 2], w[:, 2], vertical)
    start = np.maximum(np.maximum(h_lo, v_lo), 0.0)
    end = np.minimum(np.minimum(h_hi, v_hi), lookahead)
    return np.where(start < end, start, np.inf)


def vertical_escape_sign(z: float, aircraft_z: float, clearance: float, floor: float, climb_rate: float,
                         descent_rate: float) -> float:
    """+1 (climb) or −1 (descend): the sense that puts `clearance` between the agent and the aircraft's altitude
    sooner. A descent that the altitude floor stops short of the clearance is not an option (an agent level with a
    30 m-high aircraft cannot get 30 m below it when the floor is at 2 m: it must climb)."""
    t_up = max(aircraft_z + clearance - z, 0.0) / climb_rate
    target_down = aircraft_z - clearance
    if target_down < floor:
        return 1.0
    t_down = max(z - target_down, 0.0) / descent_rate
    return 1.0 if t_up <= t_down else -1.0
