"""Closed-loop behaviour and the integrators: computed torque, NF vs PD, the adaptation law,
RK4 vs solve_ivp, sampled vs continuous controller, compiled vs plain-Python kernels."""
from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

import _arm
from conftest import ROOT, experiment, run


def _rms(x):
    x = np.asarray(x)
    return float(np.sqrt(np.mean(x * x)))


# ----------------------------------------------------------------------------- closed loop


def test_computed_torque_is_exact():
    """With f_hat = f (eq. 3.4) and a start on the reference, e = 0 and lam = lam_d solve the loop.

    Projecting the dynamics on J (NOTES.md) gives lam - lam_d = J (M q'' + C q' + F + G - f_hat) /
    ((1 + K_F) |J|^2) = 0 when q follows the reference, so only integration error remains
    (measured ~2e-12 rad and ~1e-8 N/m at dt = 1e-3).
    """
    r = run("computed-torque")
    df = r.signals
    assert df["t"].iloc[-1] == pytest.approx(10.0)
    assert np.abs(df["e"]).max() < 1e-8
    assert np.abs(df["de"]).max() < 1e-7
    assert np.abs(df["lam_err"]).max() < 1e-6
    assert df["lam_d"].max() == pytest.approx(10.0)            # a real force is being tracked
    for k in range(1, 7):                                      # the compensator is the true model
        np.testing.assert_allclose(df[f"ghat_{k}"], df[f"g_{k}"], atol=1e-12)


@pytest.mark.parametrize("elbow", ["down", "up"])
@pytest.mark.parametrize("radius", [0.25, 0.6])
def test_computed_torque_error_dynamics_closed_form(elbow, radius):
    """Started off the reference, the exact compensator leaves a linear error system.

    With f_hat = f, eq. 3.3 becomes  Mbar s' = -Vbar s - L^T K_D L s, and on the circle
    Vbar = L^T [a2 sin(d) theta', -a2 sin(d) theta'] = 0, Mbar = a1 + 2 a2 hc + a3.  So
    s = s0 exp(-k t) with k = (K_D1 + K_D2) / Mbar, and e' + Lambda e = s gives e(t) in closed
    form, whatever the reference does.  Measured |e - e_exact| <= 1.2e-8 rad (RK4 at k dt ~ 0.2).
    """
    eps = 0.02
    sets = [f"constraint.elbow={elbow}", f"constraint.radius={radius}",
            f"simulation.initial.theta_error={eps}", "simulation.t_end=3.0"]
    exp = experiment("computed-torque", sets)
    df = run("computed-torque", sets).signals
    pl = exp.plant
    a1 = pl.m1 * pl.lc1 ** 2 + pl.I1 + pl.m2 * pl.l1 ** 2
    a2 = pl.m2 * pl.l1 * pl.lc2
    a3 = pl.m2 * pl.lc2 ** 2 + pl.I2
    hc = (radius ** 2 - pl.l1 ** 2 - pl.l2 ** 2) / (2 * pl.l1 * pl.l2)
    KD, Lam = exp.controller.gains.K_D, exp.controller.gains.Lambda
    k = (KD[0] + KD[1]) / (a1 + 2 * a2 * hc + a3)
    e0 = -eps                                      # e = theta_d - theta, theta(0) = theta_d(0) + eps
    s0 = Lam * e0                                  # de(0) = 0: both at rest
    t = df["t"].to_numpy()
    s = s0 * np.exp(-k * t)
    e = (e0 - s0 / (Lam - k)) * np.exp(-Lam * t) + s0 / (Lam - k) * np.exp(-k * t)
    assert np.abs(df["e"] - e).max() < 1e-7
    assert np.abs(df["s"] - s).max() < 1e-4 * abs(s0)
    assert abs(e[-1]) < 1e-3 * eps                 # it did converge within the run


def _metrics(df, window=2.0, force_from=2.0):
    t = df["t"].to_numpy()
    last = t >= t[-1] - window - 1e-12
    f = t >= force_from
    return (_rms(df["e"].to_numpy()[last]),
            _rms(df["lam_err"].to_numpy()[f]) / _rms(df["lam_d"].to_numpy()[f]))


def test_neuro_fuzzy_beats_pd():
    """Same gains, same plant: adding the adaptive compensator must cut both errors by far."""
    e_nf, f_nf = _metrics(run("headline").signals)
    e_pd, f_pd = _metrics(run("baseline-pd").signals)
    assert e_nf < 0.2 * e_pd
    assert f_nf < 0.2 * f_pd


