"""Proof attempt for the tracking-error bound: a forward-invariant Lyapunov sublevel set {e : eᵀPe <= c}.

Why: the agent tube ``Ref(t) ⊕ E`` is sound only if the tracking error stays in E for every input of the envelope;
``certificate.py`` only *measures* E. Here E is *proven* for the smooth 12-state error loop
``closed_loop_error_ode`` (all 12 noise components as inputs), by checking with outward-rounded interval arithmetic
(``uas_reach.interval``) every inequality of the following argument (docs/reachability.md, "Proof attempt:
Lyapunov sublevel set"):

1. Box hull. H = [-h, h] ⊇ {eᵀPe <= c}, with h_i² >= c (P⁻¹)_ii verified as ``P - (c/h_i²) E_ii ⪰ 0``.
2. Mean value form. Over Z = H x U (U: reference acceleration, wind, noise boxes) f(e, u) ∈ f(0) + [J](e, u), [J] the
   interval Jacobian of f over Z. Split [J] = J_c ± R (midpoint, radius), J_c = (J_e, J_u), R = (R_e, R_u).
3. Derivative bound, for e ∈ H, u ∈ U with V = eᵀPe:
   V̇ <= eᵀ(J_eᵀP + PJ_e)e + |e|ᵀS|e| + 2|Pe|ᵀb,  S = |P|R_e + R_eᵀ|P|,  b = |J_u|ū + R_u ū + |f(0)|.
   |e|ᵀS|e| <= σ eᵀDe (D = Q, diagonal; σ >= ρ(D^-½ S D^-½) by Collatz-Wielandt), and if
   N = -αP - (J_eᵀP + PJ_e) - σD ⪰ 0 (verified) then eᵀ(..)e + |e|ᵀS|e| <= -αV.
   2|Pe|ᵀb <= 2 sqrt(V) β, β² = bᵀ|P|b. So V̇ <= -αV + 2β sqrt(V) < 0 on V = c iff sqrt(c) > 2β/α.
4. Limits inactive. Over Z the smooth law's desired force keeps f_z >= FZ_FLOOR m g and its tilt within max_tilt
   (the tilt limit of ``tracking._law`` is the identity there) and every rotor thrust A⁻¹u within the rotor range
   (``actuators.saturate`` is the identity): the smooth model is what the vehicle flies inside the set.
P comes from the shifted Lyapunov equation (``lyapunov_matrix``); the proof uses it as given. Then no trajectory
that starts in the set leaves it while the inputs stay in U (V̇ < 0 wherever V = c), whatever the
inputs do (bang-bang included). A positive-definiteness check is Gershgorin on the interval congruence XᵀNX with X
the floating eigenvectors of N's midpoint (if XᵀNX is PD, X is nonsingular and N is PD).

What the model does NOT include (the proof does not cover it): the vehicle's 10 Hz sample-and-hold of the reference
(``SimVehicle``), a reference yaw rate, rotor lag (``motor_time_constant``). The reference acceleration is a box
input per axis (each axis up to ``max_accel``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.linalg

from uas_reach.interval import Interval, as_interval
from uas_reach.models import TrackingErrorBound, closed_loop_error_ode

N_STATES = 12


@dataclass(frozen=True)
class InputEnvelope:
    """Input box U the proof covers: per-axis reference acceleration and wind [m/s^2], noise per state (12)."""

    accel_bound: tuple[float, float, float]
    wind_bound: tuple[float, float, float]
    noise_bound: tuple[float, ...]

    def __post_init__(self) -> None:
        for name, n in (("accel_bound", 3), ("wind_bound", 3), ("noise_bound", N_STATES)):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != n or not all(math.isfinite(x) and x >= 0 for x in v):
                raise ValueError(f"lyapunov.{name}: must be {n} finite numbers >= 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)

    @property
    def half_widths(self) -> np.ndarray:
        """ū (18,): the input box is [-ū, ū] in the order of ``closed_loop_error_ode``'s inputs."""
        return np.array(self.accel_bound + self.wind_bound + self.noise_bound)

    def scaled(self, k: float) -> InputEnvelope:
        return InputEnvelope(*(tuple(k * x for x in v) for v in (self.accel_bound, self.wind_bound,
                                                                 self.noise_bound)))


