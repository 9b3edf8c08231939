"""Affine arithmetic (Stolfi & de Figueiredo 1997): ``x = x0 + Σ c_j ε_j ± err``, ``ε_j ∈ [-1, 1]``.

Why: interval evaluation of deep expressions (the quadrotor's closed loop: rotation matrices, normalised thrust
directions) suffers from the dependency problem and over-estimates by orders of magnitude. Affine forms keep the
linear correlations between quantities exactly, so the over-approximation is second order in the box width. The
nonlinear reachability engine uses them to bound the linearisation remainder (``remainder="affine"``).

Soundness: every non-affine operation adds a rigorous bound of its approximation error to ``err``:
products add ``rad(x) rad(y)``; a smooth unary ``g`` is replaced by its first-order Taylor polynomial at the centre
and adds ``½ max|g''| r²`` with ``g''`` bounded by interval arithmetic over the whole range; floating-point rounding
is covered by a relative ``_ROUND`` of the magnitudes involved.
"""

from __future__ import annotations

import math

import numpy as np

from uas_reach import interval as iv
from uas_reach.interval import Interval

_ROUND = 8 * np.finfo(float).eps


def _dn(x: float) -> float:
    return math.nextafter(x, -math.inf)


def _upr(x: float) -> float:
    return math.nextafter(x, math.inf)


class Affine:
    """Scalar affine form over ``N`` shared noise symbols, plus an interval enclosure ``[lo, hi]`` carried alongside.

    The range used by non-linear operations is the intersection of the affine range and the interval (a reduced
    affine/interval hybrid): the interval keeps facts such as ``x² ≥ 0`` that affine forms lose.
    """

    __array_ufunc__ = None
    __slots__ = ("c", "err", "hi", "lo", "x0")

    def __init__(self, x0: float, c: np.ndarray, err: float = 0.0, lo: float = -math.inf, hi: float = math.inf):
        self.x0 = float(x0)
        self.c = c
        self.err = float(err)
        self.lo = lo
        self.hi = hi

    @classmethod
    def variables(cls, mid: np.ndarray, rad: np.ndarray) -> list[Affine]:
        """One form per box component: ``z_j = mid_j + rad_j ε_j``."""
        n = len(mid)
        eye = np.eye(n) * np.asarray(rad, dtype=float)
        return [
            cls(mid[j], eye[j].copy(), _ROUND * abs(mid[j]), _dn(mid[j] - rad[j]), _upr(mid[j] + rad[j]))
            for j in range(n)
        ]

    @classmethod
    def from_zonotope(cls, c: np.ndarray, g: np.ndarray) -> list[Affine]:
        """One form per dimension of ``<c, G>``, the generators' coefficients as the noise symbols: correlations
        between the components (e.g. attitude and body rates) are kept exactly."""
        r = np.abs(g).sum(axis=1)
        return [
            cls(
                c[i], g[i].copy(), _ROUND * abs(c[i]), _dn(c[i] - r[i] * (1 + _ROUND)), _upr(c[i] + r[i] * (1 + _ROUND))
            )
            for i in range(len(c))
        ]

    @property
    def rad(self) -> float:
        return float(np.abs(self.c).sum()) + self.err

    def bounds(self) -> tuple[float, float]:
        r = self.rad * (1 + _ROUND)
        return max(_dn(self.x0 - r), self.lo), min(_upr(self.x0 + r), self.hi)

    def to_interval(self) -> Interval:
        lo, hi = self.bounds()
        return Interval(lo, hi)

    @staticmethod
    def _make(x0: float, c: np.ndarray, err: float, lo: float, hi: float) -> Affine:
        err = err + _ROUND * (abs(x0) + float(np.abs(c).sum())) + 1e-300
        return Affine(x0, c, err, lo, hi)

    # ----------------------------------------------------------------- arithmetic
    def __neg__(self) -> Affine:
        return Affine(-self.x0, -self.c, self.err, -self.hi, -self.lo)

    def __pos__(self) -> Affine:
        return self

    def __add__(self, o) -> Affine:
        if isinstance(o, Affine):
            (a, b), (c, d) = self.bounds(), o.bounds()
            return self._make(self.x0 + o.x0, self.c + o.c, self.err + o.err, _dn(a + c), _upr(b + d))
        if isinstance(o, int | float):
            a, b = self.bounds()
            return self._make(self.x0 + o, self.c, self.err, _dn(a + o), _upr(b + o))
        return NotImplemented

    __radd__ = __add__

    def __sub__(self, o) -> Affine:
        if isinstance(o, Affine | int | float):
            return self + (-o)
        return NotImplemented

    def __rsub__(self, o) -> Affine:
        return (-self) + o

    def __mul__(self, o) -> Affine:
        if isinstance(o, Affine):
            (a, b), (c, d) = self.bounds(), o.bounds()
            p = (a * c, a * d, b * c, b * d)
            x0 = self.x0 * o.x0
            cc = self.x0 * o.c + o.x0 * self.c
            err = abs(self.x0) * o.err + abs(o.x0) * self.err + self.rad * o.rad
            return self._make(x0, cc, err, _dn(min(p)), _upr(max(p)))
        if isinstance(o, int | float):
            a, b = self.bounds()
            lo, hi = sorted((a * o, b * o))
            return self._make(self.x0 * o, self.c * o, self.err * abs(o), _dn(lo), _upr(hi))
        return NotImplemented

    __rmul__ = __mul__

    def __truediv__(self, o) -> Affine:
        if isinstance(o, Affine):
            return self * reciprocal(o)
        if isinstance(o, int | float):
            return self * (1.0 / o) + _tiny_like(self, (abs(self.x0) + self.rad) / abs(o))
        return NotImplemented

    def __rtruediv__(self, o) -> Affine:
        return reciprocal(self) * o

    def __pow__(self, p) -> Affine:
        p = float(p)
        if p == 1:
            return self
        if p == 2:
            lo, hi = self.bounds()
            sq_lo = 0.0 if lo <= 0 <= hi else min(lo * lo, hi * hi)
            out = _unary(self, lambda x: x * x, lambda x: 2 * x, lambda b: Interval(2.0))
            out.lo, out.hi = max(out.lo, _dn(sq_lo)), min(out.hi, _upr(max(lo * lo, hi * hi)))
            return out
        if p.is_integer() and p > 0:
            out = self
            for _ in range(int(p) - 1):
                out = out * self
            return out
        if p == -1:
            return reciprocal(self)
        return _unary(
            self,
            lambda x: x**p,
            lambda x: p * x ** (p - 1),
            lambda b: (b ** (p - 2)) * (p * (p - 1)),
            lambda b: b**p,
        )