# ----------------------------------------------------------------------------- adaptation law


def _rhs_at(exp, x, t):
    """dx and the logged row of nfexp.sim.loops.rhs_continuous at (t, x), x = [q, dq, z]."""
    from nfexp.prepare import pack
    from nfexp.layout import SIGNAL_TABLE, SG_N
    from nfexp.sim.loops import rhs_continuous, workspace

    pk = pack(exp)
    c, p, d = pk.controller, pk.plant, pk.disturbances
    ws = workspace(c.n_rules, c.n_sub, x.size)
    dx = np.zeros_like(x)
    log = np.zeros((1, SG_N + 2 * c.n_sub))
    assert not d.streams                      # (no noise in these cases)
    rhs_continuous(t, x, c.P, c.NF, p.P, p.SEG, d.DIST, np.zeros((0, 1)), d.noise_dt, 0.0, *ws[:4], dx, log, 0)
    return dx, dict(zip(SIGNAL_TABLE.names, log[0]))


def _own_closed_loop(exp, x, t):
    """The continuous closed loop in numpy, from the resolved config alone (tests/_ctrl.py, tests/_arm.py).

    The controller is affine in the force it measures: u(lam) = u(0) + K_F J_c^T lam, so the KKT
    system with Baumgarte stabilisation is [[M, -(J^T + K_F J_c^T)], [J, 0]] [q''; lam] =
    [u(0) - C q' - F - G; -J' q' - 2 alpha J q' - beta^2 h].  Returns (dx, lam, E).
    """
    import yaml

    import _ctrl
    from nfexp.config import dump_yaml

    cfg = yaml.safe_load(dump_yaml(exp))
    p = _arm.phys_of(exp)
    q, dq = x[:2], x[2:4]
    NR = (x.size - 4) // 5
    W, C, R = x[4:4 + NR], np.stack([x[4 + NR:4 + 2 * NR], x[4 + 2 * NR:4 + 3 * NR]], 1), \
        np.stack([x[4 + 3 * NR:4 + 4 * NR], x[4 + 4 * NR:]], 1)
    o0 = _ctrl.outputs(cfg, t, q, dq, 0.0, W, C, R)
    KF = cfg["controller"]["gains"]["K_F"]
    M, Cdq, F, G = (v[0] for v in _arm.dynamics(p, *(np.array([v]) for v in (*q, *dq))))
    h, J = _arm.constraint(p, np.array([q[0]]), np.array([q[1]]))
    J = J[0]
    pt = np.array(_arm.tip(p, *q))
    Jt = np.array([[-p["l1"] * math.sin(q[0]), -p["l2"] * math.sin(q[1])],
                   [p["l1"] * math.cos(q[0]), p["l2"] * math.cos(q[1])]])
    vt = Jt @ dq
    at = -np.array([p["l1"] * math.cos(q[0]) * dq[0] ** 2 + p["l2"] * math.cos(q[1]) * dq[1] ** 2,
                    p["l1"] * math.sin(q[0]) * dq[0] ** 2 + p["l2"] * math.sin(q[1]) * dq[1] ** 2])
    Jdq = 2 * vt @ vt + 2 * pt @ at             # d/dt(J) q' for h = |p|^2 - R^2
    al, be = exp.simulation.baumgarte.alpha, exp.simulation.baumgarte.beta
    K = np.zeros((3, 3))
    K[:2, :2] = M
    K[:2, 2] = -(J + KF * o0["J"])
    K[2, :2] = J
    rhs = np.concatenate([o0["u"] - Cdq - F - G, [-Jdq - 2 * al * (J @ dq) - be ** 2 * h[0]]])
    ddq1, ddq2, lam = np.linalg.solve(K, rhs)
    o = _ctrl.outputs(cfg, t, q, dq, lam, W, C, R)
    dW, dC, dR = _ctrl.derivative(cfg, o, W, C, R)
    dx = np.concatenate([[dq[0], dq[1], ddq1, ddq2], dW, dC[:, 0], dC[:, 1], dR[:, 0], dR[:, 1]])
    return dx, lam, o["E"]


