"""An independent model of the planar two-link arm, written for the tests only.

Nothing here imports nfexp: the equations are built from the link kinematics (centres of mass
and the tip as particles, plus each link's rotational inertia about its centre of mass), in
absolute joint angles q1, q2 (link i is at angle q_i from the x axis, gravity along -y).

For a set of particles p_k(q) with Jacobians J_k = dp_k/dq (and rigid-body rotations whose
angular velocity is dq_i itself, so their Jacobian is constant), the Lagrange equations are

    sum_k m_k J_k^T (J_k ddq + Jdot_k dq) + diag(I1, I2) ddq + dV/dq = Q,

i.e. M = sum_k m_k J_k^T J_k + diag(I1, I2), C dq = sum_k m_k J_k^T (Jdot_k dq) and
G = dV/dq = sum_k m_k g J_k^T e_y.
"""
from __future__ import annotations

import numpy as np


KEYS = ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "b1", "b2", "g")


def phys_from_yaml(cfg: dict) -> dict:
    """The physical data from a resolved config (dict loaded from config.resolved.yaml)."""
    pl = cfg["plant"]
    out = {k: float(pl[k]) for k in KEYS}
    out["R"] = float(cfg["constraint"]["radius"])
    return out


def phys_of(exp) -> dict:
    """The same from a validated experiment object (its plant's physical data and the radius)."""
    out = {k: float(getattr(exp.plant, k)) for k in KEYS}
    out["R"] = float(exp.constraint.radius)
    return out


def _particles(p: dict, q1, q2, dq1, dq2, m_tip=0.0):
    """(mass, J (n,2,2), Jdot dq (n,2)) of every particle, vectorised over samples."""
    c1, s1, c2, s2 = np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2)
    z = np.zeros_like(q1)
    l1, l2, lc1, lc2 = p["l1"], p["l2"], p["lc1"], p["lc2"]
    # centre of mass of link 1: lc1 (c1, s1)
    J_1 = np.stack([np.stack([-lc1 * s1, z], -1), np.stack([lc1 * c1, z], -1)], -2)
    a_1 = np.stack([-lc1 * c1 * dq1 ** 2, -lc1 * s1 * dq1 ** 2], -1)
    # centre of mass of link 2: l1 (c1, s1) + lc2 (c2, s2)
    J_2 = np.stack([np.stack([-l1 * s1, -lc2 * s2], -1), np.stack([l1 * c1, lc2 * c2], -1)], -2)
    a_2 = np.stack([-l1 * c1 * dq1 ** 2 - lc2 * c2 * dq2 ** 2,
                    -l1 * s1 * dq1 ** 2 - lc2 * s2 * dq2 ** 2], -1)
    # tip (a payload point mass): l1 (c1, s1) + l2 (c2, s2)
    J_t = np.stack([np.stack([-l1 * s1, -l2 * s2], -1), np.stack([l1 * c1, l2 * c2], -1)], -2)
    a_t = np.stack([-l1 * c1 * dq1 ** 2 - l2 * c2 * dq2 ** 2,
                    -l1 * s1 * dq1 ** 2 - l2 * s2 * dq2 ** 2], -1)
    m_tip = np.broadcast_to(np.asarray(m_tip, dtype=float), np.shape(q1))
    return [(p["m1"], J_1, a_1), (p["m2"], J_2, a_2), (m_tip, J_t, a_t)]


def dynamics(p: dict, q1, q2, dq1, dq2, m_tip=0.0):
    """M (n,2,2), C dq (n,2), F (n,2), G (n,2) for arrays of samples."""
    q1, q2, dq1, dq2 = (np.asarray(v, dtype=float) for v in (q1, q2, dq1, dq2))
    n = q1.shape
    M = np.zeros(n + (2, 2))
    M[..., 0, 0] += p["I1"]
    M[..., 1, 1] += p["I2"]
    Cdq = np.zeros(n + (2,))
    G = np.zeros(n + (2,))
    for m, J, acc in _particles(p, q1, q2, dq1, dq2, m_tip):
        m = np.broadcast_to(np.asarray(m, dtype=float), n)
        JT = np.swapaxes(J, -1, -2)
        M = M + m[..., None, None] * (JT @ J)
        Cdq = Cdq + m[..., None] * np.einsum("...ij,...j->...i", JT, acc)
        G = G + m[..., None] * p["g"] * JT[..., :, 1]          # dV/dq = m g dy/dq
    F = np.stack([p["b1"] * dq1, p["b2"] * dq2], -1)
    return M, Cdq, F, G


def tip(p: dict, q1, q2):
    return (p["l1"] * np.cos(q1) + p["l2"] * np.cos(q2),
            p["l1"] * np.sin(q1) + p["l2"] * np.sin(q2))


def constraint(p: dict, q1, q2):
    """h = x^2 + y^2 - R^2 and J = dh/dq = 2 x dx/dq + 2 y dy/dq (n, 2)."""
    x, y = tip(p, q1, q2)
    h = x * x + y * y - p["R"] ** 2
    J = np.stack([2 * x * (-p["l1"] * np.sin(q1)) + 2 * y * (p["l1"] * np.cos(q1)),
                  2 * x * (-p["l2"] * np.sin(q2)) + 2 * y * (p["l2"] * np.cos(q2))], -1)
    return h, J


def energy(p: dict, q1, q2, dq1, dq2, m_tip=0.0):
    """Kinetic + potential energy from the CoM (and tip) positions and velocities."""
    T = 0.5 * p["I1"] * dq1 ** 2 + 0.5 * p["I2"] * dq2 ** 2
    V = 0.0
    dq = np.stack([dq1, dq2], -1)
    l1, lc1, lc2, l2 = p["l1"], p["lc1"], p["lc2"], p["l2"]
    ys = [lc1 * np.sin(q1), l1 * np.sin(q1) + lc2 * np.sin(q2), l1 * np.sin(q1) + l2 * np.sin(q2)]
    for (m, J, _), y in zip(_particles(p, q1, q2, dq1, dq2, m_tip), ys):
        v = np.einsum("...ij,...j->...i", J, dq)
        T = T + 0.5 * m * np.sum(v * v, -1)
        V = V + m * p["g"] * y
    return T + V
