"""Local-minimum detection and escape for the potential-field controller.

The seed paper ("Low-Level Control") names the risk of being trapped in a local minimum of J_a [26] and keeps
the agents near "desired" minima with the moving carrot. The carrot alone cannot help when a repulsive term
exactly balances the attraction (an obstacle or a head-on neighbour between the agent and its carrot).

Detection: the agent moved less than ``min_displacement`` over the last ``window`` seconds while being at least
``stuck_distance`` from its carrot. Escape: add a velocity of ``escape_speed`` along t̂ = ẑ × n̂, n̂ the horizontal
unit vector of the repulsive push −∇(J_a − carrot term), and drop the part of the attraction opposing t̂ (it would
pull the agent back onto the blocked line). In a head-on meeting both agents therefore turn to their own right (a "keep
right" rule, consistent without talking to each other); in front of an obstacle the agent slides along its face.
The escape ends once the agent is ``stuck_distance`` closer to its carrot than when the escape started, or after
``escape_duration``. If the push is vertical only, the escape climbs.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from uas_controller.config import MinimaConfig

_EZ = np.array([0.0, 0.0, 1.0])


class MinimaEscape:
    """Sliding-window stuck detector plus tangential escape velocity."""

    def __init__(self, config: MinimaConfig) -> None:
        self.config = config
        self._history: deque[tuple[float, np.ndarray]] = deque()
        self._escape_until = -np.inf
        self._escape_start_distance = 0.0
        self.escapes = 0  # number of escapes started (diagnostics)

    def reset(self) -> None:
        self._history.clear()
        self._escape_until = -np.inf

    def escaping(self, t: float) -> bool:
        return t < self._escape_until

    def stuck(self, t: float, pos: np.ndarray, carrot: np.ndarray | None) -> bool:
        """Record the sample and return True if the agent is stuck (window full, little motion, far from carrot)."""
        self._history.append((t, np.asarray(pos, dtype=float).copy()))
        while len(self._history) > 1 and self._history[1][0] <= t - self.config.window:
            self._history.popleft()
        t0, p0 = self._history[0]
        if carrot is None or t - t0 < self.config.window:
            return False
        far = float(np.linalg.norm(np.asarray(pos) - carrot)) >= self.config.stuck_distance
        still = float(np.linalg.norm(np.asarray(pos) - p0)) < self.config.min_displacement
        return far and still

    def velocity(self, t: float, pos: np.ndarray, carrot: np.ndarray | None, v_attract: np.ndarray,
                 v_repulsive: np.ndarray) -> np.ndarray:
        """Descent velocity from its attractive and repulsive parts (3,), modified while an escape runs.

        While escaping: v = v_att' + v_rep + escape_speed · t̂, where v_att' drops the part of the attraction that
        opposes t̂ (it would pull the agent back onto the blocked line). The escape ends once the agent is
        ``stuck_distance`` closer to the carrot than when it started (progress: the obstacle is behind it), or after
        ``escape_duration``.
        """
        dist = float(np.linalg.norm(np.asarray(pos) - carrot)) if carrot is not None else 0.0
        if self.escaping(t) and dist <= self._escape_start_distance - self.config.stuck_distance:
            self._escape_until = -np.inf
            self._history.clear()
        if not self.escaping(t) and self.stuck(t, pos, carrot):
            self._escape_until = t + self.config.escape_duration
            self._escape_start_distance = dist
            self.escapes += 1
            self._history.clear()
        if not self.escaping(t):
            return v_attract + v_repulsive
        tangent = escape_direction(v_repulsive)
        along = float(v_attract @ tangent)
        v_att = v_attract - along * tangent if along < 0.0 else v_attract
        return v_att + v_repulsive + self.config.escape_speed * tangent


def escape_direction(push: np.ndarray) -> np.ndarray:
    """t̂ = ẑ × n̂ for the horizontal unit push n̂; straight up when the push has no horizontal part."""
    normal = horizontal_unit(push)
    return _EZ.copy() if normal is None else np.cross(_EZ, normal)


def horizontal_unit(push: np.ndarray) -> np.ndarray | None:
    """Unit horizontal part of a push vector, or None if it has (almost) none."""
    horizontal = np.array([push[0], push[1], 0.0])
    norm = float(np.linalg.norm(horizontal))
    return None if norm < 1e-9 else horizontal / norm
