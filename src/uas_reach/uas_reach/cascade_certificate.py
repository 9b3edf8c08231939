"""Cascade (small-gain) proof of the tracking-error bound, in geometric coordinates relative to the desired thrust.

Why a second proof: the Lyapunov proof on the 12-state Euler-angle error loop (``lyapunov_certificate.py``) cannot
close — with |a_ref| = 3 m/s² the attitude is ~17° from the hover point it is linearised about. Here nothing is
linearised about hover. The loop is split into three blocks, each an *exact* second-order system with bounded
perturbations (docs/reachability.md, "Proof attempt: cascade"), and the product of three Lyapunov sublevel sets is
shown forward invariant: on each face (one block at its level, the others inside theirs) that block's V decreases,
with every perturbation bounded over the whole product set. Every inequality is evaluated in outward-rounded
interval arithmetic (``uas_reach.interval``).

Notation (ENU, per unit mass): s/m = a_c(t) - K_p e - K_d ė + g e3 is the *smooth* desired force (a_c: the reference
acceleration linearly interpolated between samples, |ȧ_c| <= max_jerk); ŝ = s/|s|; the controller computes
f/m = s/m + η from the held reference and noisy state; b3 the body z axis, v3 = ḃ3 = q b1 - p b2.

* Translation (exact): ë = -K_p e - K_d ė + ν, ν = Δ + w + η_noise + η_hold, Δ = (F/m) b3 - f/m,
  |Δ| <= |f/m| (|b3 - b̂3_d| + ε_R)   (F = f·b̂3 uses the measured attitude; ε_R >= |R̂ - R| = sum of angle noises).
* Attitude (exact, derived from the tracker's reduced-attitude law; yaw-independent):
  ξ = b3 - ŝ,  ξ̇ = v3 - dŝ/dt,  v̇3 = -k ξ - c v3 + [k |ξ|²/2 b3 + k P(b̂3_d - ŝ) + r J v3 - |v3|² b3 + γ],
  |dŝ/dt| <= |ṡ/m| / |s/m|,  ṡ/m = ȧ_c + K_d K_p e + (K_d² - K_p) ė - K_d ν.
* Yaw rate: |r| <= R on its face, because the yaw law's damping dominates (|e_R3| <= 1) whatever the mixer's yaw
  scaling λ >= λ_min does.
Lemma (each block): x' = y - u1, y' = -k x - c y + u2 in R^n, V = (k + bc)|x|² + 2b x·y + |y|²:
V' <= -α V + 2((k+bc)|x| + b|y|)|u1| + 2(b|x| + |y|)|u2|; on V = L, |x| <= κx √L, |y| <= κy √L.
Then the tilt limit and rotor saturation (roll/pitch and collective; the yaw part may be scaled) are shown inactive
over the set, so the law analysed is what flies.

Covered: reference |a| <= max_accel with |a_{k+1} - a_k| <= max_jerk T, sampled and held every T (zero-order hold,
as ``uas_sim.SimVehicle`` does, or extrapolated), |v_h| <= max_speed, |v_z| <= the climb/descent rates, reference
yaw rate <= yaw_rate, wind and noise within their per-axis bounds (any switching). Not covered: rotor lag, the
agent's leash (it acts only when the error exceeds it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uas_reach.interval import Interval, as_interval
from uas_reach.interval import cos as icos
from uas_reach.interval import sin as isin
from uas_reach.interval import sqrt as isqrt
from uas_reach.models import TrackingErrorBound

HOLDS = ("zero_order", "extrapolated")


@dataclass(frozen=True)
class CascadeEnvelope:
    """What the proof covers (SI). ``max_jerk`` bounds the change of the reference acceleration between samples."""

    max_accel: float
    max_jerk: float
    max_speed: float
    max_vertical_speed: float
    reference_period: float
    hold: str = "zero_order"
    yaw_rate: float = 1.0  # rad/s, the agent's DescentConfig.yaw_rate_max
    wind_bound: tuple[float, float, float] = (0.7, 0.7, 0.3)
    noise_bound: tuple[float, ...] = (0.05,) * 3 + (0.05,) * 3 + (0.01,) * 3 + (0.02,) * 3

    def __post_init__(self) -> None:
        for name in ("max_accel", "max_jerk", "max_speed", "max_vertical_speed", "reference_period", "yaw_rate"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"cascade.{name}: must be a finite number >= 0, got {v!r}")
        if self.hold not in HOLDS:
            raise ValueError(f"cascade.hold: must be one of {HOLDS}, got {self.hold!r}")
        w, n = tuple(map(float, self.wind_bound)), tuple(map(float, self.noise_bound))
        if len(w) != 3 or len(n) != 12 or not all(math.isfinite(x) and x >= 0 for x in w + n):
            raise ValueError("cascade.wind_bound / noise_bound: 3 and 12 finite numbers >= 0")
        object.__setattr__(self, "wind_bound", w)
        object.__setattr__(self, "noise_bound", n)

    def scaled(self, **factors: float) -> CascadeEnvelope:
        """A copy with fields multiplied (wind/noise as a whole): ``scaled(max_speed=0.5, noise_bound=0.1)``."""
        kw = {}
        for k, f in factors.items():
            v = getattr(self, k)
            kw[k] = tuple(f * x for x in v) if isinstance(v, tuple) else f * v
        return CascadeEnvelope(**{**self.__dict__, **kw})


@dataclass(frozen=True)
class Block:
    """One second-order block of the lemma: V = a|x|² + 2b x·y + |y|², a = k + bc; verified decay rate alpha."""

    k: float
    c: float
    b: float
    a: Interval
    alpha: float
    kx: Interval  # |x| <= kx sqrt(L)
    ky: Interval  # |y| <= ky sqrt(L)


def block(k: float, c: float, b: float) -> Block:
    """The lemma's constants for gains (k, c) and cross weight b (0 < b < c), alpha verified in intervals."""
    if not 0 < b < c:
        raise ValueError(f"cascade: cross weight b must be in (0, c={c}), got {b}")
    kk, cc, bb = as_interval(k), as_interval(c), as_interval(b)
    a = kk + bb * cc
    det = a - bb * bb
    if not det.lo > 0:
        raise ValueError("cascade: V not positive definite")
    # largest alpha with diag(2bk, 2(c-b)) - alpha P PSD, from the float pencil, shrunk, then verified
    p = np.array([[a.mid, b], [b, 1.0]])
    d = np.diag([2 * b * k, 2 * (c - b)])
    alpha = 0.999 * float(np.min(np.linalg.eigvals(np.linalg.solve(p, d)).real))
    al = as_interval(alpha)
    m11 = 2 * bb * kk - al * a
    m22 = 2 * (cc - bb) - al
    mdet = m11 * m22 - (al * bb) * (al * bb)
    if not (alpha > 0 and m11.lo > 0 and mdet.lo >= 0):
        raise ValueError("cascade: decay rate not verified")
    return Block(k, c, b, a, alpha, isqrt(1.0 / det), isqrt(a / det))


