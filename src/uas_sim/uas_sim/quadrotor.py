"""The seed's 12-state quadrotor model (section "Dynamical Model"), in the project's ENU frame, and its RK4 integrator.

State  x = (px, py, pz, vx, vy, vz, phi, theta, psi, p, q, r)   shape (12,) or (N, 12) for N vehicles
         position [m] and velocity [m/s] in world ENU; Z-X-Y Euler angles [rad] (frames.py); body rates FLU [rad/s]
Input  u = (F, M1, M2, M3)   total thrust [N] along body +z, body moments [N m]         shape (4,) or (N, 4)
Wind   w   acceleration disturbance [m/s^2, ENU] added to v' (disturbances.py)         shape (3,) or (N, 3)

    p'     = v
    v'     = -g e3 + (F/m) R e3 + w              (seed: g e3 - (F/m) R e3 in z-down; converted in frames.py)
    (phi', theta', psi') = W^-1 Omega            (seed: "R' = R_w^-1 Omega")
    Omega' = J^-1 (M - Omega x J Omega)

W maps Z-X-Y Euler rates to body rates for the seed's R = Rz(psi) Rx(phi) Ry(theta). Derived from R^T R' = [Omega]x:
    W = [[c(theta), 0, -c(phi) s(theta)], [0, 1, s(phi)], [s(theta), 0, c(phi) c(theta)]]
The seed prints +c(phi)s(theta) in the corner; that sign is inconsistent with its own R (the test
test_quadrotor.py::test_euler_rates_consistent_with_rotation checks R^T R' = [Omega]x), so we use the derived one.
det W = cos(phi): the singularity is at roll = +-90 deg for these angles (not pitch, as for Z-Y-X angles); numeric
evaluation raises math_namespace.EulerSingularityError there instead of returning inf/NaN. The tracker limits tilt
to VehicleParams.max_tilt < 90 deg, so a tracked vehicle never gets near it.

Entry points
    dynamics(x, u, params, wind_accel=None, ns=NUMPY)  x' ; any namespace (numpy (12,) or (N, 12), sympy symbols);
                                                     for scipy: solve_ivp(lambda t, x: dynamics(x, u, params), ...)
    rk4_step(x, u, params, dt, wind_accel=None)      one fixed RK4 step, lean float path (single vehicle)
    rk4_step_batch(X, U, params, dt, wind_accel=None) the same, vectorised over vehicles (N, 12)
Both steppers hold u and w constant over the step (zero-order hold) and wrap the three angles to (-pi, pi].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from uas_sim.frames import GRAVITY_AXIS_SIGN, THRUST_AXIS_SIGN, wrap_angle, wrap_angles
from uas_sim.math_namespace import NUMPY, SCALAR, MathNamespace
from uas_sim.vehicle_params import VehicleParams

STATE_SIZE = 12
INPUT_SIZE = 4
PX, PY, PZ, VX, VY, VZ, PHI, THETA, PSI, P, Q, R = range(STATE_SIZE)
POS, VEL, EULER, OMEGA = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
_ZERO3 = (0.0, 0.0, 0.0)


def model_constants(params: VehicleParams) -> tuple:
    """(m, g, J (9 floats, row-major), J^-1 (9 floats)) as plain floats: what the dynamics reads per evaluation."""
    return (
        params.mass,
        params.gravity,
        tuple(c for row in params.inertia for c in row),
        tuple(c for row in params.J_inv for c in row),
    )


def state_derivative(xc: Sequence, uc: Sequence, wc: Sequence, k: tuple, ns: MathNamespace) -> tuple:
    """Component-wise x' (12 components) for components of any kind the namespace handles; k = model_constants()."""
    _px, _py, _pz, vx, vy, vz, phi, theta, psi, p, q, r = xc
    F, M1, M2, M3 = uc
    wx, wy, wz = wc
    m, g, (J00, J01, J02, J10, J11, J12, J20, J21, J22), (I00, I01, I02, I10, I11, I12, I20, I21, I22) = k
    cf, sf = ns.cos(phi), ns.sin(phi)
    ct, st = ns.cos(theta), ns.sin(theta)
    cp, sp = ns.cos(psi), ns.sin(psi)
    ns.guard_cos_phi(cf)
    a = THRUST_AXIS_SIGN * F / m  # along R e3, the third column of the seed's R
    ax = a * (cp * st + ct * sf * sp) + wx
    ay = a * (sp * st - ct * cp * sf) + wy
    az = a * (ct * cf) + GRAVITY_AXIS_SIGN * g + wz
    phid = ct * p + st * r  # W^-1 Omega, W as in the module docstring
    psid = (ct * r - st * p) / cf
    thetad = q - sf * psid
    hx = J00 * p + J01 * q + J02 * r  # J Omega
    hy = J10 * p + J11 * q + J12 * r
    hz = J20 * p + J21 * q + J22 * r
    tx = M1 - (q * hz - r * hy)  # M - Omega x J Omega
    ty = M2 - (r * hx - p * hz)
    tz = M3 - (p * hy - q * hx)
    return (
        vx,
        vy,
        vz,
        ax,
        ay,
        az,
        phid,
        thetad,
        psid,
        I00 * tx + I01 * ty + I02 * tz,
        I10 * tx + I11 * ty + I12 * tz,
        I20 * tx + I21 * ty + I22 * tz,
    )


