"""The seed paper's potential function J_a and its analytic gradient.

Seed paper, "Potential Function":

    J_a(x_a) = Σ_i b_i f(x_a, x_ai, v_ri)⁻¹ + g(x_a, x_m, v_m)⁻¹ + ‖x_a − x_γa‖²,     x_a ∈ ℝ³ \\ O
    f = (x_a − x_ai)ᵀ P D Pᵀ (x_a − x_ai),  P orthonormal, first column v_r/‖v_r‖,  D = diag(‖v_r‖, 1, 1)

Because P is orthonormal with first column u = v_r/‖v_r‖, P D Pᵀ = I + (D_11 − 1) u uᵀ whatever o_1, o_2 are,
so f = ‖d‖² + (D_11 − 1)(u·d)² and ∇f = 2 (d + (D_11 − 1)(u·d) u). That is what is computed here, vectorised
over neighbours. Decisions (docs/controller.md):

* D_11 = max(‖v_r‖ / speed_unit, min_axis): dimensionless, floored so P D Pᵀ stays positive definite.
* below ``blend_speed`` the well blends to isotropic, M = I + w (D_11 − 1) u uᵀ with w = smoothstep(‖v_r‖/blend),
  so M is continuous at v_r = 0 where u is undefined. Eigenvalues stay in [min(D_11, 1), max(D_11, 1)].
* weights k_a, k_m, k_γ (all 1 in the paper; k_a = agent_push · separation³) and one term g per piloted aircraft
  (the paper writes one).
* static obstacles: U_o = k_o (1/δ − 1/δ0)² for δ < δ0, δ = distance to the prism minus a margin; J = ∞ in O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uas_controller.config import PotentialConfig
from uas_controller.obstacles import Prism

_F_FLOOR = 1e-9      # [m^2] f below this is treated as this (coincident positions): finite but huge
_DELTA_FLOOR = 1e-2  # [m] obstacle distance used for the gradient once inside the margin


@dataclass(frozen=True)
class Movers:
    """Other vehicles: positions ``pos`` (N×3, m, ENU) and velocities ``vel`` (N×3, m/s, ENU)."""

    pos: np.ndarray
    vel: np.ndarray

    @classmethod
    def empty(cls) -> Movers:
        return cls(np.zeros((0, 3)), np.zeros((0, 3)))

    @classmethod
    def of(cls, pos: Sequence[Sequence[float]], vel: Sequence[Sequence[float]]) -> Movers:
        p = np.asarray(pos, dtype=float).reshape(-1, 3)
        v = np.asarray(vel, dtype=float).reshape(-1, 3)
        if p.shape != v.shape:
            raise ValueError(f"movers.vel: shape {v.shape} does not match pos {p.shape}")
        return cls(p, v)

    def __len__(self) -> int:
        return int(self.pos.shape[0])


@dataclass(frozen=True)
class Evaluation:
    """J_a at one point, its gradient (3,) and the gradient of each term (for escape logic and logging)."""

    value: float
    gradient: np.ndarray
    grad_attract: np.ndarray
    grad_agents: np.ndarray
    grad_aircraft: np.ndarray
    grad_obstacles: np.ndarray

    @property
    def grad_repulsive(self) -> np.ndarray:
        return self.grad_agents + self.grad_aircraft + self.grad_obstacles


def well_coefficients(v_rel: np.ndarray, speed_unit: float, min_axis: float,
                      blend_speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions u (N×3) and coefficients c (N,) with P D Pᵀ = I + c u uᵀ (blended near v_r = 0)."""
    v_rel = np.asarray(v_rel, dtype=float).reshape(-1, 3)
    speed = np.linalg.norm(v_rel, axis=1)
    safe = np.where(speed > 0.0, speed, 1.0)
    u = np.where(speed[:, None] > 0.0, v_rel / safe[:, None], 0.0)
    d11 = np.maximum(speed / speed_unit, min_axis)
    t = np.clip(speed / blend_speed, 0.0, 1.0)
    w = t * t * (3.0 - 2.0 * t)
    return u, w * (d11 - 1.0)


def well_matrix(v_rel: np.ndarray, speed_unit: float, min_axis: float, blend_speed: float) -> np.ndarray:
    """The 3×3 matrix P D Pᵀ of f (or g) for one relative velocity (3,)."""
    u, c = well_coefficients(v_rel, speed_unit, min_axis, blend_speed)
    return np.eye(3) + c[0] * np.outer(u[0], u[0])


