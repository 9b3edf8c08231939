"""Zonotopes ``Z = <c, G> = {c + G a : a in [-1, 1]^p}`` (Girard 2005; Althoff 2010, Def. 2.1).

``c`` has shape ``(n,)``, ``G`` shape ``(n, p)``. Operators follow the math: ``Z1 + Z2`` is the Minkowski sum,
``Z + v`` a translation, ``M @ Z`` the linear map, ``s * Z`` scaling. Other operands get ``NotImplemented``.

Intersection tests are *conservative in the safe direction*: they may answer "intersecting" for sets that only
touch within solver tolerance, never "disjoint" for sets that intersect.
"""

from __future__ import annotations

import itertools
import math
from typing import Literal

import numpy as np
from scipy.optimize import linprog

from uas_reach.interval import Interval, as_interval

ReduceMethod = Literal["girard", "pca"]

#: Above this many candidate facet normals the exact tests use the LP instead of the H-representation.
MAX_HREP_NORMALS = 40000

#: Relative slack of the exact intersection tests, in the safe direction (touching within it counts as
#: intersecting); larger than HiGHS' default feasibility tolerance (1e-7), so an LP answer cannot be unsafe.
INTERSECT_TOL = 1e-6


class Zonotope:
    """Center ``c`` (n,) and generator matrix ``G`` (n, p)."""

    __array_ufunc__ = None
    __slots__ = ("G", "c")

    def __init__(self, center, generators=None) -> None:
        c = np.array(center, dtype=float).reshape(-1)
        g = np.zeros((c.size, 0)) if generators is None else np.array(generators, dtype=float)
        if g.ndim == 1:
            g = g.reshape(c.size, -1)
        if g.shape[0] != c.size:
            raise ValueError(f"zonotope.generators: expected {c.size} rows, got shape {g.shape}")
        if not (np.isfinite(c).all() and np.isfinite(g).all()):
            raise ValueError("zonotope: center and generators must be finite")
        self.c = c
        self.G = g

    @classmethod
    def _raw(cls, c: np.ndarray, g: np.ndarray) -> Zonotope:
        z = cls.__new__(cls)
        z.c = c
        z.G = g
        return z

    @classmethod
    def from_interval(cls, iv: Interval) -> Zonotope:
        """Axis-aligned box as a zonotope (the radius already covers the midpoint rounding)."""
        return cls._raw(iv.mid.reshape(-1), np.diag(iv.rad.reshape(-1)))

    @classmethod
    def box(cls, lo, hi) -> Zonotope:
        return cls.from_interval(Interval(lo, hi))

    @classmethod
    def point(cls, x) -> Zonotope:
        return cls(x)

    # ----------------------------------------------------------------- properties
    @property
    def dim(self) -> int:
        return self.c.size

    @property
    def n_generators(self) -> int:
        return self.G.shape[1]

    @property
    def order(self) -> float:
        return self.n_generators / self.dim

    def __repr__(self) -> str:
        return f"Zonotope(dim={self.dim}, generators={self.n_generators}, c={self.c!r})"

    # ----------------------------------------------------------------- operators
    def __add__(self, other) -> Zonotope:
        if isinstance(other, Zonotope):
            if other.dim != self.dim:
                raise ValueError(f"zonotope.plus: dimension mismatch {self.dim} vs {other.dim}")
            return Zonotope._raw(self.c + other.c, np.hstack([self.G, other.G]))
        if isinstance(other, Interval):
            return self + Zonotope.from_interval(other)
        if isinstance(other, np.ndarray | list | tuple):
            v = np.asarray(other, dtype=float).reshape(-1)
            if v.size != self.dim:
                raise ValueError(f"zonotope.plus: vector of size {v.size} for dimension {self.dim}")
            return Zonotope._raw(self.c + v, self.G)
        return NotImplemented

    __radd__ = __add__

    def __sub__(self, other) -> Zonotope:
        """Translation by ``-v`` (Minkowski difference is not closed for zonotopes; use ``Z + (-1) * W``)."""
        if isinstance(other, np.ndarray | list | tuple):
            return self + (-np.asarray(other, dtype=float))
        return NotImplemented

    def __neg__(self) -> Zonotope:
        return Zonotope._raw(-self.c, self.G)

    def __rmatmul__(self, m) -> Zonotope:
        if isinstance(m, Interval):
            return self.map_interval(m)
        if isinstance(m, np.ndarray):
            if m.ndim != 2 or m.shape[1] != self.dim:
                raise ValueError(f"zonotope.map: matrix of shape {m.shape} for dimension {self.dim}")
            return Zonotope._raw(m @ self.c, m @ self.G)
        return NotImplemented

    def __mul__(self, s) -> Zonotope:
        if isinstance(s, int | float | np.floating):
            return Zonotope._raw(s * self.c, s * self.G)
        return NotImplemented

    __rmul__ = __mul__

    def map_interval(self, m: Interval) -> Zonotope:
        """Enclosure of ``{M z : M in m, z in Z}`` (Althoff 2010, Thm. 3.3): mid(M) Z + box(rad(M)(|c|+sum|g|))."""
        mm, mr = m.mid, m.rad
        mag = np.abs(self.c) + np.abs(self.G).sum(axis=1)
        # rad(M) part plus the floating-point error of the two products (Higham eq. 3.5)
        spread = mr @ mag + (mm.shape[1] + 2) * np.finfo(float).eps * (np.abs(mm) @ mag)
        out = Zonotope._raw(mm @ self.c, mm @ self.G)
        return out.add_box(spread)

    def add_box(self, radius: np.ndarray) -> Zonotope:
        """Minkowski sum with the origin-centred box of half-widths ``radius`` (zero entries are dropped)."""
        radius = np.asarray(radius, dtype=float)
        nz = np.flatnonzero(radius > 0)
        if nz.size == 0:
            return self
        box = np.zeros((self.dim, nz.size))
        box[nz, np.arange(nz.size)] = radius[nz]
        return Zonotope._raw(self.c, np.hstack([self.G, box]))

    def rounding_radius(self) -> np.ndarray:
        """Half-widths covering the floating-point error of having computed ``c`` and ``G`` (a few ulps each)."""
        return 8 * np.finfo(float).eps * (np.abs(self.c) + np.abs(self.G).sum(axis=1)) + np.finfo(float).tiny

    # ----------------------------------------------------------------- hulls and projections
    def convex_hull(self, other: Zonotope) -> Zonotope:
        """Zonotope enclosing ``conv(Z1 u Z2)`` (Girard 2005, Sec. 3.1): ½<c1+c2, [G1+G2, c1-c2, G1-G2]>."""
        p = max(self.n_generators, other.n_generators)
        g1 = np.pad(self.G, ((0, 0), (0, p - self.n_generators)))
        g2 = np.pad(other.G, ((0, 0), (0, p - other.n_generators)))
        g = 0.5 * np.hstack([g1 + g2, (self.c - other.c)[:, None], g1 - g2])
        return Zonotope._raw(0.5 * (self.c + other.c), g)

    def interval_hull(self) -> Interval:
        r = np.abs(self.G).sum(axis=1)
        return Interval.from_mid_rad(self.c, r)

    def support(self, d) -> np.ndarray | float:
        """Support function ``h_Z(d) = d.c + sum_i |d.g_i|`` for one direction (n,) or many (k, n)."""
        d = np.asarray(d, dtype=float)
        return d @ self.c + np.abs(d @ self.G).sum(axis=-1)

    def project(self, dims) -> Zonotope:
        dims = list(dims)
        return Zonotope._raw(self.c[dims], self.G[dims, :])

    def vertices_2d(self) -> np.ndarray:
        """Vertices (counter-clockwise, (2p, 2)) of a 2-D zonotope: generators sorted by angle, cumulative sum."""
        if self.dim != 2:
            raise ValueError("zonotope.vertices_2d: needs a 2-D zonotope")
        g = self.compact().G
        if g.shape[1] == 0:
            return self.c[None, :]
        g = np.where(g[1:2, :] < 0, -g, g)  # all generators into the upper half plane
        g = g[:, np.argsort(np.arctan2(g[1], g[0]))]
        start = self.c - g.sum(axis=1)
        steps = np.hstack([2 * g, -2 * g])
        return start + np.vstack([np.zeros(2), np.cumsum(steps.T, axis=0)[:-1]])

    def area_2d(self) -> float:
        v = self.vertices_2d()
        x, y = v[:, 0], v[:, 1]
        return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))

    # ----------------------------------------------------------------- order reduction and splitting
    def compact(self, tol: float = 0.0) -> Zonotope:
        keep = np.abs(self.G).sum(axis=0) > tol
        return Zonotope._raw(self.c, self.G[:, keep])

    def reduce(self, order: float, method: ReduceMethod = "girard") -> Zonotope:
        """Enclose in a zonotope with at most ``order * n`` generators.

        Keeps the ``n(order-1)`` generators with largest ``|g|_1 - |g|_inf`` (Girard 2005, Sec. 3.4) and encloses the
        rest in a box (``girard``) or in a box aligned with their principal axes (``pca``, Kopetzki et al. 2017),
        which is tighter when the remaining generators are correlated.
        """
        if order < 1:
            raise ValueError(f"zonotope.reduce.order: must be >= 1, got {order}")
        z = self.compact()
        n, p = z.G.shape
        max_gen = int(np.floor(order * n))
        if p <= max_gen:
            return z
        n_keep = max_gen - n
        metric = np.abs(z.G).sum(axis=0) - np.abs(z.G).max(axis=0)
        idx = np.argsort(metric)[::-1]
        keep, rest = z.G[:, idx[:n_keep]], z.G[:, idx[n_keep:]]
        if method == "girard":
            boxed = np.diag(np.abs(rest).sum(axis=1))
        elif method == "pca":
            u, _, _ = np.linalg.svd(rest, full_matrices=True)
            boxed = u * np.abs(u.T @ rest).sum(axis=1)
        else:
            raise ValueError(f"zonotope.reduce.method: unknown {method!r}")
        boxed = boxed * (1 + 8 * np.finfo(float).eps * (n + 2))  # lengthening covers the rounding of the sums
        return Zonotope._raw(z.c, np.hstack([keep, boxed]))

    def split(self, index: int | None = None) -> tuple[Zonotope, Zonotope]:
        """Split along generator ``index`` (default: the longest) into two zonotopes whose union is ``Z``."""
        if self.n_generators == 0:
            return self, self
        j = int(np.argmax(np.linalg.norm(self.G, axis=0))) if index is None else index
        half = 0.5 * self.G[:, j]
        g = self.G.copy()
        g[:, j] = half
        return Zonotope._raw(self.c - half, g), Zonotope._raw(self.c + half.copy(), g.copy())

    # ----------------------------------------------------------------- H-representation (low dimensions)
    def facet_normals(self) -> np.ndarray | None:
        """Unit normals (k, n) of all facets of a full-dimensional zonotope, or ``None`` if too many / degenerate.

        Facets are spanned by ``n-1`` generators; their normal is the generalised cross product (Althoff et al. 2010,
        Thm. 2.1). Used for exact point containment and intersection in 2-D/3-D position space.
        """
        g = self.compact(tol=1e-12 * (1 + np.abs(self.G).sum())).G
        n, p = g.shape
        if p < n or np.linalg.matrix_rank(g) < n:
            return None
        if n == 1:
            return np.ones((1, 1))
        if n == 2:
            normals = np.stack([-g[1], g[0]], axis=1)
        elif n == 3:
            i, j = np.triu_indices(p, k=1)
            if i.size > MAX_HREP_NORMALS:
                return None
            normals = np.cross(g[:, i].T, g[:, j].T)
        else:
            if math.comb(p, n - 1) > MAX_HREP_NORMALS:
                return None
            combos = itertools.combinations(range(p), n - 1)
            normals = np.array([np.linalg.svd(g[:, list(cb)].T)[2][-1] for cb in combos])
        norms = np.linalg.norm(normals, axis=1)
        keep = norms > 1e-12 * max(norms.max(), 1e-300)
        return normals[keep] / norms[keep, None]

    def halfspaces(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(H, b)`` with ``Z = {x : H x <= b}`` (both orientations of every facet normal), or ``None``."""
        normals = self.facet_normals()
        if normals is None:
            return None
        h = np.vstack([normals, -normals])
        return h, self.support(h)

    # ----------------------------------------------------------------- containment
    def contains_points(self, x, tol: float = 1e-9) -> np.ndarray:
        """Exact membership of points (k, n) (H-representation in low dimensions, else one LP per point)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        hs = self.halfspaces()
        if hs is not None:
            h, b = hs
            scale = 1.0 + np.abs(b)
            return ((x @ h.T - b) <= tol * scale).all(axis=1)
        return np.array([self._lp_scale(xi - self.c) <= 1.0 + tol for xi in x])

    def contains_point(self, x, tol: float = 1e-9) -> bool:
        return bool(self.contains_points(x, tol)[0])

    def contains_zonotope(self, inner: Zonotope, tol: float = 1e-9) -> bool | None:
        """Exact ``inner ⊆ self`` for low dimensions (support of ``inner`` on every facet), else ``None``."""
        hs = self.halfspaces()
        if hs is None:
            return None
        h, b = hs
        return bool((inner.support(h) <= b + tol * (1.0 + np.abs(b))).all())

    def _lp_scale(self, d: np.ndarray, extra: np.ndarray | None = None) -> float:
        """Smallest ``t`` with ``d = [G, extra] a``, ``|a|_inf <= t`` (HiGHS). ``d`` in the set iff ``t <= 1``."""
        g = self.G if extra is None else np.hstack([self.G, extra])
        n, p = g.shape
        if p == 0:
            return 0.0 if np.allclose(d, 0.0) else np.inf
        # variables [a (p), t]; minimise t; G a = d; a - t <= 0; -a - t <= 0
        cost = np.zeros(p + 1)
        cost[-1] = 1.0
        eye = np.eye(p)
        a_ub = np.block([[eye, -np.ones((p, 1))], [-eye, -np.ones((p, 1))]])
        res = linprog(
            cost,
            A_ub=a_ub,
            b_ub=np.zeros(2 * p),
            A_eq=np.hstack([g, np.zeros((n, 1))]),
            b_eq=d,
            bounds=[(None, None)] * p + [(0, None)],
            method="highs",
        )
        if res.status == 2:  # infeasible: d is not in the span of the generators
            return np.inf
        if res.status != 0:
            raise RuntimeError(f"zonotope LP failed: {res.message}")
        return float(res.x[-1])

    # ----------------------------------------------------------------- intersection
    def intersects_halfspace(self, a, b: float) -> bool:
        """Closed form: ``Z ∩ {x : a.x <= b} != ∅  <=>  -h_Z(-a) <= b``."""
        a = np.asarray(a, dtype=float)
        return bool(-self.support(-a) <= b)

    def separating_gap(self, other: Zonotope, directions: np.ndarray) -> np.ndarray:
        """``min_{y in other} d.y - max_{x in self} d.x`` per direction: > 0 proves disjointness along ``d``."""
        return -other.support(-directions) - self.support(directions)

    def precheck_separated(self, other: Zonotope) -> bool:
        """Fast conservative test: True only if a separating direction is found among a few cheap candidates."""
        d = other.c - self.c
        cand = [np.eye(self.dim), -np.eye(self.dim)]
        if np.linalg.norm(d) > 0:
            cand.append(d[None, :] / np.linalg.norm(d))
        return bool((self.separating_gap(other, np.vstack(cand)) > 0).any())

    def intersects(self, other: Zonotope, method: Literal["auto", "lp", "hrep"] = "auto") -> bool:
        """Exact zonotope-zonotope intersection: ``c2 - c1 ∈ <0, [G1, G2]>``.

        ``auto``: pre-check (separating axes), then the closed-form H-representation of the Minkowski difference in
        low dimensions, else the HiGHS LP. Boxes are zonotopes, so this is also the zonotope-box test.
        """
        if other.dim != self.dim:
            raise ValueError(f"zonotope.intersects: dimension mismatch {self.dim} vs {other.dim}")
        if method == "auto" and self.precheck_separated(other):
            return False
        diff = Zonotope._raw(np.zeros(self.dim), np.hstack([self.G, other.G]))
        d = other.c - self.c
        if method in ("auto", "hrep"):
            hs = diff.halfspaces()
            if hs is not None:
                h, b = hs
                return bool((h @ d <= b + INTERSECT_TOL * (1.0 + np.abs(b))).all())
            if method == "hrep":
                raise ValueError("zonotope.intersects: H-representation unavailable (degenerate or too large)")
        return diff._lp_scale(d) <= 1.0 + INTERSECT_TOL

    def intersects_box(self, box: Interval) -> bool:
        return self.intersects(Zonotope.from_interval(as_interval(box)))
