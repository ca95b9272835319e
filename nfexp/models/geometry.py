"""Kinematics and the holonomic constraint h(q) = 0 on the tip (eqs. 2.1-2.4, 2.7).

Functions take the geometry as scalars (l1, l2, R), so the plant (true geometry) and the
controller (its nominal geometry) call the same code with their own parameters.  Only the
circle centred at the base exists; another surface is one more function here returning
h, J and J'q', and one more code in :data:`nfexp.layout.CONSTRAINTS`.
"""
import math

from ..jit import jit


@jit
def circle(q1, q2, dq1, dq2, l1, l2, R):
    """h(q) (eq. 2.3), J(q) = dh/dq (eq. 2.4) and the curvature term J'(q, q') q'.

    h  = l1^2 + l2^2 + 2 l1 l2 cos(q1 - q2) - R^2          [m^2]
    J  = 2 l1 l2 sin(q1 - q2) [-1, 1]                        [m^2/rad]
    J'q' = -2 l1 l2 cos(q1 - q2) (dq1 - dq2)^2               [m^2/s^2]
    Returns (h, J1, J2, Jdq).
    """
    d = q1 - q2
    k = 2.0 * l1 * l2
    h = l1 * l1 + l2 * l2 + k * math.cos(d) - R * R
    sd = k * math.sin(d)
    w = dq1 - dq2
    return h, -sd, sd, -k * math.cos(d) * w * w


@jit
def tip(q1, q2, l1, l2):
    """Forward kinematics y = k(q) (eq. 2.1): tip position (x, y) in m."""
    return l1 * math.cos(q1) + l2 * math.cos(q2), l1 * math.sin(q1) + l2 * math.sin(q2)


@jit
def elbow_geometry(l1, l2, R, elbow):
    """The arm's configuration on the circle (eq. 2.7): (delta, sin delta, cos delta, theta offset).

    delta = q1 - q2 = elbow * acos(hc) with hc = (R^2 - l1^2 - l2^2) / (2 l1 l2) (elbow = +1 is
    the paper's branch, "down"; -1 the other); the tip's polar angle is phi = q1 - offset with
    offset = atan2(l2 sin delta, l1 + l2 cos delta), so theta_d = phi_d + offset.
    """
    hc = (R * R - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    d = math.acos(max(-1.0, min(1.0, hc)))
    if elbow < 0.0:
        d = -d
    sd = math.sin(d)
    cd = math.cos(d)
    return d, sd, cd, math.atan2(l2 * sd, l1 + l2 * cd)
