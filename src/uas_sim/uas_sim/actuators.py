"""What happens between the commanded input u = (F, M1, M2, M3) and the input the airframe feels.

Why a separate stage: the tracking law (tracking.py) stays smooth, so uas_reach can differentiate it; the vehicle's
limits are then imposed here, through the rotor mixer, so that the returned u is always realisable by four rotors
with thrusts in [rotor_thrust_min, rotor_thrust_max] (VehicleParams). A realisable u passes unchanged; otherwise
priorities, most important first: roll/pitch moments (attitude keeps the thrust vector pointing right), total
thrust, yaw moment.

    f = A^-1 u             (A = VehicleParams.allocation; for the symmetric "+" and "x" frames A^-1[:, 0] = 1/4)
    1. roll/pitch part d = A^-1[:, 1:3] (M1, M2) is scaled down until its spread fits f_max - f_min;
    2. F is clipped so that F/4 + d stays inside the rotor range;
    3. the yaw part is scaled by the largest factor in [0, 1] that keeps every rotor inside the range.

`MotorLag` is the optional first-order rotor lag (VehicleParams.motor_time_constant). Because u = A f is linear,
lagging u is the same as lagging each rotor thrust, and a convex combination of realisable inputs stays realisable.
"""

from __future__ import annotations

import math

import numpy as np

from uas_sim.vehicle_params import VehicleParams


def saturate(u: tuple[float, float, float, float] | np.ndarray, params: VehicleParams) -> np.ndarray:
    """Single vehicle: commanded u (4,) -> realisable u (4,), priorities as in the module docstring.

    Plain floats on purpose (numpy costs ~20 us per call at this size); `saturate_batch` is the vectorised
    equivalent and the tests check the two agree.
    """
    F, M1, M2, M3 = (float(c) for c in u)
    Ai = params.allocation_inv.tolist()
    fmin, fmax = params.rotor_thrust_min, params.rotor_thrust_max
    if all(fmin <= row[0] * F + row[1] * M1 + row[2] * M2 + row[3] * M3 <= fmax for row in Ai):
        return np.array([F, M1, M2, M3])
    d = [row[1] * M1 + row[2] * M2 for row in Ai]
    spread = max(d) - min(d)
    if spread > fmax - fmin:
        d = [di * (fmax - fmin) / spread for di in d]
    lo, hi = 4.0 * (fmin - min(d)), 4.0 * (fmax - max(d))
    F = min(max(F, lo), max(lo, hi))
    base = [0.25 * F + di for di in d]
    dy = [row[3] * M3 for row in Ai]
    lam = 1.0
    for b, y in zip(base, dy, strict=True):
        if y > 0.0:
            lam = min(lam, (fmax - b) / y)
        elif y < 0.0:
            lam = min(lam, (fmin - b) / y)
    lam = max(lam, 0.0)
    f = [min(max(b + lam * y, fmin), fmax) for b, y in zip(base, dy, strict=True)]
    return np.array([sum(a * fi for a, fi in zip(row, f, strict=True)) for row in params.allocation.tolist()])


def saturate_batch(U: np.ndarray, params: VehicleParams) -> np.ndarray:
    """Vectorised `saturate`: U (N, 4) -> (N, 4)."""
    U = np.asarray(U, dtype=float)
    Ai = params.allocation_inv
    fmin, fmax = params.rotor_thrust_min, params.rotor_thrust_max
    f_cmd = U @ Ai.T
    d = U[:, 1:3] @ Ai[:, 1:3].T  # (N, 4) roll/pitch rotor differentials
    spread = d.max(axis=1) - d.min(axis=1)
    d *= np.minimum(1.0, (fmax - fmin) / np.maximum(spread, 1e-300))[:, None]
    lo = 4.0 * (fmin - d.min(axis=1))
    hi = 4.0 * (fmax - d.max(axis=1))
    F = np.clip(U[:, 0], lo, np.maximum(lo, hi))
    base = 0.25 * F[:, None] + d
    dy = U[:, 3:4] * Ai[None, :, 3]  # (N, 4) yaw differentials
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(dy > 0.0, (fmax - base) / dy, np.where(dy < 0.0, (fmin - base) / dy, np.inf))
    lam = np.clip(room.min(axis=1), 0.0, 1.0)
    f = np.clip(base + lam[:, None] * dy, fmin, fmax)  # clip only removes round-off
    ok = np.all((f_cmd >= fmin) & (f_cmd <= fmax), axis=1)
    return np.where(ok[:, None], U, f @ params.allocation.T)


def rotor_thrusts(u: np.ndarray, params: VehicleParams) -> np.ndarray:
    """Per-rotor thrusts f = A^-1 u [N], shape (..., 4)."""
    return np.asarray(u, dtype=float) @ params.allocation_inv.T


class MotorLag:
    """First-order lag u' = (u_cmd - u) / tau, discretised exactly for a zero-order-held command over dt."""

    def __init__(self, time_constant: float, u0: np.ndarray) -> None:
        if not time_constant > 0.0:
            raise ValueError(f"vehicle.motor_time_constant: must be > 0 for a lag, got {time_constant}")
        self.time_constant = float(time_constant)
        self.u = np.array(u0, dtype=float)

    def update(self, u_cmd: np.ndarray, dt: float) -> np.ndarray:
        """Advance by dt [s] towards u_cmd; returns the (new) applied input."""
        self.u += (1.0 - math.exp(-dt / self.time_constant)) * (np.asarray(u_cmd, dtype=float) - self.u)
        return self.u.copy()
