"""Holonomic constraints h(q) = 0 on the tip (eqs. 2.2-2.4).

The kernel dispatches on the integer code ``P[CONSTRAINT]``.  Only the circle centred at the
base exists now; a straight wall is added as one more pydantic class in
:mod:`nfexp.config` (``Constraint`` union, its own ``type``) and one more branch here that
returns h, J and J'q' for it (and, for the controller, its reduced coordinate).
"""
import math

from .jit import jit
from .params import L1, L2, RAD


@jit
def circle(q1, q2, dq1, dq2, P):
    """h(q) (eq. 2.3), J(q) = dh/dq (eq. 2.4) and the curvature term J'(q, q') q'.

    h  = l1^2 + l2^2 + 2 l1 l2 cos(q1 - q2) - R^2          [m^2]
    J  = 2 l1 l2 sin(q1 - q2) [-1, 1]                        [m^2/rad]
    J'q' = -2 l1 l2 cos(q1 - q2) (dq1 - dq2)^2               [m^2/s^2]
    Returns (h, J1, J2, Jdq).
    """
    l1, l2, R = P[L1], P[L2], P[RAD]
    d = q1 - q2
    k = 2.0 * l1 * l2
    h = l1 * l1 + l2 * l2 + k * math.cos(d) - R * R
    sd = k * math.sin(d)
    w = dq1 - dq2
    return h, -sd, sd, -k * math.cos(d) * w * w


@jit
def constraint(q1, q2, dq1, dq2, P):
    """Dispatch on P[CONSTRAINT] (0 = circle); returns (h, J1, J2, Jdq)."""
    return circle(q1, q2, dq1, dq2, P)


@jit
def tip(q1, q2, P):
    """Forward kinematics y = k(q) (eq. 2.1): tip position (x, y) in m."""
    return (P[L1] * math.cos(q1) + P[L2] * math.cos(q2),
            P[L1] * math.sin(q1) + P[L2] * math.sin(q2))