@dataclass(frozen=True)
class LyapunovCertificate:
    """A closed proof: {eᵀPe <= level} is forward invariant under ``envelope`` (module docstring)."""

    P: np.ndarray = field(repr=False)
    level: float
    envelope: InputEnvelope
    box_half_widths: np.ndarray  # h (12,), proven: the set lies in [-h, h]
    bound: TrackingErrorBound  # proven horizontal radius / vertical / horizontal-velocity radius / vertical
    alpha: float  # verified decay rate of the linear part
    beta: float  # verified disturbance gain
    rotor_thrust_range: tuple[float, float]  # N, enclosure of every rotor's commanded thrust over the set x U
    tilt_tan_max: float  # enclosure of tan(tilt of the desired force) over the set x U


@dataclass(frozen=True)
class ProofAttempt:
    """Outcome of one check at one level: the figures either way, ``certificate`` only when every step held."""

    level: float
    alpha: float  # nan when the linear part could not be verified
    beta: float
    required_level: float  # (2β/α)^2: levels above it (and <= level) are invariant if the limits are inactive
    limits_inactive: bool
    failure: str  # "" when closed
    certificate: LyapunovCertificate | None = None


# ------------------------------------------------------------------------------------------ rigorous linear algebra
def certainly_positive_definite(n: Interval) -> bool:
    """Every symmetric matrix in ``n`` (k, k) is positive definite (Gershgorin on XᵀNX, module docstring)."""
    mid = 0.5 * (n.mid + n.mid.T)
    _, x = np.linalg.eigh(mid)
    t = as_interval(x.T) @ n @ as_interval(x)
    off = Interval._raw(np.where(np.eye(len(mid), dtype=bool), 0.0, t.lo),
                        np.where(np.eye(len(mid), dtype=bool), 0.0, t.hi))
    radius = off.mag.sum(axis=1)
    radius = np.nextafter(radius * (1 + 4 * len(mid) * np.finfo(float).eps), np.inf)  # the sum's rounding
    return bool((np.diag(t.lo) > radius).all())


def spectral_radius_upper(s: Interval) -> float:
    """Upper bound of ρ(S) for every entrywise non-negative S in ``s`` (Collatz-Wielandt: ρ <= max (Sx)_i / x_i)."""
    if (s.lo < 0).any():
        raise ValueError("lyapunov: spectral_radius_upper needs a non-negative matrix")
    w, v = np.linalg.eigh(0.5 * (s.mid + s.mid.T))
    x = np.abs(v[:, -1]) + 1e-9 * max(float(w[-1]), 1e-300)  # > 0 so that the quotient is defined
    ratio = (Interval(s.hi) @ as_interval(x)) / as_interval(x)
    return float(ratio.hi.max())


def lyapunov_matrix(a: np.ndarray, q: np.ndarray, shift: float = 0.0) -> np.ndarray:
    """P with (A + shift I)ᵀP + P(A + shift I) = -Q, so AᵀP + PA = -Q - 2 shift P: decay rate >= 2 shift in the
    P-metric (needs shift < the slowest mode's rate). Symmetrised; the proof uses P as given, rounding is harmless."""
    a = a + shift * np.eye(len(a))
    p = scipy.linalg.solve_continuous_lyapunov(a.T, -q)
    return 0.5 * (p + p.T)


# ------------------------------------------------------------------------------------------ the model
@lru_cache(maxsize=4)
def _error_loop(params, gains):
    return closed_loop_error_ode(params, gains, noise_components=tuple(range(N_STATES)))


