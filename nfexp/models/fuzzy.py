"""Zero-order Sugeno neuro-fuzzy subsystems with Gaussian premises (eqs. 4.1-4.6).

Each subsystem has two inputs x1, x2 and N = n1*n2 rules; rule j has its own centres c_j1,
c_j2 and widths r_j1, r_j2 (the paper adapts them per rule: 6 x 9 x 2 = 108 of each):

    phi_j = exp(-r_j1^2 (x1 - c_j1)^2 - r_j2^2 (x2 - c_j2)^2)         (eq. 4.5)
    g_hat = sum_j w_j phi_j = W^T Phi                                  (eq. 4.2)
    d phi_j / d c_ji =  2 r_ji^2 (x_i - c_ji) phi_j                     (the paper's B)
    d phi_j / d r_ji = -2 r_ji  (x_i - c_ji)^2 phi_j                    (the paper's A)

:func:`premises` is the per-step kernel (Phi and both derivative sets of every rule of every
subsystem); :func:`phi_and_grads` is the same mathematics vectorised with numpy, for the offline fit.
"""
from __future__ import annotations

import math

import numpy as np

from ..jit import jit
from ..layout import RS, RW


@jit(inline=True)
def rule_blocks(z, NR):
    """The centre and width blocks c1, c2, r1, r2 (layout RS, NR values each) of a controller state
    ``z``, or of its derivative, as views."""
    return (z[RS.c1 * NR:RS.c1 * NR + NR], z[RS.c2 * NR:RS.c2 * NR + NR],
            z[RS.r1 * NR:RS.r1 * NR + NR], z[RS.r2 * NR:RS.r2 * NR + NR])


@jit
def premises(z, Rw):
    """phi_j (eq. 4.5) and its derivatives for every rule j at its inputs Rw[x1, j], Rw[x2, j].

    ``z`` is the controller state (blocks W, c1, c2, r1, r2 of NR values, layout RS); the results
    go to the rows phi, dphi_dc1, dphi_dc2, dphi_dr1, dphi_dr2 of the workspace ``Rw`` (layout RW).
    Three passes over the rules on one-dimensional views, so that the two without exp vectorise
    (measured: 400 ns for 54 rules, against 600 ns for one pass).
    """
    NR = Rw.shape[1]
    c1, c2, r1, r2 = rule_blocks(z, NR)
    x1 = Rw[RW.x1]
    x2 = Rw[RW.x2]
    phi = Rw[RW.phi]
    for j in range(NR):
        z1 = r1[j] * (x1[j] - c1[j])
        z2 = r2[j] * (x2[j] - c2[j])
        phi[j] = -(z1 * z1 + z2 * z2)
    for j in range(NR):
        phi[j] = math.exp(phi[j])
    B1 = Rw[RW.dphi_dc1]
    B2 = Rw[RW.dphi_dc2]
    A1 = Rw[RW.dphi_dr1]
    A2 = Rw[RW.dphi_dr2]
    for j in range(NR):
        d1 = x1[j] - c1[j]
        d2 = x2[j] - c2[j]
        p = phi[j]
        B1[j] = 2.0 * r1[j] * r1[j] * d1 * p
        B2[j] = 2.0 * r2[j] * r2[j] * d2 * p
        A1[j] = -2.0 * r1[j] * d1 * d1 * p
        A2[j] = -2.0 * r2[j] * d2 * d2 * p


def phi_and_grads(xin: np.ndarray, c: np.ndarray, r: np.ndarray):
    """Vectorised eq. 4.5 and its derivatives for points xin (..., 2) and rules c, r (N, 2).

    Returns Phi (..., N), dPhi/dc (..., N, 2), dPhi/dr (..., N, 2).
    """
    d = xin[..., None, :] - c            # (..., N, 2)
    phi = np.exp(-np.sum((r * d) ** 2, axis=-1))
    dc = 2.0 * r * r * d * phi[..., None]
    dr = -2.0 * r * d * d * phi[..., None]
    return phi, dc, dr


def grid_rules(centres1, widths1, centres2, widths2):
    """Rule-wise (N, 2) centres and widths of the n1 x n2 grid (input 2 fastest)."""
    c = np.array([(a, b) for a in centres1 for b in centres2], dtype=float)
    r = np.array([(a, b) for a in widths1 for b in widths2], dtype=float)
    return c, r


def initial_mfs(n: int, range_=None, centres=None, widths=None, overlap: float = 0.5):
    """Initial centres and widths of one input's n Gaussian MFs (eq. 4.4).

    Centres: explicit, or spread evenly over ``range_`` (one MF: the middle).  Widths: explicit,
    or r = sqrt(-ln(overlap)) / (spacing / 2), so neighbours cross at ``overlap``; one MF gets
    the width its range would give two.
    """
    if centres is not None:
        c = np.array(centres, dtype=float)
    else:
        lo, hi = range_
        c = np.linspace(lo, hi, n) if n > 1 else np.array([0.5 * (lo + hi)])
    if widths is not None:
        r = np.array(widths, dtype=float)
    else:
        if n > 1:
            spacing = np.min(np.diff(np.sort(c)))
        else:
            spacing = (range_[1] - range_[0]) if range_ else 1.0
        if spacing <= 0:
            spacing = 1.0
        r = np.full(n, math.sqrt(-math.log(overlap)) / (0.5 * spacing))
    return c, r