def well_terms(x: np.ndarray, centres: np.ndarray, u: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f_i = d_iᵀ M_i d_i (N,) and ∇_x f_i (N×3) for d_i = x − centre_i, M_i = I + c_i u_i u_iᵀ."""
    d = x[None, :] - centres
    ud = np.einsum("ij,ij->i", u, d)
    f = np.einsum("ij,ij->i", d, d) + c * ud * ud
    grad = 2.0 * (d + (c * ud)[:, None] * u)
    return f, grad


class Potential:
    """J_a for one agent; ``evaluate`` returns the value and the analytic gradient together.

    ``separation`` [m] sets k_a = agent_push · separation³ (``ControllerConfig.agent_weight``)."""

    def __init__(self, config: PotentialConfig, separation: float, obstacles: Sequence[Prism] = ()) -> None:
        if not (np.isfinite(separation) and separation > 0.0):
            raise ValueError(f"controller.separation: must be > 0, got {separation}")
        self.config = config
        self.agent_weight = config.agent_push * separation**3
        self.obstacles = tuple(obstacles)

    def evaluate(self, x: np.ndarray, v_a: np.ndarray, carrot: np.ndarray | None, agents: Movers,
                 aircraft: Movers) -> Evaluation:
        """J_a(x) and ∇J_a(x) given the agent's velocity v_a (for v_r), the carrot x_γa (None: no attraction),
        the other agents (b_i from the communication radius) and the piloted aircraft."""
        cfg = self.config
        x = np.asarray(x, dtype=float)
        value = 0.0
        grad_attract = np.zeros(3)
        if carrot is not None:
            e = x - np.asarray(carrot, dtype=float)
            value += cfg.attract_weight * float(e @ e)
            grad_attract = 2.0 * cfg.attract_weight * e
        j_agents, grad_agents = self._wells(x, v_a, agents, self.agent_weight, cfg.agent_speed_unit,
                                            cfg.comm_radius)
        j_aircraft, grad_aircraft = self._wells(x, v_a, aircraft, cfg.aircraft_weight, cfg.aircraft_speed_unit,
                                                None)
        j_obst, grad_obst = self._obstacles(x)
        value += j_agents + j_aircraft + j_obst
        gradient = grad_attract + grad_agents + grad_aircraft + grad_obst
        return Evaluation(value, gradient, grad_attract, grad_agents, grad_aircraft, grad_obst)

    def _wells(self, x: np.ndarray, v_a: np.ndarray, movers: Movers, weight: float, speed_unit: float,
               radius: float | None) -> tuple[float, np.ndarray]:
        """Σ weight·b_i / f_i and its gradient, with v_ri = v_a − v_i (f is even in v_r, so the sign is moot)."""
        if len(movers) == 0:
            return 0.0, np.zeros(3)
        pos, vel = movers.pos, movers.vel
        if radius is not None:  # b_i: Boolean "agent i is within the communication radius"
            near = np.einsum("ij,ij->i", x - pos, x - pos) <= radius * radius
            if not near.any():
                return 0.0, np.zeros(3)
            pos, vel = pos[near], vel[near]
        u, c = well_coefficients(np.asarray(v_a, dtype=float)[None, :] - vel, speed_unit, self.config.min_axis,
                                 self.config.blend_speed)
        f, grad_f = well_terms(x, pos, u, c)
        f = np.maximum(f, _F_FLOOR)
        value = float(np.sum(weight / f))
        grad = -np.sum((weight / (f * f))[:, None] * grad_f, axis=0)
        return value, grad

    def _obstacles(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Σ_o k_o (1/δ − 1/δ0)² (δ < δ0) and its gradient; ∞ (gradient pointing out) inside O ⊕ margin."""
        cfg = self.config
        value, grad = 0.0, np.zeros(3)
        for prism in self.obstacles:
            nearest = prism.nearest_point(x)
            away = x - nearest
            dist = float(np.linalg.norm(away))
            delta = dist - cfg.obstacle_margin
            if delta >= cfg.obstacle_influence:
                continue
            if dist > 0.0:
                direction = away / dist
            else:  # strictly inside a prism: every prism can be left upwards
                direction = np.array([0.0, 0.0, 1.0])
            if delta <= 0.0:
                value = np.inf
            delta_g = max(delta, _DELTA_FLOOR)
            inv = 1.0 / delta_g - 1.0 / cfg.obstacle_influence
            if np.isfinite(value):
                value += cfg.obstacle_weight * inv * inv
            grad += -2.0 * cfg.obstacle_weight * inv / (delta_g * delta_g) * direction
        return value, grad

    def formation(self, x: np.ndarray, v_a: np.ndarray, slot: np.ndarray, others: Movers, other_slots: np.ndarray,
                  weight: float, saturation: float) -> tuple[float, np.ndarray]:
        """J_f and ∇J_f (formation_term) with the agent wells' weight, radius and shapes (relative velocities)."""
        cfg = self.config
        u, c = well_coefficients(np.asarray(v_a, float)[None, :] - others.vel, cfg.agent_speed_unit, cfg.min_axis,
                                 cfg.blend_speed)
        return formation_term(x, slot, others.pos, other_slots, weight, saturation, self.agent_weight,
                              cfg.comm_radius, u, c)

    def in_obstacle(self, x: np.ndarray) -> bool:
        """True if x is inside O enlarged by the margin (where J_a is infinite)."""
        m = self.config.obstacle_margin
        return any(float(np.linalg.norm(x - p.nearest_point(x))) <= m for p in self.obstacles)


def gradient_bound_ratio(min_axis: float, max_axis: float, samples: int = 181) -> tuple[float, float]:
    """min and max over directions d (unit) and D_11 ∈ [min_axis, max_axis] of ‖M d‖ / (dᵀ M d)².

    ‖∇(k / dᵀMd)‖ = 2k ‖M d‖ / (dᵀMd)² = 2k/r³ · ratio for ‖d‖ = r; so these bound every well's gradient at
    distance r from its centre. Used to check that the aircraft term dominates (ControllerConfig validation).
    """
    theta = np.linspace(0.0, np.pi / 2.0, samples)
    cos2, sin2 = np.cos(theta) ** 2, np.sin(theta) ** 2
    lo, hi = np.inf, 0.0
    for d11 in np.linspace(min_axis, max_axis, samples):
        ratio = np.sqrt(d11 * d11 * cos2 + sin2) / (d11 * cos2 + sin2) ** 2
        lo, hi = min(lo, float(ratio.min())), max(hi, float(ratio.max()))
    return lo, hi



def formation_term(x: np.ndarray, slot: np.ndarray, others: np.ndarray, other_slots: np.ndarray, weight: float,
                   saturation: float, agent_weight: float, comm_radius: float, u: np.ndarray | None = None,
                   c: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """The formation term J_f of J_a during a formation transit (docs/controller.md, "Formation transit") and ∇J_f.

    For each other member j within ``comm_radius`` (the b_j of the agent wells), with the relative error
    e_j = (x − x_j) − (x_slot − x_slot,j), the nominal offset δ_j = x_slot − x_slot,j and M_j = I + c_j u_j u_jᵀ
    the shape of j's agent well (well_coefficients of the relative velocity; isotropic when u, c are None):

        J_f = Σ_j k_f h(‖e_j‖) − w_jᵀ e_j,   h(r) = r² (r ≤ ρ), 2ρr − ρ² (r > ρ),   w_j = ∇_x (k_a / f_j) at δ_j
        ∇J_f = Σ_j 2 k_f e_j min(1, ρ/‖e_j‖) − w_j,        w_j = −k_a ∇f_j(δ_j) / f_j(δ_j)²,  f_j(d) = dᵀ M_j d

    The first part pulls the agent toward its place *relative to its neighbours* (it speeds up the convergence of
    the shape, not of the whole formation); the second cancels j's agent well at the nominal offset, so the slots
    are an equilibrium of J_a although the agent wells only push — with the well's own shape, since a relative
    speed above `blend_speed` elongates a well up to 12× (gradient_bound_ratio) and the uncancelled difference
    shook a 30 m wedge by ±2 m. x, slot (3,); others, other_slots (N×3) [m ENU]; u (N×3), c (N,)."""
    x, slot = np.asarray(x, float), np.asarray(slot, float)
    pos, slots = np.asarray(others, float).reshape(-1, 3), np.asarray(other_slots, float).reshape(-1, 3)
    near = np.einsum("ij,ij->i", x - pos, x - pos) <= comm_radius * comm_radius
    if not near.any():
        return 0.0, np.zeros(3)
    u = np.zeros((len(pos), 3)) if u is None else np.asarray(u, float).reshape(-1, 3)
    c = np.zeros(len(pos)) if c is None else np.asarray(c, float).reshape(-1)
    delta = slot - slots[near]
    e = (x - pos[near]) - delta
    r = np.linalg.norm(e, axis=1)
    h = np.where(r <= saturation, r * r, 2.0 * saturation * r - saturation * saturation)
    scale = np.minimum(1.0, saturation / np.maximum(r, 1e-12))
    f, grad_f = well_terms(np.zeros(3), -delta, u[near], c[near])     # f_j(δ_j), ∇f_j(δ_j)
    w = -agent_weight * grad_f / np.maximum(f, _F_FLOOR)[:, None] ** 2
    value = float(weight * h.sum() - np.einsum("ij,ij->", w, e))
    grad = np.sum(2.0 * weight * scale[:, None] * e - w, axis=0)
    return value, grad
