"""An independent implementation of the controller (eqs. 2.7, 3.1-3.7, 4.2-4.10), for the tests only.

Nothing here imports nfexp: it reads a *resolved* config (the dict of config.resolved.yaml) and
computes, in plain numpy, what the controller outputs and how its rule base changes, from the
paper's equations and the manual's documented choices (docs/model.md) (the robust term, the force-augmented
learning signal, the e-modification on ||L s||).  The rule base is passed as W (NR,), C (NR, 2)
and R (NR, 2) (centre and width of rule j on input i), rules ordered subsystem by subsystem with
input 2 fastest.
"""
from __future__ import annotations

import math

import numpy as np


def nominal_lumped(cfg: dict) -> np.ndarray:
    """a1..a7 of the controller's nominal model (eq. 2.5), payload and scale factors included."""
    m = cfg["controller"]["model"]
    if m.get("a1") is not None:
        a = np.array([m[f"a{i}"] for i in range(1, 8)], dtype=float)
    else:
        a = np.array([m["m1"] * m["lc1"] ** 2 + m["I1"] + m["m2"] * m["l1"] ** 2,
                      m["m2"] * m["l1"] * m["lc2"], m["m2"] * m["lc2"] ** 2 + m["I2"], m["b1"], m["b2"],
                      (m["m1"] * m["lc1"] + m["m2"] * m["l1"]) * m["g"], m["m2"] * m["lc2"] * m["g"]])
    mp, l1, l2, g = m.get("payload") or 0.0, m["l1"], m["l2"], m["g"]
    a = a + mp * np.array([l1 * l1, l1 * l2, l2 * l2, 0.0, 0.0, g * l1, g * l2])
    for name, f in (m.get("scale") or {}).items():
        a[int(name[1]) - 1] *= f
    return a


