"""The moving target point x_γa ("carrot") of the seed paper.

Seed paper, last term of J_a: "The target moves along the path while the UAS is within a given range. If the UAS
falls too far behind the target, the target stops moving until the UAS agent is once again within range."
Here: the carrot advances along the polyline while the agent is within ``range``; beyond it the carrot waits, and
resumes once the agent is within ``resume_range`` (≤ range, a hysteresis so it does not chatter). It advances at
the speed planned for each leg (the planner's ``Waypoint.speed``: the speed towards that waypoint), where the
path carries one, else at ``speed``; the Agent caps planned speeds at the vehicle's max_speed.
A new path (new assignment, also mid-flight) is prefixed with the agent's current position, so the carrot leads
the agent along a straight transit to the path instead of jumping there; the carrot term's gradient therefore
stays bounded by about 2 k_γ · range, which the aircraft-dominance check in ``config.py`` relies on.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from uas_controller.config import CarrotConfig


class CarrotStatus(Enum):
    NO_PATH = 0     # nothing assigned: no attraction term
    ADVANCING = 1   # moving along the path at carrot.speed
    WAITING = 2     # agent fell behind (beyond carrot.range): stopped until it is within resume_range
    AT_END = 3      # at the last waypoint
    FROZEN = 4      # held by the mode machine (EMERGENCY_AVOID)


class Carrot:
    """Arc-length parametrised carrot on a polyline path (K×3, m, ENU)."""

    def __init__(self, config: CarrotConfig) -> None:
        self.config = config
        self._points = np.zeros((0, 3))
        self._cum = np.zeros(0)
        self._speeds = np.zeros(0)   # (K-1,) [m/s] per segment: the speed towards its end point
        self._s = 0.0
        self._waiting = False
        self.status = CarrotStatus.NO_PATH

    @property
    def has_path(self) -> bool:
        return self._points.shape[0] > 0

    @property
    def length(self) -> float:
        """Total arc length of the current path including the transit leg (m)."""
        return float(self._cum[-1]) if self.has_path else 0.0

    @property
    def arc(self) -> float:
        """Current arc length of the carrot along the path (m)."""
        return self._s

    @property
    def path(self) -> np.ndarray:
        """The polyline being followed, transit leg included (K×3)."""
        return self._points.copy()

    def remaining(self) -> np.ndarray:
        """The rest of the path from the carrot on (carrot point, then the vertices after it), (K×3)."""
        if not self.has_path:
            return np.zeros((0, 3))
        after = self._points[self._cum > self._s]
        return np.vstack([self._point_at(self._s), after])

    def remaining_speeds(self) -> np.ndarray:
        """The planned speed towards each point of `remaining()` (the carrot point: its current segment's)."""
        if not self.has_path:
            return np.zeros(0)
        return np.concatenate([[self.speed()], self._speeds[self._cum[1:] > self._s]])

    def speed(self) -> float:
        """The speed the carrot advances at on its current segment [m/s]."""
        if self._speeds.size == 0:
            return self.config.speed
        return float(self._speeds[min(self._segment(self._s), self._speeds.size - 1)])

    def set_path(self, waypoints: np.ndarray, agent_pos: np.ndarray, speeds: np.ndarray | None = None) -> None:
        """Replace the path; the carrot restarts at the agent's position on a transit leg to waypoint 0.

        ``speeds`` (K,): the planned speed towards each waypoint [m/s], the transit leg takes waypoint 0's; a value
        ≤ 0 (not planned) or no ``speeds`` means ``config.speed``."""
        wps = np.asarray(waypoints, dtype=float).reshape(-1, 3)
        if wps.shape[0] == 0:
            self.clear()
            return
        v = np.full(wps.shape[0], self.config.speed) if speeds is None else np.asarray(speeds, float).reshape(-1)
        if v.shape[0] != wps.shape[0]:
            raise ValueError(f"carrot: {v.shape[0]} speeds for {wps.shape[0]} waypoints")
        v = np.where(v > 0.0, v, self.config.speed)
        start = np.asarray(agent_pos, dtype=float)
        if np.linalg.norm(wps[0] - start) > 1e-9:
            pts, v = np.vstack([start, wps]), np.concatenate([[v[0]], v])
        else:
            pts = wps
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        keep = np.concatenate([[True], seg > 1e-9])  # drop repeated vertices (zero-length segments)
        self._points = pts[keep]
        self._speeds = v[keep][1:]
        self._cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self._points, axis=0), axis=1))])
        self._s = 0.0
        self._waiting = False
        self.status = CarrotStatus.AT_END if self.length == 0.0 else CarrotStatus.ADVANCING

    def clear(self) -> None:
        self._points = np.zeros((0, 3))
        self._cum = np.zeros(0)
        self._speeds = np.zeros(0)
        self._s = 0.0
        self._waiting = False
        self.status = CarrotStatus.NO_PATH

    def position(self) -> np.ndarray | None:
        """x_γa (3,), or None without a path."""
        if not self.has_path:
            return None
        return self._point_at(self._s)

    def _segment(self, s: float) -> int:
        k = int(np.searchsorted(self._cum, s, side="right")) - 1
        return min(max(k, 0), max(self._points.shape[0] - 2, 0))

    def _point_at(self, s: float) -> np.ndarray:
        k = self._segment(s)
        if self._points.shape[0] == 1:
            return self._points[0].copy()
        seg = self._cum[k + 1] - self._cum[k]
        t = 0.0 if seg <= 0.0 else (s - self._cum[k]) / seg
        return self._points[k] + min(max(t, 0.0), 1.0) * (self._points[k + 1] - self._points[k])

    def update(self, agent_pos: np.ndarray, dt: float, frozen: bool = False, eager: bool = False) -> np.ndarray | None:
        """Advance (or wait, or hold when ``frozen``) by ``dt`` seconds; returns the new x_γa.

        ``eager`` (while the agent escapes a local minimum) resumes as soon as the agent is within ``range``: a
        carrot waiting inside a ring of agents that keep each other out of ``resume_range`` would otherwise wait
        for ever (a 4-way crossing where every carrot waits at the centre)."""
        if not self.has_path:
            return None
        if frozen:
            self.status = CarrotStatus.FROZEN
            return self.position()
        dist = float(np.linalg.norm(np.asarray(agent_pos, dtype=float) - self._point_at(self._s)))
        resume = self.config.range if eager else self.config.resume_range
        if self._waiting and dist <= resume:
            self._waiting = False
        elif not self._waiting and dist > self.config.range:
            self._waiting = True
        if not self._waiting:
            self._s = min(self._s + self.speed() * dt, self.length)
        if self._s >= self.length:
            self.status = CarrotStatus.AT_END
        else:
            self.status = CarrotStatus.WAITING if self._waiting else CarrotStatus.ADVANCING
        return self.position()

    def complete(self, agent_pos: np.ndarray) -> bool:
        """Path done: the carrot is at the end and the agent within ``arrive_tolerance`` of it."""
        if not self.has_path or self._s < self.length:
            return False
        end = self._points[-1]
        return bool(np.linalg.norm(np.asarray(agent_pos, dtype=float) - end) <= self.config.arrive_tolerance)
