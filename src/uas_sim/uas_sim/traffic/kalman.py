"""Constant-velocity Kalman filter pieces for the track manager (state x = [p (3), v (3)], ENU, SI).

Process model: continuous white-noise acceleration with spectral density q per axis (Bar-Shalom, Li, Kirubarajan,
"Estimation with Applications to Tracking and Navigation", 2001, sec. 6.2.2):
F = [[I, dt I], [0, I]], Q = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]. Coasting is prediction only, so P - and the
published sigma - grows like dt^3 while no report arrives.
"""

from __future__ import annotations

import numpy as np

I3 = np.eye(3)


def transition(dt: float) -> np.ndarray:
    f = np.eye(6)
    f[:3, 3:] = dt * I3
    return f


def process_noise(dt: float, q: np.ndarray) -> np.ndarray:
    """Q (6, 6) for a step dt >= 0 [s]; q (3,) acceleration spectral density per axis [m^2/s^3]."""
    c = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    return (c[:, None, :, None] * np.diag(q)[None, :, None, :]).reshape(6, 6)  # = kron(c, diag(q))


def predict(x: np.ndarray, p: np.ndarray, dt: float, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = transition(dt)
    return f @ x, f @ p @ f.T + process_noise(dt, q)


def update(x: np.ndarray, p: np.ndarray, z: np.ndarray, h: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joseph-form measurement update (stays symmetric positive definite with poorly scaled R)."""
    s = h @ p @ h.T + r
    k = np.linalg.solve(s, h @ p).T
    x = x + k @ (z - h @ x)
    ikh = np.eye(6) - k @ h
    return x, ikh @ p @ ikh.T + k @ r @ k.T


def position_h(lag: float = 0.0) -> np.ndarray:
    """H for a position measured `lag` seconds BEFORE the state time: z = p - lag v (out-of-sequence plots)."""
    return np.hstack([I3, -lag * I3])


def mahalanobis2(e: np.ndarray, s: np.ndarray) -> np.ndarray:
    """e^T S^-1 e, batched: e (..., 3), s (..., 3, 3)."""
    return np.einsum("...i,...i->...", e, np.linalg.solve(s, e[..., None])[..., 0])