@lru_cache(maxsize=4)
def _limit_functions(params, gains):
    """Interval functions of the smooth law over (e, u): desired force (3) and the commanded rotor thrusts (4)."""
    import sympy as sp

    from uas_reach.reach_nonlinear import _INTERVAL_MODULES
    from uas_sim.math_namespace import sympy_namespace
    from uas_sim.tracking import FlatnessTracker

    ode = _error_loop(params, gains)
    e = ode.x_syms
    a_ref, noise = ode.w_syms[0:3], ode.w_syms[6:18]
    seen = [ei + ni for ei, ni in zip(e, noise, strict=True)]
    g, m = gains, params.mass
    force = [m * (a_ref[0] - g.kp_xy * seen[0] - g.kd_xy * seen[3]),
             m * (a_ref[1] - g.kp_xy * seen[1] - g.kd_xy * seen[4]),
             m * (a_ref[2] - g.kp_z * seen[2] - g.kd_z * seen[5] + params.gravity)]
    u = FlatnessTracker(params, gains).control_law(seen, [0, 0, 0, 0, 0, 0, *a_ref, 0, 0], sympy_namespace())
    rotors = [sum(float(params.allocation_inv[i, j]) * u[j] for j in range(4)) for i in range(4)]
    z = list(e) + list(ode.w_syms)
    return sp.lambdify((z,), force + rotors, modules=_INTERVAL_MODULES, cse=True)


def linearisation(params, gains) -> tuple[np.ndarray, np.ndarray]:
    """A (12, 12), B (12, 18) of the error loop at e = 0, u = 0 (hover)."""
    ode = _error_loop(params, gains)
    j = ode.jacobian_interval(Interval(np.zeros(N_STATES)), Interval(np.zeros(ode.m)))
    return j.mid[:, :N_STATES], j.mid[:, N_STATES:]


def limits_over(params, gains, h: np.ndarray, u_bar: np.ndarray, splits: int = 1) -> tuple[bool, tuple, float]:
    """Whether tilt limit and rotor saturation are inactive over [-h, h] x [-ū, ū]; the rotor-thrust and tilt
    enclosures. ``splits`` bisects the attitude/rate box that many times per angle (tighter, 2^(3 splits) boxes)."""
    fn = _limit_functions(params, gains)
    lo_all, hi_all, tilt_max, ok = np.inf, -np.inf, 0.0, True
    edges = np.linspace(-1.0, 1.0, splits + 1)
    for i in range(splits):
        for j in range(splits):
            z_lo = np.concatenate([-h, -u_bar])
            z_hi = np.concatenate([h, u_bar])
            z_lo[6], z_hi[6] = edges[i] * h[6], edges[i + 1] * h[6]
            z_lo[7], z_hi[7] = edges[j] * h[7], edges[j + 1] * h[7]
            try:
                out = [as_interval(v) for v in fn([Interval(a, b) for a, b in zip(z_lo, z_hi, strict=True)])]
            except (ValueError, ZeroDivisionError):  # the desired force's enclosure reaches 0: tilt unbounded
                return False, (-math.inf, math.inf), math.inf
            fx, fy, fz = out[0:3]
            rot = Interval.stack(out[3:7])
            floor = 0.1 * params.mass * params.gravity  # tracking.FZ_FLOOR
            horiz = fx * fx + fy * fy
            tilt_tan = as_interval(math.tan(params.max_tilt))  # the float the tracker compares with
            tilt_ok = bool(fz.lo > floor) and bool(horiz.hi < ((fz * tilt_tan) ** 2).lo)
            rotor_ok = bool(rot.lo.min() >= params.rotor_thrust_min) and bool(rot.hi.max() <= params.rotor_thrust_max)
            ok = ok and tilt_ok and rotor_ok
            lo_all, hi_all = min(lo_all, float(rot.lo.min())), max(hi_all, float(rot.hi.max()))
            if fz.lo > 0:
                tilt_max = max(tilt_max, float(np.sqrt(horiz.hi) / fz.lo))
            else:
                tilt_max = math.inf
    return ok, (lo_all, hi_all), tilt_max