def components(a: Any) -> list:
    """Vector (k,) or stack (N, k) -> list of k components (scalars or (N,) columns); sympy matrices work too."""
    if isinstance(a, np.ndarray) and a.ndim == 2:
        return list(a.T)
    return list(a)


def dynamics(x: Any, u: Any, params: VehicleParams, wind_accel: Any = None, ns: MathNamespace = NUMPY) -> Any:
    """x' = f(x, u, w) (module docstring) as ns.array: numpy (12,) / (N, 12), or a sympy column Matrix.

    wind_accel None (or 0) = no wind.
    """
    wc = _ZERO3 if wind_accel is None or (isinstance(wind_accel, (int, float)) and wind_accel == 0) else wind_accel
    return ns.array(list(state_derivative(components(x), components(u), components(wc), model_constants(params), ns)))


def _as_floats(a: Any, n: int, name: str) -> list[float]:
    vals = a.tolist() if isinstance(a, np.ndarray) else [float(c) for c in a]
    if len(vals) != n:
        raise ValueError(f"{name}: expected {n} components, got {len(vals)}")
    return vals


def rk4_step(x: Any, u: Any, params: VehicleParams, dt: float, wind_accel: Any = None) -> np.ndarray:
    """One classical RK4 step of dt [s] for one vehicle; plain floats (the >= 10k steps/s path). Returns (12,).

    Raises EulerSingularityError at roll +-90 deg and ValueError if the new state is not finite.
    """
    x0 = _as_floats(x, STATE_SIZE, "state")
    uc = _as_floats(u, INPUT_SIZE, "input")
    wc = _ZERO3 if wind_accel is None else _as_floats(wind_accel, 3, "wind_accel")
    k = model_constants(params)
    h2 = 0.5 * dt
    k1 = state_derivative(x0, uc, wc, k, SCALAR)
    k2 = state_derivative([a + h2 * b for a, b in zip(x0, k1, strict=True)], uc, wc, k, SCALAR)
    k3 = state_derivative([a + h2 * b for a, b in zip(x0, k2, strict=True)], uc, wc, k, SCALAR)
    k4 = state_derivative([a + dt * b for a, b in zip(x0, k3, strict=True)], uc, wc, k, SCALAR)
    h6 = dt / 6.0
    xn = [a + h6 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x0, k1, k2, k3, k4, strict=True)]
    if not all(math.isfinite(v) for v in xn):
        raise ValueError(f"state: non-finite after RK4 step (dt={dt}, u={uc}): {xn}")
    xn[PHI], xn[THETA], xn[PSI] = wrap_angle(xn[PHI]), wrap_angle(xn[THETA]), wrap_angle(xn[PSI])
    return np.array(xn)


def rk4_step_batch(
    X: np.ndarray, U: np.ndarray, params: VehicleParams, dt: float, wind_accel: np.ndarray | None = None
) -> np.ndarray:
    """Vectorised `rk4_step` over N vehicles: X (N, 12), U (N, 4), wind (N, 3) or (3,) -> (N, 12)."""
    X = np.asarray(X, dtype=float)
    W = np.zeros(3) if wind_accel is None else np.asarray(wind_accel, dtype=float)

    def f(s: np.ndarray) -> np.ndarray:
        return dynamics(s, U, params, W)

    k1 = f(X)
    k2 = f(X + 0.5 * dt * k1)
    k3 = f(X + 0.5 * dt * k2)
    k4 = f(X + dt * k3)
    Xn = X + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    if not np.all(np.isfinite(Xn)):
        bad = np.flatnonzero(~np.all(np.isfinite(Xn), axis=1)).tolist()
        raise ValueError(f"state: non-finite after RK4 step for vehicle(s) {bad}")
    Xn[:, EULER] = wrap_angles(Xn[:, EULER])
    return Xn
