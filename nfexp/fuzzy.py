"""Zero-order Sugeno neuro-fuzzy subsystems with Gaussian premises (eqs. 4.1-4.6).

Each subsystem has two inputs x1, x2 and N = n1*n2 rules; rule j has its own centres c_j1,
c_j2 and widths r_j1, r_j2 (the paper adapts them per rule: 6 x 9 x 2 = 108 of each):

    phi_j = exp(-r_j1^2 (x1 - c_j1)^2 - r_j2^2 (x2 - c_j2)^2)         (eq. 4.5)
    g_hat = sum_j w_j phi_j = W^T Phi                                  (eq. 4.2)
    d phi_j / d c_ji =  2 r_ji^2 (x_i - c_ji) phi_j                     (the paper's B)
    d phi_j / d r_ji = -2 r_ji  (x_i - c_ji)^2 phi_j                    (the paper's A)

:func:`subsystem_eval` is the per-step kernel (one pass over the rules computes Phi and both
derivative sets together); :func:`phi_and_grads` is the same mathematics vectorised with
numpy, used by the offline fit and as an independent check in the tests.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import jit


@jit
def subsystem_eval(x1, x2, x, oW, oC, oR, first, nr, phi, dphi_dc, dphi_dr):
    """g_hat of one subsystem; fills phi[first:first+nr] and the (nr, 2) derivative rows.

    ``x`` is the state vector; its weights, centres and widths start at oW, oC, oR
    (centre of rule j, input i at x[oC + 2 j + i]).
    """
    g = 0.0
    for jj in range(nr):
        j = first + jj
        c1 = x[oC + 2 * j]
        c2 = x[oC + 2 * j + 1]
        r1 = x[oR + 2 * j]
        r2 = x[oR + 2 * j + 1]
        d1 = x1 - c1
        d2 = x2 - c2
        z1 = r1 * d1
        z2 = r2 * d2
        p = math.exp(-(z1 * z1 + z2 * z2))
        phi[j] = p
        dphi_dc[j, 0] = 2.0 * r1 * r1 * d1 * p
        dphi_dc[j, 1] = 2.0 * r2 * r2 * d2 * p
        dphi_dr[j, 0] = -2.0 * r1 * d1 * d1 * p
        dphi_dr[j, 1] = -2.0 * r2 * d2 * d2 * p
        g += x[oW + j] * p
    return g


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


def initial_mfs(inp) -> tuple[np.ndarray, np.ndarray]:
    """Initial centres and widths of one input (:class:`nfexp.config.MFInput`).

    Centres: explicit, or spread evenly over ``range`` (one MF: the middle).  Widths: explicit,
    or r = sqrt(-ln(overlap)) / (spacing / 2), so neighbours cross at ``overlap``; one MF gets
    the width its range would give two.
    """
    if inp.centres is not None:
        c = np.array(inp.centres, dtype=float)
    else:
        lo, hi = inp.range
        c = np.linspace(lo, hi, inp.n) if inp.n > 1 else np.array([0.5 * (lo + hi)])
    if inp.widths is not None:
        r = np.array(inp.widths, dtype=float)
    else:
        if inp.n > 1:
            spacing = np.min(np.diff(np.sort(c)))
        else:
            spacing = (inp.range[1] - inp.range[0]) if inp.range else 1.0
        if spacing <= 0:
            spacing = 1.0
        r = np.full(inp.n, math.sqrt(-math.log(inp.overlap)) / (0.5 * spacing))
    return c, r


def initial_rule_base(exp, NF: np.ndarray, P: np.ndarray):
    """W0 (NR,), C0 (NR, 2), R0 (NR, 2) for the resolved experiment."""
    comp = exp.controller.compensator
    NR = int(sum(int(NF[k, 5] * NF[k, 6]) for k in range(NF.shape[0])))
    W0, C0, R0 = np.zeros(NR), np.zeros((NR, 2)), np.zeros((NR, 2))
    for k, sub in enumerate(comp.subsystems):
        c1, r1 = initial_mfs(sub.inputs[0])
        c2, r2 = initial_mfs(sub.inputs[1])
        c, r = grid_rules(c1, r1, c2, r2)
        first, n = int(NF[k, 4]), len(c)
        C0[first:first + n], R0[first:first + n] = c, r
        if comp.initial_weights == "explicit":
            W0[first:first + n] = sub.weights
        elif comp.initial_weights == "fit":
            W0[first:first + n] = fit_weights(sub, c, r, P, comp.fit)
    return W0, C0, R0


def target_on_grid(sub, X: np.ndarray, P: np.ndarray, a: np.ndarray | None = None) -> np.ndarray:
    """The nominal g_k (eq. 3.7) at input points X (M, 2) of a subsystem.

    g_k depends on theta, dtheta, v, dv.  Signals that are not among the subsystem's inputs are
    taken from the tracking identities (v = dtheta when only one of them is an input), else
    dv = 0 and theta = the middle of the reference span.  For the paper's default subsystems
    every g_k depends on its two inputs only, so nothing is assumed.
    """
    from .params import A_NOM, COS_D, DELTA, PHI0, PHI1, SIN_D, TH_OFF
    from .plant import g_functions

    if a is None:
        a = P[A_NOM:A_NOM + 7]
    names = [sub.inputs[0].signal, sub.inputs[1].signal]
    sig = {}
    for i, nm in enumerate(names):
        base = {"theta_d": "theta", "dtheta_d": "dtheta", "ddtheta_d": "dv"}.get(nm, nm)
        sig[base] = X[:, i]
    if "v" not in sig and "dtheta" in sig:
        sig["v"] = sig["dtheta"]
    if "dtheta" not in sig and "v" in sig:
        sig["dtheta"] = sig["v"]
    zeros = np.zeros(len(X))
    theta = sig.get("theta", zeros + 0.5 * (P[PHI0] + P[PHI1]) + P[TH_OFF])
    dtheta, v, dv = sig.get("dtheta", zeros), sig.get("v", zeros), sig.get("dv", zeros)
    k = int(sub.target[1]) - 1
    out = np.empty(len(X))
    for m in range(len(X)):
        out[m] = g_functions(a, P[SIN_D], P[COS_D], P[DELTA], theta[m], dtheta[m], v[m], dv[m])[k]
    return out


def fit_weights(sub, c: np.ndarray, r: np.ndarray, P: np.ndarray, opts) -> np.ndarray:
    """Offline pretraining: ridge least squares of W to the nominal g_k on a grid.

    The grid covers each input's centre span widened by ``opts.margin`` on both sides, with
    ``opts.grid`` points per input; centres and widths stay at their initial grid.  The ridge
    weight is ``opts.ridge`` times the mean diagonal of Phi^T Phi.
    """
    axes = []
    for i in range(2):
        lo, hi = float(c[:, i].min()), float(c[:, i].max())
        span = hi - lo if hi > lo else 1.0 / float(r[:, i].mean())
        axes.append(np.linspace(lo - opts.margin * span, hi + opts.margin * span, opts.grid))
    X = np.stack(np.meshgrid(axes[0], axes[1], indexing="ij"), axis=-1).reshape(-1, 2)
    y = target_on_grid(sub, X, P)
    Phi, _, _ = phi_and_grads(X, c, r)
    A = Phi.T @ Phi
    lam = opts.ridge * float(np.mean(np.diag(A)))
    return np.linalg.solve(A + lam * np.eye(len(c)), Phi.T @ y)