def geometry(cfg: dict, l1: float, l2: float):
    """delta = q1 - q2 on the circle (eq. 2.7) and the offset theta - phi of the tip's polar angle."""
    R = cfg["constraint"]["radius"]
    hc = (R * R - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    delta = math.acos(hc) * (1.0 if cfg["constraint"]["elbow"] == "down" else -1.0)
    # the tip l1 e^{i q1} + l2 e^{i (q1 - delta)} has polar angle q1 - atan2(l2 sin delta, l1 + l2 cos delta)
    return delta, math.atan2(l2 * math.sin(delta), l1 + l2 * math.cos(delta))


def _move(profile: str, tau: float, fa: float):
    """p, dp/dtau, d2p/dtau2 of one normalised move (quintic, trapezoidal velocity, cycloidal)."""
    if tau <= 0:
        return 0.0, 0.0, 0.0
    if tau >= 1:
        return 1.0, 0.0, 0.0
    if profile == "quintic":
        return (10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4,
                60 * tau - 180 * tau**2 + 120 * tau**3)
    if profile == "cycloidal":
        w = 2 * math.pi
        return tau - math.sin(w * tau) / w, 1 - math.cos(w * tau), w * math.sin(w * tau)
    vmax = 1 / (1 - fa)
    acc = vmax / fa
    if tau < fa:
        return acc * tau**2 / 2, acc * tau, acc
    if tau <= 1 - fa:
        return acc * fa**2 / 2 + vmax * (tau - fa), vmax, 0.0
    return 1 - acc * (1 - tau) ** 2 / 2, acc * (1 - tau), -acc


def path(cfg: dict, t: float):
    """phi_d, phi_d', phi_d'' of the tip along the circle."""
    pa = cfg["reference"]["path"]
    phi0 = math.radians(pa["start_deg"]) if pa.get("start_deg") is not None else pa["start_rad"]
    phi1 = math.radians(pa["end_deg"]) if pa.get("end_deg") is not None else pa["end_rad"]
    T, tl = pa["duration"], t - pa["t_start"]
    sgn, base = 1.0, phi0
    if tl > 0 and pa["motion"] == "periodic":
        period = 2 * (T + pa["dwell"])
        tl = tl % period
        if T < tl <= T + pa["dwell"]:
            return phi1, 0.0, 0.0
        if tl > 2 * T + pa["dwell"]:
            return phi0, 0.0, 0.0
        if tl > T + pa["dwell"]:
            tl, sgn, base = tl - T - pa["dwell"], -1.0, phi1
    p, dp, ddp = _move(pa["profile"], tl / T, pa["accel_fraction"])
    span = sgn * (phi1 - phi0)
    return base + span * p, span * dp / T, span * ddp / T**2


def lam_d(cfg: dict, t: float) -> float:
    """The desired multiplier (N/m) of reference.force."""
    fo = cfg["reference"]["force"]
    k = 1 / (2 * cfg["constraint"]["radius"]) if fo["unit"] == "N" else 1.0
    v, t0 = fo["value"] * k, fo["t_start"]
    if fo["profile"] == "constant":
        return v
    if fo["profile"] == "step":
        return v if t >= t0 else 0.0
    if fo["profile"] == "quintic_ramp":
        return v * _move("quintic", (t - t0) / fo["rise_time"], 0.25)[0]
    return v + fo["amplitude"] * k * math.sin(2 * math.pi * fo["frequency"] * (t - t0))


def g_split(a, delta, theta, dtheta, v, dv):
    """g1..g6 of eq. 3.7 (cos(delta) = hc, sin(delta) = +-sqrt(1 - hc^2) by the branch)."""
    c, s = math.cos(delta), math.sin(delta)
    return np.array([(a[0] + a[1] * c) * dv, a[1] * s * dtheta * v, a[3] * dtheta + a[5] * math.cos(theta),
                     (a[1] * c + a[2]) * dv, -a[1] * s * dtheta * v, a[4] * dtheta + a[6] * math.cos(theta - delta)])


def regressor_matrix(q, dq, dqr, ddqr) -> np.ndarray:
    """Y (2, 7) with M(q) ddqr + C(q, dq) dqr + F(dq) + G(q) = Y a, built column by column.

    f is linear in a, so column i is f evaluated with a = e_i (the i-th unit vector), from the
    matrices themselves: M = [[a1, a2 cos(q1 - q2)], [a2 cos(q1 - q2), a3]],
    C = a2 sin(q1 - q2) [[0, dq2], [-dq1, 0]] (C dq = the centripetal terms of eq. 2.5),
    F = [a4 dq1, a5 dq2], G = [a6 cos q1, a7 cos q2].
    """
    Y = np.zeros((2, 7))
    for i in range(7):
        a = np.zeros(7)
        a[i] = 1.0
        c, s = math.cos(q[0] - q[1]), math.sin(q[0] - q[1])
        M = np.array([[a[0], a[1] * c], [a[1] * c, a[2]]])
        Cm = a[1] * s * np.array([[0.0, dq[1]], [-dq[0], 0.0]])
        Fv = np.array([a[3] * dq[0], a[4] * dq[1]])
        G = np.array([a[5] * math.cos(q[0]), a[6] * math.cos(q[1])])
        Y[:, i] = M @ np.asarray(ddqr) + Cm @ np.asarray(dqr) + Fv + G
    return Y


def regressor_groups(a_hat, q, dq, v, dv) -> np.ndarray:
    """The six term groups of Y a_hat that are g1..g6 (eq. 3.7) on the constraint (docs/model.md)."""
    c, s = math.cos(q[0] - q[1]), math.sin(q[0] - q[1])        # s = sin(q1 - q2) = sin(delta) on the circle
    a = a_hat
    return np.array([a[0] * dv + a[1] * c * dv, a[1] * s * dq[1] * v, a[3] * dq[0] + a[5] * math.cos(q[0]),
                     a[1] * c * dv + a[2] * dv, -a[1] * s * dq[0] * v, a[4] * dq[1] + a[6] * math.cos(q[1])])


def gamma_matrix(G) -> np.ndarray:
    G = np.asarray(G, dtype=float)
    return G * np.eye(7) if G.ndim == 0 else (np.diag(G) if G.ndim == 1 else G)


def outputs(cfg: dict, t: float, q, dq, lam_meas: float, W, C, R) -> dict:
    """Everything the controller outputs at (t, q, dq, lam_meas) with rule base (W, C, R)."""
    ctl = cfg["controller"]
    m = ctl["model"]
    g = ctl["gains"]
    KD, Lam, KF = np.array(g["K_D"], dtype=float), g["Lambda"], g["K_F"]
    delta, off = geometry(cfg, m["l1"], m["l2"])
    phi_d, dphi_d, ddphi_d = path(cfg, t)
    th_d, dth_d, ddth_d = phi_d + off, dphi_d, ddphi_d                 # theta_d = phi_d + offset (eq. 2.7)
    th, dth = q[0], dq[0]                                             # theta = q1
    e, de = th_d - th, dth_d - dth                                    # eq. 3.1
    s = de + Lam * e
    sig = {"theta": th, "dtheta": dth, "v": dth_d + Lam * e, "dv": ddth_d + Lam * de, "e": e, "de": de, "s": s,
           "theta_d": th_d, "dtheta_d": dth_d, "ddtheta_d": ddth_d}
    J = 2 * m["l1"] * m["l2"] * math.sin(q[0] - q[1]) * np.array([-1.0, 1.0])   # eq. 2.4, nominal lengths
    a = nominal_lumped(cfg)
    subs = ctl["compensator"]["subsystems"]
    comp = ctl["compensator"]["type"]
    NR = len(W)
    Phi, A, B = np.zeros(NR), np.zeros((NR, 2)), np.zeros((NR, 2))
    out_of = np.zeros(NR, dtype=int)
    ghat = np.zeros(len(subs))
    gk = g_split(a, delta, sig["theta"], sig["dtheta"], sig["v"], sig["dv"])
    first = 0
    for k, sub in enumerate(subs):
        n = sub["inputs"][0]["n"] * sub["inputs"][1]["n"]
        sl = slice(first, first + n)
        x = np.array([sig[sub["inputs"][0]["signal"]], sig[sub["inputs"][1]["signal"]]])
        d = x - C[sl]
        Phi[sl] = np.exp(-np.sum((R[sl] * d) ** 2, axis=1))            # eq. 4.5
        B[sl] = 2 * R[sl] ** 2 * d * Phi[sl, None]                      # d phi / d c
        A[sl] = -2 * R[sl] * d ** 2 * Phi[sl, None]                     # d phi / d r
        out_of[sl] = sub["output"] - 1
        if comp == "rbf" and ctl["compensator"].get("normalise") and Phi[sl].sum() > 1e-300:
            Phi[sl] = Phi[sl] / Phi[sl].sum()                           # normalised RBF (fuzzy basis)
        if comp in ("neuro_fuzzy", "rbf"):
            ghat[k] = W[sl] @ Phi[sl]                                   # eq. 4.2
        elif comp == "exact":
            ghat[k] = gk[int(sub["target"][1]) - 1]
        first += n
    Y = regressor_matrix(q, dq, [sig["v"]] * 2, [sig["dv"]] * 2)     # q'_r = L v, q''_r = L dv
    if comp == "regressor":
        grp = regressor_groups(W[:7], q, dq, sig["v"], sig["dv"])
        ghat = np.array([grp[int(sb["target"][1]) - 1] for sb in subs])
        fhat = Y @ W[:7]
    elif comp == "exact":
        fhat = np.array([gk[:3].sum(), gk[3:].sum()])                  # eq. 3.6 with f itself
    else:
        fhat = np.array([ghat[np.array([sb["output"] == 1 for sb in subs])].sum(),
                         ghat[np.array([sb["output"] == 2 for sb in subs])].sum()])
    Ls = np.array([s, s])
    lam_tilde = lam_d(cfg, t) - lam_meas
    upd = KD * Ls                                                     # K_D L s
    uf = J * (lam_d(cfg, t) + KF * lam_tilde)                         # J^T (lam_d + K_F lam_tilde)
    rb = ctl["robust"]
    Wn = float(np.linalg.norm(W))
    ur = -rb["K_z"] * (Wn + rb["W_max"]) * Ls / (np.linalg.norm(Ls) + rb["eps"])   # sigma (eq. 4.10)
    u = fhat + upd - uf - ur                                          # eq. 3.5
    gam = ctl["adaptation"]["force_gain"]
    E = Ls - gam * (1 + KF) * J * lam_tilde / KD.mean() if KD.mean() > 0 else Ls
    return dict(u=u, uc=fhat, upd=upd, uf=uf, ur=ur, E=E, W_norm=Wn, ghat=ghat, lam_d=lam_d(cfg, t),
                lam_tilde=lam_tilde, J=J, phi_d=phi_d, sig=sig, Phi=Phi, A=A, B=B, out_of=out_of, Y=Y)


def derivative(cfg: dict, o: dict, W, C, R):
    """dW, dC, dR of eqs. 4.8-4.9 (E in place of L s, e-modification k ||L s||) at outputs ``o``."""
    ctl = cfg["controller"]
    comp = ctl["compensator"]["type"]
    ad = ctl["adaptation"]
    if comp == "regressor":
        # Slotine-Li in this sign convention: a_hat' = Gamma [Y^T E - sigma (a_hat - a)], then the projection
        rg = ctl["regressor"]
        a_nom = nominal_lumped(cfg)
        d = gamma_matrix(rg["Gamma"]) @ (o["Y"].T @ o["E"] - rg["sigma"] * (W[:7] - a_nom))
        for name, (lo, hi) in (rg.get("bounds") or {}).items():
            i = int(name[1]) - 1
            if (W[i] >= hi and d[i] > 0) or (W[i] <= lo and d[i] < 0):
                d[i] = 0.0
        dW = np.zeros_like(W)
        dW[:7] = d
        return dW, np.zeros_like(C), np.zeros_like(R)
    if comp == "rbf":
        Eo = o["E"][o["out_of"]]
        ke = ad["k"] * math.sqrt(2) * abs(o["sig"]["s"])
        dW = ad["F_W"] * float(ad["weights"]) * (o["Phi"] * Eo - ke * W)
        return dW, np.zeros_like(C), np.zeros_like(R)
    if comp != "neuro_fuzzy":
        return np.zeros_like(W), np.zeros_like(C), np.zeros_like(R)
    Eo = o["E"][o["out_of"]]
    ke = ad["k"] * math.sqrt(2) * abs(o["sig"]["s"])
    lin = o["Phi"] - np.sum(o["A"] * R, 1) - np.sum(o["B"] * C, 1)
    dW = ad["F_W"] * float(ad["weights"]) * (lin * Eo - ke * W)
    dR = ad["F_r"] * float(ad["widths"]) * (o["A"] * (W * Eo)[:, None] - ke * R)
    dC = ad["F_c"] * float(ad["centres"]) * (o["B"] * (W * Eo)[:, None] - ke * C)
    return dW, dC, dR
