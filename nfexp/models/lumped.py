"""The arm's lumped parameters a1..a7 (eq. 2.5) from its physical data, a payload at the tip, and
the conditions they must meet.  Plain Python on floats, no kernel: the config schema validates
with it without compiling anything (tests/test_layering.py checks that this module imports
nothing), the packing (:mod:`nfexp.prepare.pack`) fills the parameter blocks with it.

a1 = m1 lc1^2 + I1 + m2 l1^2 [kg m^2], a2 = m2 l1 lc2 [kg m^2], a3 = m2 lc2^2 + I2 [kg m^2],
a4 = b1 [N m s], a5 = b2 [N m s], a6 = (m1 lc1 + m2 l1) g [N m], a7 = m2 lc2 g [N m].
"""
from __future__ import annotations

import math


def lumped_parameters(m1: float, m2: float, l1: float, lc1: float, lc2: float, I1: float, I2: float,
                      b1: float, b2: float, g: float) -> list[float]:
    """a1..a7 of eq. 2.5 from the masses m [kg], lengths l, lc [m], inertias I [kg m^2] about the
    centres of mass, viscous frictions b [N m s] and gravity g [m/s^2]."""
    return [m1 * lc1 ** 2 + I1 + m2 * l1 ** 2, m2 * l1 * lc2, m2 * lc2 ** 2 + I2, b1, b2,
            (m1 * lc1 + m2 * l1) * g, m2 * lc2 * g]


def with_payload(a, mass: float, l1: float, l2: float, g: float) -> list[float]:
    """a1..a7 with a point mass ``mass`` [kg] at the tip of links l1, l2 [m] under gravity g [m/s^2]:
    + m l1^2, m l1 l2, m l2^2, 0, 0, m g l1, m g l2 (eq. 2.5 with the mass lumped into link 2)."""
    a = list(a)
    if mass:
        a[0] += mass * l1 ** 2
        a[1] += mass * l1 * l2
        a[2] += mass * l2 ** 2
        a[5] += mass * g * l1
        a[6] += mass * g * l2
    return a


def computable(a) -> bool:
    """Every a_i finite, and a1..a3 squared too (the mass matrix's determinant is computed from them)."""
    return all(math.isfinite(v) for v in a) and all(math.isfinite(v * v) for v in a[:3])


def positive_definite(a) -> bool:
    """M(q) = [[a1, a2 cos(q2 - q1)], [a2 cos(q2 - q1), a3]] (eq. 2.5) positive definite for every q:
    a1 > 0, a3 > 0 and a1 a3 > a2^2 (the determinant is smallest where |cos| = 1)."""
    a1, a2, a3 = a[0], a[1], a[2]
    return a1 > 0 and a3 > 0 and a1 * a3 - a2 * a2 > 0
