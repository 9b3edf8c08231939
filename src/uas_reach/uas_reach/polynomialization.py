"""Conservative polynomialization (Althoff 2013, HSCC, Sec. III–IV): second-order Taylor terms evaluated on the set.

Conservative linearisation bounds ``f(z) - f(z*) - J(z*)(z - z*)`` by an interval box, which is second order in the
set's size and forgets its shape. Here the second-order term is kept as a *set*:

``f(z) ∈ f(z*) + J(z*) δ + ½ δᵀ H(z*) δ + L3(z)``, ``δ = z - z*``, ``L3_i = 1/6 Σ_jkl ∂³f_i(ξ) δ_j δ_k δ_l``.

For a step ``[t_k, t_k + r]`` (see :func:`uas_reach.reach_nonlinear._step_poly`): by superposition a trajectory of the
linearised system with error input is ``x_lin(t) + e(t)``, ``x_lin`` in the time-interval set ``Ω0`` of the linear
system without the error, ``e(t) = ∫ e^{A(t-s)} err(s) ds``. With ``δ0 = (x_lin(t), w(t)) - z*`` and ``Δ = (e, 0)``:
``½ δᵀHδ = ½ δ0ᵀHδ0 + (δ0 + ½Δ)ᵀ H Δ``:

* the *static* error ``½ δ0ᵀ H δ0`` over ``Ω0 × W`` is enclosed as a zonotope by the exact quadratic map of
  a zonotope (:func:`quadratic_map`, Althoff 2013 Lemma 1) — it keeps its shape and is computed once per step;
* the *dynamic* error ``(δ0 + ½Δ)ᵀ H Δ`` (:func:`dynamic_error`, small: ``e`` is of order ``r |err|``) and the
  third-order remainder ``L3`` (over the box of the time-interval set, ``ξ`` on the segment from ``z*``) are
  bounded by interval magnitudes, as is the rounding of ``H(z*)`` itself.

The remainder is third order in the set's size (zero for quadratic dynamics such as Laub–Loomis), so a far
larger set closes per step than with :func:`uas_reach.reach_nonlinear.lagrange_remainder`.
Every product computed in floating point here adds its a-priori rounding bound (Higham eq. 3.5).
"""

from __future__ import annotations

import numpy as np

from uas_reach.interval import Interval
from uas_reach.zonotope import Zonotope

_EPS = np.finfo(float).eps
_TINY = np.finfo(float).tiny


def quadratic_map(z: Zonotope, q: np.ndarray) -> Zonotope:
    """Zonotope enclosing ``{(zᵀ Q_i z)_i : z ∈ Z}`` for ``q`` of shape ``(k, d, d)`` (Althoff 2013, Lemma 1).

    With ``z = Σ_{a=0}^{p} ḡ_a α_a`` (``ḡ_0 = c``, ``α_0 = 1``, ``α_a ∈ [-1, 1]``): ``zᵀQz = Σ_ab α_a α_b ḡ_aᵀQḡ_b``.
    Linear terms keep their factor, ``α_a² ∈ [0, 1]`` becomes ``½ + ½[-1, 1]``, ``α_a α_b`` (a < b) a new factor.
    Exact up to the loss of dependency between the new factors; the floating-point error is added as a box.
    """
    d, p = z.dim, z.n_generators
    gbar = np.hstack([z.c[:, None], z.G])  # (d, p+1)
    m = np.einsum("ja,ijk,kb->iab", gbar, q, gbar, optimize=True)  # (k, p+1, p+1)
    mabs = np.einsum("ja,ijk,kb->iab", np.abs(gbar), np.abs(q), np.abs(gbar), optimize=True)
    diag = np.diagonal(m, axis1=1, axis2=2)  # (k, p+1)
    center = diag[:, 0] + 0.5 * diag[:, 1:].sum(axis=1)
    lin = m[:, 0, 1:] + m[:, 1:, 0]
    sq = 0.5 * diag[:, 1:]
    iu, ju = np.triu_indices(p, k=1)
    cross = m[:, 1 + iu, 1 + ju] + m[:, 1 + ju, 1 + iu]
    # each entry is a sum of d² triple products (any summation order: γ_{d²+2}), then p more sums for the centre
    err = (d * d + 2 * d + p + 8) * _EPS * mabs.sum(axis=(1, 2)) + _TINY
    out = Zonotope._raw(center, np.hstack([lin, sq, cross]))
    return out.add_box(err)


def symmetric_dense(n: int, nz: int, idx: list[tuple[int, int, int]], values: list[Interval]) -> Interval:
    """Dense ``(n, nz, nz)`` interval Hessian from upper-triangle entries ``(i, j, k), j <= k``."""
    lo = np.zeros((n, nz, nz))
    hi = np.zeros((n, nz, nz))
    for (i, j, k), v in zip(idx, values, strict=True):
        lo[i, j, k] = lo[i, k, j] = v.lo
        hi[i, j, k] = hi[i, k, j] = v.hi
    return Interval(lo, hi)


def dynamic_error(h_mag: np.ndarray, delta0: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``|(δ0 + ½Δ)ᵀ H_i Δ|`` bound per component from magnitudes: ``h_mag`` (n, nz, nz), ``delta0``/``delta`` (nz,)."""
    u = delta0 + 0.5 * delta
    out = np.einsum("ijk,j,k->i", h_mag, u, delta)
    return out * (1 + 4 * (h_mag.shape[1] + 2) * _EPS) + _TINY


def hessian_rounding(h_rad: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``½ |δ|ᵀ rad(H(z*)) |δ|``: covers using the floating-point ``mid(H(z*))`` in the static quadratic map."""
    out = 0.5 * np.einsum("ijk,j,k->i", h_rad, delta, delta)
    return out * (1 + 4 * (h_rad.shape[1] + 2) * _EPS) + _TINY


def third_order_remainder(
    n: int, idx: list[tuple[int, int, int, int]], t_mag: np.ndarray, delta: np.ndarray
) -> np.ndarray:
    """``|L3_i| <= 1/6 Σ_jkl |∂³f_i/∂z_j∂z_k∂z_l| |δ_j||δ_k||δ_l|`` from the entries ``j <= k <= l`` (with their
    multiplicities) bounded over the box; ``t_mag`` the magnitudes of those entries, ``delta`` ``|z - z*|``."""
    out = np.zeros(n)
    if not idx:
        return out
    arr = np.asarray(idx)
    j, k, q = arr[:, 1], arr[:, 2], arr[:, 3]
    mult = np.where((j == k) & (k == q), 1.0, np.where((j == k) | (k == q) | (j == q), 3.0, 6.0))
    terms = mult / 6.0 * t_mag * delta[j] * delta[k] * delta[q]
    np.add.at(out, arr[:, 0], terms)
    return out * (1 + 8 * (len(idx) + 4) * _EPS) + _TINY