def _tiny_like(x: Affine, scale: float) -> Affine:
    """Zero with a rounding allowance (division by a float is not exact)."""
    e = _ROUND * scale
    return Affine(0.0, np.zeros_like(x.c), e, -e, e)


def _as_affine(x) -> Affine:
    if isinstance(x, Affine):
        return x
    raise TypeError("affine: expected an Affine form")


def _unary(x: Affine, g, dg, d2g_interval, g_interval=None) -> Affine:
    """``g(x) ∈ g(m) + g'(m)(x - m) ± ½ max|g''(range)| r²``; ``d2g_interval`` encloses g'' on an Interval.

    The expansion point is the midpoint of the (hybrid) range; ``g_interval`` optionally gives the interval image.
    """
    x = _as_affine(x)
    lo, hi = x.bounds()
    rng = Interval(lo, hi)
    m = min(max(x.x0, lo), hi)  # expansion point inside the range (the affine centre may lie outside the hybrid)
    r = max(m - lo, hi - m) * (1 + _ROUND)  # |x - m| <= r over the range
    curv = float(d2g_interval(rng).mag)
    gm, a = float(g(m)), float(dg(m))
    if not (math.isfinite(gm) and math.isfinite(a) and math.isfinite(curv)):
        raise ValueError("affine: function not finite over the range")
    # g(x) = g(m) + a (x0 - m) + a Σ c ε ± (|a| err + ½ curv r²)
    x0 = gm + a * (x.x0 - m)
    err = abs(a) * x.err + 0.5 * curv * r * r + _ROUND * (abs(gm) + abs(a) * (r + abs(x.x0 - m)))
    img = g_interval(rng) if g_interval is not None else Interval(-math.inf, math.inf)
    return Affine._make(x0, a * x.c, err, float(img.lo), float(img.hi))


def reciprocal(x: Affine) -> Affine:
    return _unary(
        x, lambda v: 1.0 / v, lambda v: -1.0 / (v * v), lambda b: 2.0 * b.reciprocal() ** 3, lambda b: b.reciprocal()
    )


def sin(x: Affine) -> Affine:
    return _unary(x, math.sin, math.cos, iv.sin, iv.sin)


def cos(x: Affine) -> Affine:
    return _unary(x, math.cos, lambda v: -math.sin(v), iv.cos, iv.cos)


def exp(x: Affine) -> Affine:
    return _unary(x, math.exp, math.exp, iv.exp, iv.exp)


def sqrt(x: Affine) -> Affine:
    return _unary(x, math.sqrt, lambda v: 0.5 / math.sqrt(v), lambda b: (b**-1.5) * 0.25, iv.sqrt)


def atan(x: Affine) -> Affine:
    return _unary(x, math.atan, lambda v: 1.0 / (1.0 + v * v), lambda b: (b * -2.0) / ((b**2 + 1.0) ** 2), iv.atan)


def tan(x: Affine) -> Affine:
    return _unary(x, math.tan, lambda v: 1.0 / math.cos(v) ** 2, lambda b: iv.tan(b) * 2.0 / iv.cos(b) ** 2, iv.tan)


def maximum(a, b) -> Affine:
    """``max(a, b)``: exact when one argument dominates over the whole range, else the hull of both."""
    a_i, b_i = (v.to_interval() if isinstance(v, Affine) else Interval(v) for v in (a, b))
    if a_i.lo >= b_i.hi:
        return a
    if b_i.lo >= a_i.hi:
        return b
    lo, hi = float(max(a_i.lo, b_i.lo)), float(max(a_i.hi, b_i.hi))
    proto = a if isinstance(a, Affine) else b
    return Affine(0.5 * (lo + hi), np.zeros_like(proto.c), 0.5 * (hi - lo) * (1 + _ROUND), lo, hi)


def minimum(a, b) -> Affine:
    return -maximum(-a, -b)


def absolute(x: Affine) -> Affine:
    lo, hi = x.bounds()
    if lo >= 0:
        return x
    if hi <= 0:
        return -x
    half = 0.5 * max(-lo, hi)
    return Affine(half, np.zeros_like(x.c), half * (1 + _ROUND), 0.0, 2 * half)


#: lambdify module mapping sympy function names onto affine functions.
SYMPY_MODULE = {
    "sin": sin,
    "cos": cos,
    "tan": tan,
    "exp": exp,
    "sqrt": sqrt,
    "atan": atan,
    "Abs": absolute,
    "Max": maximum,
    "Min": minimum,
    "pi": math.pi,
    "E": math.e,
}