def _test_state(exp, t, seed=3):
    """A state on the circle, off the reference, with a rule base moved away from its grid."""
    from conftest import theta_ref_of
    from nfexp.prepare import pack

    pk = pack(exp)
    NR = pk.controller.n_rules
    rng = np.random.default_rng(seed)
    x = np.concatenate([pk.plant.xp0, pk.controller.z0])
    th_d, dth_d, _ = theta_ref_of(pk.controller.P)(t)
    l1, l2, R = exp.plant.l1, exp.plant.l2, exp.constraint.radius
    delta = math.acos((R * R - l1 * l1 - l2 * l2) / (2 * l1 * l2))
    if exp.constraint.elbow == "up":
        delta = -delta
    x[0] = th_d + 0.004
    x[1] = x[0] - delta
    x[2] = x[3] = dth_d - 0.01
    x[4:4 + NR] = rng.normal(scale=0.5, size=NR)
    C = x[4 + NR:4 + 3 * NR]
    x[4 + NR:4 + 3 * NR] = C + rng.normal(scale=0.02, size=C.shape)
    Rw = x[4 + 3 * NR:]
    x[4 + 3 * NR:] = Rw * (1 + 0.1 * rng.normal(size=Rw.shape))
    return x


@pytest.mark.parametrize("geometry", [(), ("constraint.radius=0.6", "constraint.elbow=up")],
                         ids=["R050_down", "R060_up"])
@pytest.mark.parametrize("force_gain", [0.0, 30.0])
def test_adaptation_rates_match_eqs_4_8_4_9(force_gain, geometry):
    t = 2.3
    exp = experiment("headline", [f"controller.adaptation.force_gain={force_gain}", *geometry])
    x = _test_state(exp, t)
    dx, row = _rhs_at(exp, x, t)
    mine, lam, E = _own_closed_loop(exp, x, t)
    assert row["lam"] == pytest.approx(lam, rel=1e-10)
    np.testing.assert_allclose(dx[:4], mine[:4], rtol=1e-9, atol=1e-11)
    scale = np.abs(mine[4:]).max()
    assert scale > 1e-3
    np.testing.assert_allclose(dx[4:], mine[4:], rtol=1e-9, atol=1e-12 * scale)
    np.testing.assert_allclose([row["E1"], row["E2"]], E, rtol=1e-9, atol=1e-14)
    if force_gain == 0.0:
        assert row["E1"] == row["E2"] == row["s"]           # the paper's law: E = L s


def test_force_gain_changes_rates_by_the_E_term_only():
    """gamma enters only through E = L s - gamma (1 + K_F) J^T lam_err / k_D: nothing else moves."""
    t = 2.3
    ex0 = experiment("headline", ["controller.adaptation.force_gain=0.0"])
    ex1 = experiment("headline", ["controller.adaptation.force_gain=30.0"])
    x = _test_state(ex0, t)
    dx0, row0 = _rhs_at(ex0, x, t)
    dx1, row1 = _rhs_at(ex1, x, t)
    assert dx0[:4] == pytest.approx(dx1[:4], rel=1e-14, abs=1e-14)   # the plant/control do not see gamma
    assert row0["u1"] == row1["u1"] and row0["lam"] == row1["lam"]
    s, lam_err = row0["s"], row0["lam_d"] - row0["lam"]
    assert abs(lam_err) > 1e-3                                # the force term is really exercised
    _, J = _arm.constraint(_arm.phys_of(ex0), np.array([x[0]]), np.array([x[1]]))
    dE = -30.0 * (1 + ex0.controller.gains.K_F) * J[0] * lam_err / np.mean(ex0.controller.gains.K_D)
    np.testing.assert_allclose([row1["E1"] - s, row1["E2"] - s], dE, rtol=1e-9)
    # the rates are linear in E apart from the leakage, which uses ||L s|| in both
    diff = dx1[4:] - dx0[4:]
    assert np.abs(diff).max() > 1e-3 * np.abs(dx0[4:]).max()
    # recompute gamma = 30 from gamma = 0 by scaling the E-proportional part rule by rule
    NR = (x.size - 4) // 5
    out = np.concatenate([[sub.output - 1] * (sub.inputs[0].n * sub.inputs[1].n)
                          for sub in ex0.controller.compensator.subsystems])
    ad = ex0.controller.adaptation
    ke = ad.k * math.sqrt(2) * abs(s)
    W = x[4:4 + NR]
    Cc, Rr = x[4 + NR:4 + 3 * NR], x[4 + 3 * NR:]
    leak = np.concatenate([-ad.F_W * ke * W, -ad.F_c * ke * Cc, -ad.F_r * ke * Rr])
    per_E = (dx0[4:] - leak) / s                                 # the rate per unit of E at E = L s
    E1 = np.array([row1["E1"], row1["E2"]])[out]
    scale_E = np.tile(E1, 5)                                      # blocks W, c1, c2, r1, r2
    np.testing.assert_allclose(dx1[4:], leak + per_E * scale_E, rtol=1e-8, atol=1e-12 * np.abs(dx1[4:]).max())


