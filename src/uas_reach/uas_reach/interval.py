"""Intervals and interval matrices with outward rounding.

An :class:`Interval` is an array-shaped box ``[lo, hi]`` (any numpy shape; a scalar interval has shape ``()``).
Every operation widens its result by at least one ulp on each side (``np.nextafter``) and, for sums of products
(``@``), by the a-priori floating-point error bound ``gamma_n * |A||B|`` (Higham, *Accuracy and Stability of
Numerical Algorithms*, eq. 3.5), so the exact real result of the operation on any points of the operands lies
inside the computed interval. This is what makes the Lagrange-remainder bounds of :mod:`uas_reach.reach_nonlinear`
and the exponential-matrix remainders of :mod:`uas_reach.reach_linear` sound.

Elementary functions (``sin``, ``cos``, ``exp``, ...) are provided as module functions with the numpy names so
that sympy expressions can be lambdified straight onto intervals (see :data:`SYMPY_MODULE`).
Transcendental functions of numpy are accurate to a few ulps; their results are widened by ``_ULPS_TRANSCENDENTAL``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

_EPS = np.finfo(float).eps
_TINY = np.finfo(float).tiny
_ULPS_TRANSCENDENTAL = 4

ArrayLike = np.ndarray | float | int | Sequence


def _down(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, -np.inf)


def _up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, np.inf)


def _widen(lo: np.ndarray, hi: np.ndarray, ulps: int) -> tuple[np.ndarray, np.ndarray]:
    """Widen by ``ulps`` relative units plus one absolute tiny, for functions accurate to a few ulps."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    return (_down(lo - ulps * _EPS * np.abs(lo) - _TINY), _up(hi + ulps * _EPS * np.abs(hi) + _TINY))


