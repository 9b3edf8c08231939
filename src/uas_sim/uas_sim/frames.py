"""Frame conventions of uas_sim, written once: ENU world / FLU body, the seed's z-down form, MAVLink's NED / FRD.

Project frames (DESIGN.md): world ENU (x east, y north, z up); body FLU (x forward, y left, z up = thrust axis).
Attitude is the seed's Z-X-Y Euler triple (phi roll, theta pitch, psi yaw), R = Rz(psi) Rx(phi) Ry(theta), exactly
the matrix R printed in the seed ("Dynamical Model"), mapping body vectors to world vectors.

The seed writes the translational dynamics z-down:  v' = g e3 - (F/m) R e3. Take the z-down world to be NED and the
z-down body FRD. With T = NED_FROM_ENU (a proper rotation, T = T^T = T^-1) and B = FRD_FROM_FLU = diag(1, -1, -1):
    p_ned = T p_enu,   R_ned = T R_enu B,   so   R_ned e3 = -T R_enu e3   (B e3 = -e3)
and applying T to the seed's equation gives the ENU form used in `quadrotor.py`:
    v'_enu = T (g e3 - (F/m) R_ned e3) = -g e3 + (F/m) R_enu e3.
That is the whole conversion: gravity along -e3, thrust along +R e3. It is carried by GRAVITY_AXIS_SIGN and
THRUST_AXIS_SIGN below and checked numerically in tests/unit/uas_sim/test_frames.py (hover: F = m g, thrust up).

MAVLink (SET_POSITION_TARGET_LOCAL_NED, LOCAL_POSITION_NED, ATTITUDE) uses local NED and FRD body rates with a
Z-Y-X (yaw, pitch, roll) Euler triple; the converters here are the only place the stack maps between the two.
"""

from __future__ import annotations

import math

import numpy as np

GRAVITY_AXIS_SIGN = -1.0  # gravity acts along GRAVITY_AXIS_SIGN * e3 in ENU (seed z-down: +e3)
THRUST_AXIS_SIGN = +1.0  # thrust acts along THRUST_AXIS_SIGN * R e3 in ENU/FLU (seed z-down: -R e3)

NED_FROM_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # its own inverse
FRD_FROM_FLU = np.diag([1.0, -1.0, -1.0])  # its own inverse


def wrap_angle(a: float) -> float:
    """Angle -> (-pi, pi]."""
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


def wrap_angles(a: np.ndarray) -> np.ndarray:
    """Vectorised `wrap_angle` -> (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """ENU vector(s) (..., 3) -> NED: (north, east, down) = (y, x, -z)."""
    v = np.asarray(v, dtype=float)
    return v @ NED_FROM_ENU.T


def ned_to_enu(v: np.ndarray) -> np.ndarray:
    """NED vector(s) (..., 3) -> ENU (same matrix: T is its own inverse)."""
    return enu_to_ned(v)


def rotation_zxy(phi: float, theta: float, psi: float) -> np.ndarray:
    """The seed's R = Rz(psi) Rx(phi) Ry(theta), body FLU -> world ENU, shape (3, 3)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [ct * cp - st * sf * sp, -cf * sp, cp * st + ct * sf * sp],
            [cp * st * sf + ct * sp, cf * cp, -ct * cp * sf + st * sp],
            [-cf * st, sf, ct * cf],
        ]
    )


def euler_zxy(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of `rotation_zxy`: (phi, theta, psi) with phi in [-pi/2, pi/2] (unique while cos(phi) > 0)."""
    phi = math.asin(max(-1.0, min(1.0, R[2, 1])))
    theta = math.atan2(-R[2, 0], R[2, 2])
    psi = math.atan2(-R[0, 1], R[1, 1])
    return phi, theta, psi


def rotation_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Aerospace R = Rz(yaw) Ry(pitch) Rx(roll) (MAVLink ATTITUDE: body FRD -> local NED), shape (3, 3)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def euler_zyx(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of `rotation_zyx`: (roll, pitch, yaw), pitch in [-pi/2, pi/2]."""
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def rotation_ned_from_enu(R_enu: np.ndarray) -> np.ndarray:
    """Attitude FLU->ENU  ->  FRD->NED:  R_ned = T R_enu B (T, B self-inverse, so the inverse map is the same)."""
    return NED_FROM_ENU @ R_enu @ FRD_FROM_FLU


def attitude_from_mavlink(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """MAVLink ATTITUDE (NED/FRD Z-Y-X, rad) -> the project's (phi, theta, psi) (ENU/FLU Z-X-Y, rad)."""
    return euler_zxy(rotation_ned_from_enu(rotation_zyx(roll, pitch, yaw)))


def attitude_to_mavlink(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """Inverse of `attitude_from_mavlink`: (phi, theta, psi) ENU/FLU -> (roll, pitch, yaw) NED/FRD."""
    return euler_zyx(rotation_ned_from_enu(rotation_zxy(phi, theta, psi)))


def body_rates_frd_to_flu(w: np.ndarray) -> np.ndarray:
    """Body angular rates FRD (MAVLink rollspeed, pitchspeed, yawspeed) -> FLU (p, q, r); self-inverse."""
    return np.asarray(w, dtype=float) @ FRD_FROM_FLU


def yaw_enu_to_ned(psi: float) -> float:
    """Heading: ENU yaw (from east, counter-clockwise about up) -> NED yaw (from north, clockwise about down)."""
    return wrap_angle(0.5 * math.pi - psi)


def yaw_ned_to_enu(yaw: float) -> float:
    """Inverse of `yaw_enu_to_ned` (the same reflection)."""
    return wrap_angle(0.5 * math.pi - yaw)


def yaw_rate_enu_to_ned(yaw_rate: float) -> float:
    """Yaw rate about up (ENU) -> about down (NED)."""
    return -yaw_rate
