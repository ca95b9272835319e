"""The controller's initial rule base: centres and widths on their grid, and the conclusions W.

``initial_weights``: zeros; explicit (the config's weights); or fit - offline pretraining by
ridge least squares of each subsystem's W to the nominal g_k (eq. 3.7) of the controller's own
model on a grid over its inputs, as MATLAB's ``anfis`` initialises a rule base.
"""
from __future__ import annotations

import numpy as np

from ..layout import NF as NFC, PC
from ..models.arm import g_functions
from ..models.fuzzy import grid_rules, initial_mfs, phi_and_grads


def input_mfs(inp) -> tuple[np.ndarray, np.ndarray]:
    """Initial centres and widths of one input (:class:`nfexp.config.schema.MFInput`)."""
    return initial_mfs(inp.n, inp.range, inp.centres, inp.widths, inp.overlap)


#: rule bases already built in this process: (compensator as JSON, NF, P if fitted) -> (W0, C0, R0)
_BUILT: dict = {}
_BUILT_MAX = 64


def initial_rule_base(exp, NF: np.ndarray, P: np.ndarray):
    """W0 (NR,), C0 (NR, 2), R0 (NR, 2) for the resolved experiment (P: the controller block).

    Memoised on what it reads (the compensator section, NF, and P when the weights are fitted): the
    runs of a study that sweeps gains share one rule base; each call returns its own copies."""
    comp = exp.controller.compensator
    key = (comp.model_dump_json(), NF.tobytes(), P.tobytes() if comp.initial_weights == "fit" else b"")
    got = _BUILT.get(key)
    if got is None:
        got = _build_rule_base(comp, NF, P)
        if len(_BUILT) >= _BUILT_MAX:
            _BUILT.pop(next(iter(_BUILT)))
        _BUILT[key] = got
    return tuple(a.copy() for a in got)


def _build_rule_base(comp, NF: np.ndarray, P: np.ndarray):
    NR = int(sum(int(NF[k, NFC.n1] * NF[k, NFC.n2]) for k in range(NF.shape[0])))
    W0, C0, R0 = np.zeros(NR), np.zeros((NR, 2)), np.zeros((NR, 2))
    for k, sub in enumerate(comp.subsystems):
        c1, r1 = input_mfs(sub.inputs[0])
        c2, r2 = input_mfs(sub.inputs[1])
        c, r = grid_rules(c1, r1, c2, r2)
        first, n = int(NF[k, NFC.first]), len(c)
        C0[first:first + n], R0[first:first + n] = c, r
        if comp.initial_weights == "explicit":
            W0[first:first + n] = sub.weights
        elif comp.initial_weights == "fit":
            W0[first:first + n] = fit_weights(sub, c, r, P, comp.fit)
    return W0, C0, R0


def target_on_grid(sub, X: np.ndarray, P: np.ndarray) -> np.ndarray:
    """The controller's nominal g_k (eq. 3.7) at input points X (M, 2) of a subsystem.

    g_k depends on theta, dtheta, v, dv.  Signals that are not among the subsystem's inputs are
    taken from the tracking identities (v = dtheta when only one of them is an input), else
    dv = 0 and theta = the middle of the reference span.  For the paper's default subsystems
    every g_k depends on its two inputs only, so nothing is assumed.
    """
    a = P[PC.a1:PC.a7 + 1]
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
    theta = sig.get("theta", zeros + 0.5 * (P[PC.phi_start] + P[PC.phi_end]) + P[PC.theta_offset])
    dtheta, v, dv = sig.get("dtheta", zeros), sig.get("v", zeros), sig.get("dv", zeros)
    k = int(sub.target[1]) - 1
    out = np.empty(len(X))
    for m in range(len(X)):
        out[m] = g_functions(a, P[PC.sin_delta], P[PC.cos_delta], P[PC.delta], theta[m], dtheta[m], v[m], dv[m])[k]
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