# ------------------------------------------------------------------------------------------ the proof
def box_hull(p: np.ndarray, level: float) -> np.ndarray:
    """h (12,) with {eᵀPe <= level} ⊆ [-h, h], each half-width verified (step 1 of the module docstring)."""
    h = np.sqrt(level * np.diag(np.linalg.inv(p))) * (1 + 1e-6) + 1e-12
    for i in range(N_STATES):
        if not certainly_positive_definite(as_interval(p) - _unit(i) * (as_interval(level) / as_interval(h[i]) ** 2)):
            raise ArithmeticError(f"lyapunov: could not verify the box hull in component {i}")
    return h


def _unit(*idx: int) -> np.ndarray:
    m = np.zeros((N_STATES, N_STATES))
    for i in idx:
        m[i, i] = 1.0
    return m


def projected_radius(p: np.ndarray, level: float, idx: tuple[int, ...]) -> float:
    """Verified r with ||e[idx]|| <= r on {eᵀPe <= level} (P ⪰ (level/r²) Σ E_ii)."""
    sel = list(idx)
    pinv = np.linalg.inv(p)[np.ix_(sel, sel)]
    r = math.sqrt(level * float(np.linalg.eigvalsh(pinv)[-1])) * (1 + 1e-6) + 1e-12
    if not certainly_positive_definite(as_interval(p) - _unit(*idx) * (as_interval(level) / as_interval(r) ** 2)):
        raise ArithmeticError(f"lyapunov: could not verify the radius of components {idx}")
    return r


def check_level(params, gains, envelope: InputEnvelope, p: np.ndarray, level: float, metric: np.ndarray,
                splits: int = 2) -> ProofAttempt:
    """Steps 1-4 of the module docstring at one level; a certificate only if every inequality is verified."""
    ode = _error_loop(params, gains)
    u_bar = envelope.half_widths
    h = box_hull(p, level)
    try:
        jac = ode.jacobian_interval(Interval(-h, h), Interval(-u_bar, u_bar))
    except (ValueError, ZeroDivisionError):  # the thrust-direction norm's enclosure reaches 0: the set is too large
        return ProofAttempt(level, math.nan, math.nan, math.inf, False, "set too large: the thrust can vanish")
    f0 = ode.f_interval(Interval(np.zeros(N_STATES)), Interval(np.zeros(ode.m)))
    j_c = jac.mid
    radius = jac.rad
    j_e, j_u = j_c[:, :N_STATES], j_c[:, N_STATES:]
    r_e, r_u = radius[:, :N_STATES], radius[:, N_STATES:]
    p_iv, p_abs = as_interval(p), as_interval(np.abs(p))
    s = p_abs @ as_interval(r_e)
    s = s + s.T
    d = np.asarray(metric, dtype=float)  # positive diagonal D of step 3 (the proof uses diag Q)
    d_half = as_interval(1.0 / np.sqrt(d))  # D^-1/2 (enclosure; σ bounds ρ of every matrix in the enclosure)
    scaled = Interval._raw(np.maximum(s.lo, 0.0), s.hi) * (d_half.reshape(-1, 1) * d_half.reshape(1, -1))
    scaled = Interval._raw(np.maximum(scaled.lo, 0.0), scaled.hi)
    sigma = spectral_radius_upper(scaled)
    lin = as_interval(j_e.T) @ p_iv + p_iv @ as_interval(j_e)
    m = -lin - as_interval(np.diag(d)) * sigma
    # largest α with m - αP ⪰ 0 (generalised eigenvalue of the midpoint), backed off 1 % and then verified
    alpha_star = float(scipy.linalg.eigh(0.5 * (m.mid + m.mid.T), p, eigvals_only=True)[0])
    b = as_interval(np.abs(j_u)) @ as_interval(u_bar) + as_interval(r_u) @ as_interval(u_bar) + as_interval(f0.mag)
    beta_iv = _sqrt_quad(b.hi, p_abs)
    beta = float(beta_iv.hi)
    ok_limits, rotor_range, tilt = limits_over(params, gains, h, u_bar, splits)
    if alpha_star <= 0:
        return ProofAttempt(level, math.nan, beta, math.inf, ok_limits,
                            f"no decay: the Jacobian's spread over the set (σ = {sigma:.3g}) beats the linear part")
    alpha = 0.99 * alpha_star
    if not certainly_positive_definite(m - p_iv * alpha):
        return ProofAttempt(level, math.nan, beta, math.inf, ok_limits, "could not verify the decay matrix PD")
    need = (as_interval(2.0) * beta_iv / as_interval(alpha)) ** 2
    required = float(need.hi)
    failure = ""
    if not required < level:
        failure = f"disturbance wins: (2β/α)² = {required:.4g} >= level {level:.4g}"
    elif not ok_limits:
        failure = f"limits active over the set: rotor thrust in [{rotor_range[0]:.3f}, {rotor_range[1]:.3f}] N, " \
                  f"desired-force tilt tan <= {tilt:.3f}"
    cert = None
    if not failure:
        bound = TrackingErrorBound(projected_radius(p, level, (0, 1)), float(h[2]),
                                   projected_radius(p, level, (3, 4)), float(h[5]))
        cert = LyapunovCertificate(p, level, envelope, h, bound, alpha, beta, rotor_range, tilt)
    return ProofAttempt(level, alpha, beta, required, ok_limits, failure, cert)


