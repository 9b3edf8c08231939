"""Shared test aircraft for the sensor and tracker tests (not a test module)."""

import numpy as np

from uas_sim.traffic.scenario import Aircraft
from uas_sim.traffic.track import EmitterCategory
from uas_sim.traffic.trajectory import Trajectory


def straight_aircraft(icao, start, vel, t0=0.0, t1=600.0, cooperative=True, callsign="TEST"):
    """Aircraft flying a straight constant-velocity line from `start` (ENU) from t0 to t1."""
    t = np.linspace(t0, t1, 50)
    pos = np.asarray(start, float) + (t - t0)[:, None] * np.asarray(vel, float)
    vel_arr = np.tile(np.asarray(vel, float), (len(t), 1))
    tr = Trajectory(t, pos, vel_arr, np.zeros(len(t), bool))
    return Aircraft(icao, callsign, EmitterCategory.LIGHT, cooperative, tr)


def ring_of_aircraft(n, radius=8000.0, height=600.0, speed=50.0, cooperative=True):
    """n aircraft spread on a ring around the origin flying tangentially (all azimuths, one range)."""
    out = []
    for k in range(n):
        a = 2 * np.pi * k / n
        start = [radius * np.sin(a), radius * np.cos(a), height]
        vel = [speed * np.cos(a), -speed * np.sin(a), 0.0]
        out.append(straight_aircraft(0x100000 + k, start, vel, cooperative=cooperative, callsign=f"R{k}"))
    return out


def run_sensor(sensor, t_end, dt=0.5):
    """All reports of `sensor` over [0, t_end), stepped in windows of dt."""
    out, t = [], 0.0
    while t < t_end:
        out += sensor.step(t, t + dt)
        t += dt
    return out
