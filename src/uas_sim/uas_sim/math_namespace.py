"""The elementary functions the model and the controller are written against, so one code path serves three uses.

Why: the reach layer needs Jacobians/Hessians of the very same closed loop the simulator flies (no twin model).
`quadrotor.dynamics` and `tracking.FlatnessTracker.control_law` are written component-wise against a
`MathNamespace`; the components may be

- python floats            -> `SCALAR`  (lean single-vehicle path, >= 10k steps/s),
- numpy arrays of shape (N,) -> `NUMPY`  (batched over N vehicles; also 0-d numpy scalars),
- sympy expressions        -> `sympy_namespace()` (symbolic Jacobians for uas_reach).

`guard_cos_phi` is the explicit handling of the Euler-angle singularity of the seed's Z-X-Y angles
(det R_w = cos(phi)): numeric namespaces raise `EulerSingularityError`, the symbolic one does nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

COS_PHI_MIN = 1e-6  # |cos(phi)| below this is treated as the Euler singularity [-]


class EulerSingularityError(ValueError):
    """Roll reached +-90 deg, where the Z-X-Y Euler rates (seed's R_w) are undefined."""


@dataclass(frozen=True)
class MathNamespace:
    """sin/cos/sqrt/min/max plus `array` (build the result) and the singularity guard."""

    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    sqrt: Callable[[Any], Any]
    minimum: Callable[[Any, Any], Any]
    maximum: Callable[[Any, Any], Any]
    array: Callable[[list], Any]
    guard_cos_phi: Callable[[Any], None]


def _guard_scalar(c: float) -> None:
    if not abs(c) >= COS_PHI_MIN:  # also catches NaN
        raise EulerSingularityError(f"state.phi: |cos(phi)| = {abs(c):.3g} < {COS_PHI_MIN} (roll at +-90 deg)")


def _guard_array(c: Any) -> None:
    bad = ~(np.abs(c) >= COS_PHI_MIN)
    if np.any(bad):
        raise EulerSingularityError(
            f"state.phi: |cos(phi)| < {COS_PHI_MIN} (roll at +-90 deg) for vehicle(s) {np.flatnonzero(bad).tolist()}"
        )


def _stack_last(components: list) -> np.ndarray:
    """Components of shape () or (N,) -> array (k,) or (N, k): the vehicle index stays first."""
    return np.stack(np.broadcast_arrays(*components), axis=-1).astype(float, copy=False)


SCALAR = MathNamespace(math.sin, math.cos, math.sqrt, min, max, tuple, _guard_scalar)
NUMPY = MathNamespace(np.sin, np.cos, np.sqrt, np.minimum, np.maximum, _stack_last, _guard_array)


def sympy_namespace() -> MathNamespace:
    """Namespace over sympy expressions; results are column `sympy.Matrix`. Imported lazily (sympy is slow to load)."""
    import sympy

    return MathNamespace(sympy.sin, sympy.cos, sympy.sqrt, sympy.Min, sympy.Max, sympy.Matrix, lambda c: None)