class Interval:
    """Box ``[lo, hi]`` of any array shape. Operators: ``+ - * / ** @`` with intervals, arrays and scalars."""

    __array_ufunc__ = None  # make numpy defer ``ndarray op Interval`` to our reflected operators
    __slots__ = ("hi", "lo")

    def __init__(self, lo: ArrayLike, hi: ArrayLike | None = None) -> None:
        lo_a = np.array(lo, dtype=float)
        hi_a = lo_a.copy() if hi is None else np.array(hi, dtype=float)
        if lo_a.shape != hi_a.shape:
            lo_a, hi_a = np.broadcast_arrays(lo_a, hi_a)
            lo_a, hi_a = lo_a.copy(), hi_a.copy()
        if np.isnan(lo_a).any() or np.isnan(hi_a).any():
            raise ValueError("interval: bounds must not be NaN")
        if (lo_a > hi_a).any():
            raise ValueError("interval: lower bound must be <= upper bound")
        self.lo = lo_a
        self.hi = hi_a

    # ----------------------------------------------------------------- construction / views
    @classmethod
    def _raw(cls, lo: np.ndarray, hi: np.ndarray) -> Interval:
        """Build without validation (inner kernels; inputs are known to be ordered)."""
        obj = cls.__new__(cls)
        obj.lo = lo
        obj.hi = hi
        return obj

    @classmethod
    def from_mid_rad(cls, mid: ArrayLike, rad: ArrayLike) -> Interval:
        mid = np.asarray(mid, dtype=float)
        rad = np.asarray(rad, dtype=float)
        if (rad < 0).any():
            raise ValueError("interval: radius must be >= 0")
        return cls._raw(_down(mid - rad), _up(mid + rad))

    @classmethod
    def stack(cls, items: Sequence[Interval | float], axis: int = 0) -> Interval:
        ivs = [as_interval(it) for it in items]
        shape = np.broadcast_shapes(*(iv.shape for iv in ivs))
        lo = np.stack([np.broadcast_to(iv.lo, shape) for iv in ivs], axis=axis)
        hi = np.stack([np.broadcast_to(iv.hi, shape) for iv in ivs], axis=axis)
        return cls._raw(lo, hi)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.lo.shape

    @property
    def mid(self) -> np.ndarray:
        """Midpoint (rounded to nearest; pair it with :attr:`rad`, which covers the rounding)."""
        return 0.5 * self.lo + 0.5 * self.hi

    @property
    def rad(self) -> np.ndarray:
        """Radius such that ``[mid - rad, mid + rad]`` contains ``[lo, hi]``."""
        m = self.mid
        return _up(np.maximum(self.hi - m, m - self.lo))

    @property
    def mag(self) -> np.ndarray:
        """Magnitude ``max |x|`` over the interval."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    @property
    def width(self) -> np.ndarray:
        return self.hi - self.lo

    def __getitem__(self, key) -> Interval:
        return Interval._raw(self.lo[key], self.hi[key])

    def __len__(self) -> int:
        return len(self.lo)

    def __repr__(self) -> str:
        return f"Interval(lo={self.lo!r}, hi={self.hi!r})"

    @property
    def T(self) -> Interval:  # noqa: N802 - numpy naming
        return Interval._raw(self.lo.T, self.hi.T)

    def reshape(self, *shape: int) -> Interval:
        return Interval._raw(self.lo.reshape(*shape), self.hi.reshape(*shape))

    # ----------------------------------------------------------------- set relations
    def contains(self, x: ArrayLike) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return (self.lo <= x) & (x <= self.hi)

    def issubset(self, other: Interval) -> bool:
        return bool(np.all(other.lo <= self.lo) and np.all(self.hi <= other.hi))

    def hull(self, other: Interval) -> Interval:
        return Interval._raw(np.minimum(self.lo, other.lo), np.maximum(self.hi, other.hi))

    def sum(self, axis: int | None = None) -> Interval:
        n = self.lo.size if axis is None else self.lo.shape[axis]
        lo = self.lo.sum(axis=axis)
        hi = self.hi.sum(axis=axis)
        err = n * _EPS * np.maximum(np.abs(self.lo).sum(axis=axis), np.abs(self.hi).sum(axis=axis))
        return Interval._raw(_down(lo - err), _up(hi + err))

    # ----------------------------------------------------------------- arithmetic
    def __neg__(self) -> Interval:
        return Interval._raw(-self.hi, -self.lo)

    def __pos__(self) -> Interval:
        return self

    def __add__(self, other) -> Interval:
        o = as_interval(other)
        return Interval._raw(_down(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __sub__(self, other) -> Interval:
        o = as_interval(other)
        return Interval._raw(_down(self.lo - o.hi), _up(self.hi - o.lo))

    def __rsub__(self, other) -> Interval:
        return as_interval(other) - self

    def __mul__(self, other) -> Interval:
        o = as_interval(other)
        p = np.stack(np.broadcast_arrays(self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi))
        p = np.nan_to_num(p, nan=0.0)  # 0 * inf: the exact product of 0 and a finite point is 0
        return Interval._raw(_down(p.min(axis=0)), _up(p.max(axis=0)))

    __rmul__ = __mul__

    def reciprocal(self) -> Interval:
        if ((self.lo <= 0) & (self.hi >= 0)).any():
            raise ZeroDivisionError("interval: division by an interval containing 0")
        return Interval._raw(_down(1.0 / self.hi), _up(1.0 / self.lo))

    def __truediv__(self, other) -> Interval:
        return self * as_interval(other).reciprocal()

    def __rtruediv__(self, other) -> Interval:
        return as_interval(other) * self.reciprocal()

    def __pow__(self, n) -> Interval:
        if isinstance(n, Interval):
            raise TypeError("interval: interval exponents are not supported")
        if not float(n).is_integer():
            return _real_power(self, float(n))
        n = int(n)
        if n == 0:
            return Interval(np.ones(self.shape))
        if n < 0:
            return (self**-n).reciprocal()
        a, b = self.lo**n, self.hi**n
        if n % 2:
            lo, hi = a, b
        else:
            lo = np.where((self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(a, b))
            hi = np.maximum(a, b)
        # x**n is n-1 multiplications, each correctly rounded
        return Interval._raw(*_widen(lo, hi, n))

    def __matmul__(self, other) -> Interval:
        return matmul(self, other)

    def __rmatmul__(self, other) -> Interval:
        return matmul(other, self)


def _real_power(x: Interval, p: float) -> Interval:
    """``x**p`` for non-integer p (monotone on x >= 0; sympy writes 1/sqrt(y) as y**(-1/2), y**(3/2), ...)."""
    if (x.lo < 0).any() or (p < 0 and (x.lo <= 0).any()):
        raise ValueError(f"interval: x**{p} needs x > 0 (x >= 0 for p > 0)")
    a, b = np.power(x.lo, p), np.power(x.hi, p)
    lo, hi = (a, b) if p > 0 else (b, a)
    lo, hi = _widen(lo, hi, _ULPS_TRANSCENDENTAL)
    return Interval._raw(np.maximum(lo, 0.0), hi)


def as_interval(x) -> Interval:
    if isinstance(x, Interval):
        return x
    return Interval._raw(np.asarray(x, dtype=float), np.asarray(x, dtype=float))


def matmul(a, b) -> Interval:
    """Enclosure of ``{A @ B : A in a, B in b}`` in midpoint-radius form (Rump 1999), outward rounded."""
    ai, bi = as_interval(a), as_interval(b)
    am, ar = ai.mid, ai.rad
    bm, br = bi.mid, bi.rad
    n = am.shape[-1] if am.ndim else 1
    mid = am @ bm
    abs_am, abs_bm = np.abs(am), np.abs(bm)
    rad = abs_am @ br + ar @ (abs_bm + br)
    rad = rad + (n + 2) * _EPS * (abs_am @ abs_bm + rad) + _TINY
    return Interval._raw(_down(mid - rad), _up(mid + rad))


# --------------------------------------------------------------------- elementary functions
def _apply_monotone(x: Interval, fn, increasing: bool = True) -> Interval:
    lo, hi = fn(x.lo), fn(x.hi)
    if not increasing:
        lo, hi = hi, lo
    return Interval._raw(*_widen(lo, hi, _ULPS_TRANSCENDENTAL))


def exp(x) -> Interval:
    return _apply_monotone(as_interval(x), np.exp)


def log(x) -> Interval:
    x = as_interval(x)
    if (x.lo <= 0).any():
        raise ValueError("interval: log of an interval not > 0")
    return _apply_monotone(x, np.log)


def sqrt(x) -> Interval:
    x = as_interval(x)
    if (x.lo < 0).any():
        raise ValueError("interval: sqrt of an interval not >= 0")
    lo, hi = _widen(np.sqrt(x.lo), np.sqrt(x.hi), 1)
    return Interval._raw(np.maximum(lo, 0.0), hi)


def atan(x) -> Interval:
    return _apply_monotone(as_interval(x), np.arctan)


def tanh(x) -> Interval:
    return _apply_monotone(as_interval(x), np.tanh)


def _contains_shifted(lo: np.ndarray, hi: np.ndarray, phase: float) -> np.ndarray:
    """True where some ``phase + 2 k pi`` lies in ``[lo, hi]``."""
    k = np.ceil((lo - phase) / (2 * math.pi))
    return phase + 2 * math.pi * k <= hi


def sin(x) -> Interval:
    x = as_interval(x)
    a, b = np.sin(x.lo), np.sin(x.hi)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    full = (x.hi - x.lo) >= 2 * math.pi
    hi = np.where(full | _contains_shifted(x.lo, x.hi, math.pi / 2), 1.0, hi)
    lo = np.where(full | _contains_shifted(x.lo, x.hi, -math.pi / 2), -1.0, lo)
    lo, hi = _widen(lo, hi, _ULPS_TRANSCENDENTAL)
    return Interval._raw(np.maximum(lo, -1.0), np.minimum(hi, 1.0))


def cos(x) -> Interval:
    x = as_interval(x)
    a, b = np.cos(x.lo), np.cos(x.hi)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    full = (x.hi - x.lo) >= 2 * math.pi
    hi = np.where(full | _contains_shifted(x.lo, x.hi, 0.0), 1.0, hi)
    lo = np.where(full | _contains_shifted(x.lo, x.hi, math.pi), -1.0, lo)
    lo, hi = _widen(lo, hi, _ULPS_TRANSCENDENTAL)
    return Interval._raw(np.maximum(lo, -1.0), np.minimum(hi, 1.0))


def tan(x) -> Interval:
    x = as_interval(x)
    if _contains_shifted(x.lo, x.hi, math.pi / 2).any() | _contains_shifted(x.lo, x.hi, -math.pi / 2).any():
        raise ValueError("interval: tan over an interval containing a pole")
    return _apply_monotone(x, np.tan)


def absolute(x) -> Interval:
    x = as_interval(x)
    lo = np.where((x.lo <= 0) & (x.hi >= 0), 0.0, np.minimum(np.abs(x.lo), np.abs(x.hi)))
    return Interval._raw(lo, x.mag)


#: lambdify module mapping sympy function names onto interval functions.
SYMPY_MODULE = {
    "sin": sin,
    "cos": cos,
    "tan": tan,
    "exp": exp,
    "log": log,
    "sqrt": sqrt,
    "atan": atan,
    "arctan": atan,
    "tanh": tanh,
    "Abs": absolute,
    "abs": absolute,
}
