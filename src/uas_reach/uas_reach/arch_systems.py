"""ARCH-COMP NLN benchmark systems as ``fn(x, w, math_module)`` for :meth:`SymbolicODE.from_function` (issue 15).

One definition for the benchmark script (``bench/bench_arch_nln.py``) and the tests. Models follow the ARCH-COMP
NLN benchmark descriptions (Van der Pol: Geretti et al. 2020/2021; Laub–Loomis: Laub & Loomis 1998 as in
ARCH-COMP; QUAD: Beard's quadrotor with the benchmark's PD controllers, m = 1.4, Jx = Jy = 0.054, Jz = 0.104,
desired height 1, roll/pitch 0; equations retyped from the description).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from uas_reach.zonotope import Zonotope

System = Callable[[Sequence, Sequence, object], list]

#: Centre of the Laub–Loomis initial box (ARCH-COMP: ``x(0) ∈ c ± W``).
LAUB_LOOMIS_CENTRE = np.array([1.2, 1.05, 1.5, 2.4, 1.0, 0.1, 0.45])


def van_der_pol(mu: float) -> System:
    """``x' = y, y' = μ(1 - x²)y - x (+ w0 if the system is built with one input)``."""
    return lambda x, w, m: [x[1], mu * (1 - x[0] ** 2) * x[1] - x[0] + (w[0] if len(w) else 0)]


def laub_loomis(x, w, m) -> list:
    """The 7-D Laub–Loomis protein network (quadratic: no third-order Taylor term)."""
    return [
        1.4 * x[2] - 0.9 * x[0],
        2.5 * x[4] - 1.5 * x[1],
        0.6 * x[6] - 0.8 * x[1] * x[2],
        2 - 1.3 * x[2] * x[3],
        0.7 * x[0] - x[3] * x[4],
        0.3 * x[0] - 3.1 * x[5],
        1.8 * x[5] - 1.5 * x[1] * x[6],
    ]


def laub_loomis_box(width: float) -> Zonotope:
    return Zonotope.box(LAUB_LOOMIS_CENTRE - width, LAUB_LOOMIS_CENTRE + width)


def quadrotor(x, w, m) -> list:
    """12-D QUAD: positions x1..x3, velocities x4..x6, Euler angles x7..x9, body rates x10..x12."""
    g, mass, jx, jy, jz = 9.81, 1.4, 0.054, 0.054, 0.104
    u1, u2, u3 = 1.0, 0.0, 0.0  # desired height, roll, pitch
    thrust = mass * g - 10 * (x[2] - u1) + 3 * x[5]
    tau_phi = -(x[6] - u2) - x[9]
    tau_theta = -(x[7] - u3) - x[10]
    s7, c7, s8, c8, s9, c9 = m.sin(x[6]), m.cos(x[6]), m.sin(x[7]), m.cos(x[7]), m.sin(x[8]), m.cos(x[8])
    t8 = s8 / c8
    return [
        c8 * c9 * x[3] + (s7 * s8 * c9 - c7 * s9) * x[4] + (c7 * s8 * c9 + s7 * s9) * x[5],
        c8 * s9 * x[3] + (s7 * s8 * s9 + c7 * c9) * x[4] + (c7 * s8 * s9 - s7 * c9) * x[5],
        s8 * x[3] - s7 * c8 * x[4] - c7 * c8 * x[5],
        x[11] * x[4] - x[10] * x[5] - g * s8,
        x[9] * x[5] - x[11] * x[3] + g * c8 * s7,
        x[10] * x[3] - x[9] * x[4] + g * c8 * c7 - thrust / mass,
        x[9] + s7 * t8 * x[10] + c7 * t8 * x[11],
        c7 * x[10] - s7 * x[11],
        s7 / c8 * x[10] + c7 / c8 * x[11],
        (jy - jz) / jx * x[10] * x[11] + tau_phi / jx,
        (jz - jx) / jy * x[9] * x[11] + tau_theta / jy,
        (jx - jy) / jz * x[9] * x[10],
    ]