def face_margin(blk: Block, level: Interval, u1: Interval, u2: Interval, extra: Interval | float = 0.0) -> Interval:
    """-alpha L + 2(a kx + b ky) sqrt(L) u1 + 2(b kx + ky) sqrt(L) u2 + extra: < 0 means V decreases on V = L."""
    r = isqrt(level)
    return (-blk.alpha * level + 2 * (blk.a * blk.kx + blk.b * blk.ky) * r * u1
            + 2 * (blk.b * blk.kx + blk.ky) * r * u2 + extra)


@dataclass(frozen=True)
class CascadeResult:
    """Outcome: ``proven`` and, if so, the levels and the bound; ``reason`` says which check failed otherwise."""

    proven: bool
    reason: str
    bound: TrackingErrorBound | None
    levels: tuple[float, float, float]  # horizontal, vertical, attitude
    yaw_rate_bound: float
    attitude_error: float  # |b3 - ŝ| (chord) bound
    thrust_vector_error: float  # D, the bound of |Δ| [m/s^2]
    details: dict


def _norm2(x: float, y: float) -> float:
    """Upper bound of sqrt(x² + y²), outward rounded."""
    return float(isqrt(as_interval(x) * x + as_interval(y) * y).hi)


def _quantities(params, gains, env: CascadeEnvelope, lv: Interval, blocks: tuple[Block, Block, Block], R: float):
    """Bounds over the product set {V_h <= L_h, V_z <= L_z, V_a <= L_a, |r| <= R} (intervals; .hi is the bound)."""
    bh, bz, ba = blocks
    g, T = params.gravity, env.reference_period
    kph, kdh, kpz, kdz = gains.kp_xy, gains.kd_xy, gains.kp_z, gains.kd_z
    k, c = gains.k_att[0], gains.k_rate[0]
    n = env.noise_bound
    np_h, nv_h = _norm2(n[0], n[1]), _norm2(n[3], n[4])
    np_z, nv_z = n[2], n[5]
    eps_r = as_interval(n[6]) + n[7] + n[8]  # |R̂ - R|_2 <= sum of the Euler-angle errors
    nw_h, nw_z = _norm2(n[9], n[10]), n[11]
    Eh, Vh = bh.kx * isqrt(lv[0]), bh.ky * isqrt(lv[0])
    Ez, Vz = bz.kx * isqrt(lv[1]), bz.ky * isqrt(lv[1])
    X, Y = ba.kx * isqrt(lv[2]), ba.ky * isqrt(lv[2])
    amax = as_interval(env.max_accel)
    # η: noise, hold, interpolation of the reference acceleration
    eta_n_h = kph * as_interval(np_h) + kdh * nv_h
    eta_n_z = kpz * as_interval(np_z) + kdz * nv_z
    if env.hold == "zero_order":
        eta_hold_h = kph * (as_interval(env.max_speed) * T + 0.5 * amax * T * T) + kdh * amax * T
        eta_hold_z = kpz * (as_interval(env.max_vertical_speed) * T + 0.5 * amax * T * T) + kdz * amax * T
    else:
        eta_hold_h = eta_hold_z = as_interval(0.0)
    interp = as_interval(env.max_jerk) * T  # |a_k - a_c(t)|, in the controller's force only (cancels in ν)
    eta = isqrt((eta_n_h + eta_hold_h) ** 2 + (eta_n_z + eta_hold_z) ** 2) + interp
    # |s/m| bounds: |a_c + g e3| in [g - amax, g + amax]
    sh_max = amax + kph * Eh + kdh * Vh
    s_min = g - amax - kpz * Ez - kdz * Vz
    s_max = g + amax + kph * Eh + kdh * Vh + kpz * Ez + kdz * Vz
    if not s_min.lo > eta.hi:
        return None, "the desired force may vanish (|s/m| <= |η|)"
    theta = eta / (s_min - eta)  # chord(ŝ, b̂3_d) <= |η| / min(|s/m|, |f/m|)
    f_max = s_max + eta
    chord = X + theta  # |b3 - b̂3_d|
    D = f_max * (chord + eps_r)
    nu_h = D + _norm2(*env.wind_bound[:2]) + eta_n_h + eta_hold_h
    nu_z = D + env.wind_bound[2] + eta_n_z + eta_hold_z
    sdot = (as_interval(env.max_jerk) + kdh * kph * Eh + abs(kdh * kdh - kph) * Vh + kdh * nu_h
            + kdz * kpz * Ez + abs(kdz * kdz - kpz) * Vz + kdz * nu_z)
    rho = sdot / s_min
    # tilt of b̂3 (for the reference-yaw-rate term of the rate error) and the gyroscopic mismatch
    sin_tilt = sh_max / s_min + X + eps_r
    J = np.diag(params.inertia)
    jr = float(J.max() / J.min())
    w_abs = isqrt(Y * Y + R * R)
    gyro = jr * (as_interval(nw_h) + nw_z) * (2 * w_abs + nw_h + nw_z)
    gamma = k * eps_r + c * (as_interval(nw_h) + env.yaw_rate * sin_tilt) + gyro
    u2_att = k * theta + gamma  # perturbations of any direction
    # terms whose direction is known (v3 ⊥ b3, J v3 ⊥ v3, ξ·b3 = |ξ|²/2): only their product with 2bξ is left
    extra_att = ba.b * k * X ** 4 / 2 + 2 * ba.b * R * X * Y + ba.b * X * X * Y * Y
    return dict(Eh=Eh, Vh=Vh, Ez=Ez, Vz=Vz, X=X, Y=Y, eta=eta, theta=theta, s_min=s_min, s_max=s_max,
                sh_max=sh_max, f_max=f_max, chord=chord, eps_r=eps_r, D=D, nu_h=nu_h, nu_z=nu_z, rho=rho,
                u2_att=u2_att, extra_att=extra_att, nw_h=nw_h, nw_z=nw_z, w_abs=w_abs, sin_tilt=sin_tilt), ""