# ----------------------------------------------------------------------------- integrators


def test_rk4_agrees_with_solve_ivp():
    """Fixed-step RK4 (dt = 1e-3) against DOP853 at rtol 1e-10 over 2 s of the headline run.

    RK4's own error is estimated by Richardson extrapolation from the same run at dt/2:
    err(dt) ~ |x(dt) - x(dt/2)| * 16/15.  Measured: |e_rk4 - e_ivp| = 1.3e-6 rad with the
    estimate 1.3e-6 rad, and at dt/2 the distance drops ~20x.  So the two integrators agree to
    the accuracy RK4 claims, and the remaining gap is RK4's (4th order), not a model mismatch.
    """
    sets = ["simulation.t_end=2.0"]
    ra = run("headline", sets)
    rb = run("headline", sets + ["simulation.dt=0.0005", "output.every=2", "output.rulebase_every=20"])
    rc = run("headline", sets + ["simulation.integrator=solve_ivp"])
    a, b, c = ra.signals, rb.signals, rc.signals
    # the rule base (weights, centres, widths) too
    wa, wb, wc = (r.rulebase.to_numpy() for r in (ra, rb, rc))
    assert wa.shape == wb.shape == wc.shape
    np.testing.assert_allclose(wa[:, 0], wc[:, 0], atol=1e-12)
    assert np.abs(wa - wc).max() <= 2.0 * np.abs(wa - wb).max() * 16 / 15
    assert np.abs(wb - wc).max() <= np.abs(wa - wc).max() / 8
    assert np.ptp(wc[:, 1:], axis=0).max() > 0.1                  # it learnt something
    np.testing.assert_allclose(a["t"], c["t"], atol=1e-12)
    np.testing.assert_allclose(b["t"], c["t"], atol=1e-12)
    for col in ("e", "lam", "u1", "W_norm"):
        da = np.abs(a[col] - c[col]).max()
        db = np.abs(b[col] - c[col]).max()
        est = np.abs(a[col] - b[col]).max() * 16 / 15
        assert da <= 2.0 * est + 1e-12, col
        assert da >= 0.5 * est, col                         # ... and solve_ivp is the more accurate one
        # 4th order: ~16x per halving (measured 21x for e, 11x for lam, 18x for W_norm); u1 holds
        # the robust term, whose ||Ls|| = sqrt(2)|s| has a kink at s = 0, where RK4 loses order
        # locally (measured 6.4x): there at least 2nd order is asked for
        assert db <= da / (4 if col == "u1" else 8), col
    assert np.abs(a["e"] - c["e"]).max() < 1e-5             # vs |e| ~ 3 mrad
    assert np.abs(c["h"]).max() < 1e-9


#: a torque step on joint 1 and a payload switched inside a 0.128 s run, on the grid of every dt below
#: (0.048, 0.072 s) or inside a step of each (0.0503, 0.07031 s; the step ends at 0.0951 s, inside too)
_EVENTS = {"grid": (0.048, 0.096, 0.072), "inside": (0.0503, 0.0951, 0.07031)}


def _state_at_end(name, dt, ev, sets=()):
    t1, t2, tp = _EVENTS[ev]
    d = (f"disturbances=[{{type: torque_step, joint: 1, t_start: {t1}, t_end: {t2}, amplitude: 2.0}}, "
         f"{{type: payload, t: {tp}, mass: 0.5}}]")
    s = run(name, ["simulation.t_end=0.128", f"simulation.dt={dt}", d, *sets]).signals
    return s[["q1", "q2", "dq1", "dq2"]].iloc[-1].to_numpy()