def _sqrt_quad(b: np.ndarray, p_abs: Interval) -> Interval:
    """sqrt(bᵀ|P|b) enclosure for b >= 0."""
    bi = as_interval(b)
    q = (bi.reshape(1, -1) @ p_abs @ bi.reshape(-1, 1)).reshape(())
    root_lo, root_hi = np.sqrt(np.maximum(q.lo, 0.0)), np.sqrt(q.hi)  # sqrt is correctly rounded (IEEE 754)
    return Interval._raw(np.nextafter(root_lo, -np.inf), np.nextafter(root_hi, np.inf))


def default_q(weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)) -> np.ndarray:
    """Q = diag(position, vertical position, velocity, vertical velocity, angles, rates weights per component)."""
    wp, wz, wv, wvz, wa, wr = weights
    return np.diag([wp, wp, wz, wv, wv, wvz, wa, wa, wa, wr, wr, wr])


#: Q weights (position, vertical, velocity, vertical velocity, angles, rates) and the Lyapunov shift, from a small
#: search on the packaged gains (docs/reachability.md, "Proof attempt"): the pair that closed for the largest
#: envelope scale (shifts 0 / 1 / 2 / 2.4 s^-1 tried; the slowest mode of A decays at 2.62 s^-1).
DEFAULT_Q_WEIGHTS = (1.0, 1.0, 1.0, 1.0, 30.0, 0.3)
DEFAULT_SHIFT = 1.0


def prove(params, gains, envelope: InputEnvelope, q_weights: tuple[float, ...] = DEFAULT_Q_WEIGHTS,
          levels: np.ndarray | None = None, shrink_rounds: int = 4,
          shift: float = DEFAULT_SHIFT) -> tuple[LyapunovCertificate | None, list]:
    """Try to prove an invariant sublevel set: P from ``lyapunov_matrix(A, Q, shift)``; the first level of
    ``levels`` (ascending) at which every step holds, then ``shrink_rounds`` re-proofs at 1.05 (2β/α)² (smaller set,
    tighter bounds). Returns
    the certificate of the smallest closed level (None if none closed) and every attempt (the evidence)."""
    a, _ = linearisation(params, gains)
    q = default_q(q_weights)
    p = lyapunov_matrix(a, q, shift)
    attempts: list[ProofAttempt] = []
    best: LyapunovCertificate | None = None
    for level in np.logspace(-12, 0, 25) if levels is None else levels:
        att = check_level(params, gains, envelope, p, float(level), np.diag(q))
        attempts.append(att)
        if att.certificate is not None:
            best = att.certificate
            break
    for _ in range(shrink_rounds if best is not None else 0):
        att = check_level(params, gains, envelope, p, 1.05 * attempts[-1].required_level, np.diag(q))
        attempts.append(att)
        if att.certificate is None or att.level >= best.level:
            break
        best = att.certificate
    return best, attempts