def _limits_inactive(params, gains, env: CascadeEnvelope, q: dict, R: float) -> tuple[bool, str, float]:
    """Tilt limit and rotor saturation (roll/pitch, collective) inactive over the set; returns λ_min of the yaw."""
    g, m = params.gravity, params.mass
    amax = env.max_accel
    kph, kdh, kpz, kdz = gains.kp_xy, gains.kd_xy, gains.kp_z, gains.kd_z
    ph = kph * q["Eh"] + kdh * q["Vh"] + q["eta"]
    pz = kpz * q["Ez"] + kdz * q["Vz"] + q["eta"]
    tan_tilt = math.tan(params.max_tilt)
    # worst direction of the reference acceleration a = amax (sin t, -cos t), t in [0, pi/2]: 64 pieces
    t = Interval(np.linspace(0, math.pi / 2, 65)[:-1], np.linspace(0, math.pi / 2, 65)[1:])
    fz = g - amax * icos(t) - pz
    if not (fz.lo > 0.1 * g).all():  # tracking.FZ_FLOOR
        return False, "vertical desired force may fall below the tilt limit's floor", 0.0
    if not ((fz * tan_tilt - amax * isin(t) - ph).lo > 0).all():
        return False, "the desired force may exceed max_tilt", 0.0
    # rotors: F = m f·b̂3, |ê_R| <= chord(b̂3, b̂3_d), rate error, moments, allocation
    ch = q["chord"] + q["eps_r"]
    f_min = q["s_min"] - q["eta"]
    F = Interval(m * (f_min * (1 - ch * ch / 2)).lo, m * q["f_max"].hi)
    k, c = gains.k_att[0], gains.k_rate[0]
    ew = q["Y"] + q["nw_h"] + env.yaw_rate * q["sin_tilt"]
    J = np.diag(params.inertia)
    w_hat = q["w_abs"] + q["nw_h"] + q["nw_z"]
    gyro_h = float(np.max(np.abs(J[:, None] - J[None, :]))) * w_hat * w_hat
    mh = float(J[:2].max()) * (k * ch + c * ew) + gyro_h
    Mh = Interval(-mh.hi, mh.hi)
    Ai = params.allocation_inv
    d = Mh * float(np.abs(Ai[:, 1]).max()) + Mh * float(np.abs(Ai[:, 2]).max())  # |d_i| bound
    dmax = d.hi
    fmin, fmax = params.rotor_thrust_min, params.rotor_thrust_max
    if not (2 * dmax <= fmax - fmin and F.lo >= 4 * (fmin + dmax) and F.hi <= 4 * (fmax - dmax)):
        return False, (f"rotor saturation may be active (collective {F.lo:.2f}..{F.hi:.2f} N, "
                       f"roll/pitch rotor differential {dmax:.2f} N)"), 0.0
    # yaw: the mixer scales the yaw part by λ = min(1, room / |yaw differential|)
    room = min(float(fmax - (F.hi / 4 + dmax)), float(F.lo / 4 - dmax - fmin))
    k3, c3 = gains.k_att[2], gains.k_rate[2]
    m3 = J[2] * (k3 + c3 * (R + q["nw_z"] + env.yaw_rate)) + gyro_h
    dy = m3 * float(np.abs(Ai[:, 3]).max())
    lam = min(1.0, room / float(dy.hi))
    return lam > 0, "" if lam > 0 else "no room for yaw", lam