@pytest.mark.parametrize("ev", sorted(_EVENTS))
def test_rk4_keeps_fourth_order_across_events(ev):
    """Inputs that jump inside the run (a torque step on and off, a payload) keep RK4's 4th order: a
    step is integrated piecewise between the events inside it, each piece's end stage on the event's
    left side.  Continuous mode (PD + force control: a closed loop smooth between the events) against
    DOP853 at rtol 1e-12, stopped at the events; the sampled controller (T = 8 ms for every dt: only
    the plant's RK4 converges) against RK4 at dt / 8.  Measured, grid / inside: continuous ratios
    19.7, 17.5 / 19.5, 17.5 per halving from 4 ms; sampled 16.4, 16.3, 16.5 / 52, 9.3, 15 from 8 ms
    (an event's place in its step changes with dt), errors (the largest of q [rad], q' [rad/s] at the
    end) 1e-9 .. 2e-14; before the fix they fell 2x per halving at best (2e-4 .. 5e-5 continuous,
    1e-3 .. 5e-3 sampled)."""
    ref = _state_at_end("baseline-pd", 1e-3, ev, ["simulation.integrator=solve_ivp", "simulation.rtol=1e-12",
                                                   "simulation.atol=1e-14"])
    err = [np.abs(_state_at_end("baseline-pd", dt, ev) - ref).max() for dt in (4e-3, 2e-3, 1e-3)]
    for a, b in zip(err, err[1:]):
        assert 13.0 < a / b < 25.0, err
    sampled = ["simulation.controller=sampled", "simulation.controller_dt=0.008"]
    ref = _state_at_end("headline", 1e-3, ev, sampled)
    err = [np.abs(_state_at_end("headline", dt, ev, sampled) - ref).max() for dt in (8e-3, 4e-3, 2e-3)]
    assert err[0] < 1e-8 and err[0] / err[2] > 16.0 ** 2 / 2.0, err     # order > 3.5 over two halvings


def test_sampled_controller_converges_to_continuous():
    """Zero-order hold at period T lags the loop by ~T/2: the gap to the continuous loop is O(T).

    K_F = 0.5 keeps the sampled force loop's pole at z = -K_F away from the unit circle (NOTES.md:
    at K_F = 1 a period-2 ripple in lam is marginal).  Measured over 10 s: max|e_s - e_c| =
    3.5e-5 rad at T = 1 ms and 8.7e-6 rad at T = 0.25 ms (ratio 4.0); rms lam gap 1.2e-2 and
    2.7e-3 N/m (ratio 4.4).
    """
    base = ["controller.gains.K_F=0.5"]
    ref = run("headline", base + ["simulation.dt=0.00025", "output.every=4"]).signals
    gaps = {}
    for dt, every in ((1e-3, 1), (2.5e-4, 4)):
        s = run("headline", base + ["simulation.controller=sampled", f"simulation.dt={dt}",
                                    f"output.every={every}"]).signals
        np.testing.assert_allclose(s["t"], ref["t"], atol=1e-12)
        gaps[dt] = (np.abs(s["e"] - ref["e"]).max(), _rms(s["lam"] - ref["lam"]), _rms(s["u1"] - ref["u1"]))
    (e1, l1, u1), (e2, l2, u2) = gaps[1e-3], gaps[2.5e-4]
    assert e1 < 1e-3                                          # already close at 1 kHz
    assert 3.0 < e1 / e2 < 6.0                                # first order in T
    assert 3.0 < l1 / l2 < 6.0
    assert 3.0 < u1 / u2 < 6.0


_NOJIT = r"""
import sys
import numpy as np
import nfexp.jit
assert not nfexp.jit.ENABLED
from nfexp.prepare import resolve
from nfexp.config import load_experiment
from nfexp.sim import simulate
exp = resolve(load_experiment(sys.argv[1], sets=sys.argv[3:]))
r = simulate(exp)
np.savez(sys.argv[2], sig=r.signals.to_numpy(), rb=r.rulebase.to_numpy())
"""


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_plain_python_equals_compiled(tmp_path, mode):
    """NFEXP_JIT=0 runs the same functions uncompiled (measured: bit-identical here)."""
    from nfexp.prepare import resolve
    from nfexp.config import load_experiment
    from nfexp.sim import simulate

    sets = ["simulation.t_end=0.05", f"simulation.controller={mode}"]
    script = tmp_path / "nojit.py"
    script.write_text(_NOJIT)
    out = tmp_path / "nojit.npz"
    env = {**os.environ, "NFEXP_JIT": "0"}
    path = str(ROOT / "experiments" / "headline.yaml")
    subprocess.run([sys.executable, str(script), path, str(out), *sets], env=env, check=True,
                   cwd=tmp_path, timeout=120)
    plain = np.load(out)
    r = simulate(resolve(load_experiment(path, sets=sets)))
    sig, rb = r.signals.to_numpy(), r.rulebase.to_numpy()
    assert plain["sig"].shape == sig.shape == (51, sig.shape[1])
    np.testing.assert_allclose(plain["sig"], sig, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(plain["rb"], rb, rtol=1e-12, atol=1e-12)
    assert np.abs(sig[-1, 1:]).max() > 1.0 and np.ptp(rb[:, 1:], axis=0).max() > 1e-4   # it moved and learnt