def best_cross_weight(k: float, c: float, rate_input: bool) -> float:
    """The b in (0, c) that minimises the lemma's gain to |x| (from u1 if ``rate_input``, else from u2), 63 tries."""
    def gain(b: float) -> float:
        blk = block(k, c, b)
        w = blk.a * blk.kx + blk.b * blk.ky if rate_input else blk.b * blk.kx + blk.ky
        return float((2 * blk.kx * w / blk.alpha).hi)
    return min((c * i / 64 for i in range(1, 64)), key=gain)


def prove(params, gains, env: CascadeEnvelope, b: tuple[float, float, float] | None = None,
          iterations: int = 200, growth: float = 1.02) -> CascadeResult:
    """Search levels by fixed-point iteration, then verify every face condition at the final levels."""
    if gains.k_att[0] != gains.k_att[1] or gains.k_rate[0] != gains.k_rate[1] or gains.kp_xy <= 0:
        raise ValueError("cascade: needs equal roll/pitch gains (the attitude block is isotropic)")
    b = b or (best_cross_weight(gains.kp_xy, gains.kd_xy, False), best_cross_weight(gains.kp_z, gains.kd_z, False),
              best_cross_weight(gains.k_att[0], gains.k_rate[0], True))
    blocks = (block(gains.kp_xy, gains.kd_xy, b[0]), block(gains.kp_z, gains.kd_z, b[1]),
              block(gains.k_att[0], gains.k_rate[0], b[2]))
    k3, c3 = gains.k_att[2], gains.k_rate[2]
    R = (k3 + c3 * (env.noise_bound[11] + env.yaw_rate)) / c3 * growth + 1e-3
    lv = np.array([1e-9, 1e-9, 1e-9])
    q, ratio = None, math.nan
    for it in range(iterations):
        q, why = _quantities(params, gains, env, Interval(lv), blocks, R)
        if q is None:
            if it:
                why = f"no fixed point: the bounds grew by {ratio:.2f}x per iteration until {why}"
            return CascadeResult(False, why, None, tuple(lv), R, math.nan, math.nan, {"last_growth": ratio})
        need = []
        for blk, u1, u2, ex in ((blocks[0], 0.0, q["nu_h"], 0.0), (blocks[1], 0.0, q["nu_z"], 0.0),
                                (blocks[2], q["rho"], q["u2_att"], q["extra_att"])):
            # smallest L' with -alpha L' + 2(..) sqrt(L') + extra(L) <= 0 (extra evaluated at the current level)
            lin = 2 * ((blk.a * blk.kx + blk.b * blk.ky) * u1 + (blk.b * blk.kx + blk.ky) * u2)
            ex = as_interval(ex).hi
            rt = (lin.hi + math.sqrt(lin.hi ** 2 + 4 * blk.alpha * ex)) / (2 * blk.alpha)
            need.append(float(rt * rt))
        need = np.maximum(np.array(need) * growth, 1e-12)
        if np.all(need <= lv):
            break
        ratio = math.sqrt(need[2] / lv[2])  # growth of the attitude bound in this iteration
        lv = np.maximum(lv, need)
        if q["X"].hi > 0.7 or lv.max() > 1e6:
            return CascadeResult(False, f"no fixed point: the attitude-error chord bound grows past 0.7, by "
                                 f"{ratio:.2f}x in the last iteration", None, tuple(lv), R, float(q["X"].hi),
                                 float(q["D"].hi), {"last_growth": ratio})
    else:
        return CascadeResult(False, "levels did not converge", None, tuple(lv), R, math.nan, math.nan, {})
    # verification at the final levels: every face
    L = Interval(lv)
    q, why = _quantities(params, gains, env, L, blocks, R)
    faces = [face_margin(blocks[0], L[0], as_interval(0.0), q["nu_h"]),
             face_margin(blocks[1], L[1], as_interval(0.0), q["nu_z"]),
             face_margin(blocks[2], L[2], q["rho"], q["u2_att"], q["extra_att"])]
    if not all(f.hi < 0 for f in faces):
        return CascadeResult(False, "a face condition fails at the fixed point", None, tuple(lv), R,
                             float(q["X"].hi), float(q["D"].hi), {})
    ok, why, lam = _limits_inactive(params, gains, env, q, R)
    if ok:  # the yaw-rate face: with |e_R3| <= 1 the yaw law opposes r on |r| = R, even scaled by λ
        k3, c3 = gains.k_att[2], gains.k_rate[2]
        J = np.diag(params.inertia)
        a3 = k3 - c3 * (as_interval(R) - env.noise_bound[11] - env.yaw_rate)
        gz = abs(J[1] - J[0]) / J[2] * 2 * (q["Y"] + q["nw_h"]) ** 2
        if not (a3.hi < 0 and (lam * a3 + gz).hi < 0):
            ok, why = False, "the yaw-rate face condition fails"
    bound = TrackingErrorBound(float(q["Eh"].hi), float(q["Ez"].hi), float(q["Vh"].hi), float(q["Vz"].hi))
    details = {name: float(v.hi) for name, v in q.items() if isinstance(v, Interval)}
    details["yaw_lambda_min"] = lam
    details["faces"] = [float(f.hi) for f in faces]
    return CascadeResult(ok, why, bound if ok else None, tuple(float(v) for v in lv), R, float(q["X"].hi),
                         float(q["D"].hi), details)
