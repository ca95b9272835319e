"""Inverse kinematics, reference trajectories, Gaussian rule bases and the offline fit."""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import experiment, packed, rule_base, theta_ref_of


def _packed(name="headline", sets=()):
    return packed(name, list(sets))


def _geometry(exp):
    l1, l2, R = exp.plant.l1, exp.plant.l2, exp.constraint.radius
    hc = (R * R - l1 * l1 - l2 * l2) / (2 * l1 * l2)           # cos(q1 - q2) on the circle (eq. 2.3)
    return l1, l2, R, hc


def _fk(l1, l2, q1, q2):
    return l1 * np.cos(q1) + l2 * np.cos(q2), l1 * np.sin(q1) + l2 * np.sin(q2)


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


# ----------------------------------------------------------------------------- inverse kinematics


@pytest.mark.parametrize("elbow", ["down", "up"])
@pytest.mark.parametrize("radius", [0.2, 0.5, 0.65])
@pytest.mark.parametrize("start_deg", [-75.0, 0.0, 30.0, 100.0, 170.0])
def test_initial_state_on_circle_at_phi_d(elbow, radius, start_deg):
    sets = [f"constraint.elbow={elbow}", f"constraint.radius={radius}", f"reference.path.start_deg={start_deg}"]
    exp = experiment("headline", sets)
    x0 = packed("headline", sets).plant.xp0
    l1, l2, R, hc = _geometry(exp)
    q1, q2, dq1, dq2 = x0[:4]
    x, y = _fk(l1, l2, q1, q2)
    assert math.hypot(x, y) == pytest.approx(R, abs=1e-13)
    assert _wrap(math.atan2(y, x) - math.radians(start_deg)) == pytest.approx(0.0, abs=1e-13)
    # the branch (config doc): down gives q1 - q2 = +acos(hc) (eq. 2.7), up the other sign
    sign = 1.0 if elbow == "down" else -1.0
    assert _wrap(q1 - q2) == pytest.approx(sign * math.acos(hc), abs=1e-13)
    assert dq1 == dq2 == 0.0


def test_initial_offset_and_velocity_stay_on_circle():
    """initial.theta_error moves the tip along the circle; initial.dtheta is a tangent velocity."""
    sets = ["simulation.initial.theta_error=0.1", "simulation.initial.dtheta=0.7", "constraint.radius=0.6"]
    exp = experiment("headline", sets)
    q1, q2, dq1, dq2 = packed("headline", sets).plant.xp0
    l1, l2, R, _ = _geometry(exp)
    x, y = _fk(l1, l2, q1, q2)
    assert math.hypot(x, y) == pytest.approx(R, abs=1e-13)
    assert _wrap(math.atan2(y, x) - (exp.reference.path.phi0 + 0.1)) == pytest.approx(0.0, abs=1e-13)
    assert dq1 == dq2 == 0.7            # q1 - q2 constant: the arm turns as a rigid body (L = [1, 1])


def test_logged_initial_row_matches_reference():
    from nfexp.sim import simulate

    exp = experiment("headline", ["simulation.t_end=0.01", "constraint.radius=0.35", "constraint.elbow=up"])
    df = simulate(exp).signals
    l1, l2, R, _ = _geometry(exp)
    x, y = _fk(l1, l2, df["q1"].to_numpy(), df["q2"].to_numpy())
    np.testing.assert_allclose(np.hypot(x, y), R, atol=1e-12)
    assert math.atan2(y[0], x[0]) == pytest.approx(exp.reference.path.phi0, abs=1e-13)
    assert df["phi_d"].iloc[0] == pytest.approx(exp.reference.path.phi0, abs=1e-14)
    # with theta = q1 the tip angle error is the joint error: phi - phi_d = -(theta_d - theta)
    np.testing.assert_allclose(np.arctan2(y, x) - df["phi_d"].to_numpy(), -df["e"].to_numpy(), atol=1e-13)
    assert np.abs(df["e"]).max() > 1e-5          # the arm does move off the reference here
    # theta_d - phi_d is the constant offset of the inverse kinematics (theta = q1)
    delta = -math.acos(_geometry(exp)[3])
    off = math.atan2(l2 * math.sin(delta), l1 + l2 * math.cos(delta))
    np.testing.assert_allclose(df["theta_d"] - df["phi_d"], off, atol=1e-14)


# ----------------------------------------------------------------------------- reference trajectories

PROFILES = {
    "quintic": ["reference.path.profile=quintic"],
    "trapezoidal": ["reference.path.profile=trapezoidal", "reference.path.accel_fraction=0.3"],
    "cycloidal": ["reference.path.profile=cycloidal"],
    "periodic": ["reference.path.profile=quintic", "reference.path.motion=periodic", "reference.path.dwell=0.5"],
    "periodic_trap": ["reference.path.profile=trapezoidal", "reference.path.motion=periodic",
                      "reference.path.dwell=0.0"],
}
COMMON = ["reference.path.start_deg=20", "reference.path.end_deg=110", "reference.path.duration=2.0",
          "reference.path.t_start=0.5", "simulation.t_end=8.0"]


def _switch_times(name, pa):
    """Where the profile (or one of its derivatives we check) is not smooth."""
    t0, T = pa.t_start, pa.duration
    fa = pa.accel_fraction if pa.profile == "trapezoidal" else 0.0
    base = [0.0, fa, 1.0 - fa, 1.0] if fa else [0.0, 1.0]
    if pa.motion == "point_to_point":
        return [t0 + T * b for b in base]
    out, period = [], 2 * (T + pa.dwell)
    for k in range(6):
        for b in base:
            out += [t0 + k * period + T * b, t0 + k * period + T + pa.dwell + T * b]
    return out


@pytest.mark.parametrize("name", list(PROFILES))
def test_theta_ref_derivatives_match_finite_differences(name):
    exp = experiment("headline", COMMON + PROFILES[name])
    theta_ref = theta_ref_of(_packed("headline", COMMON + PROFILES[name]).controller.P)
    pa = exp.reference.path
    h = 1e-5
    ts = np.linspace(0.0, 7.9, 1581)
    sw = np.array(_switch_times(name, pa))
    ts = ts[np.min(np.abs(ts[:, None] - sw[None, :]), axis=1) > 20 * h]
    f = lambda t: np.array(theta_ref(float(t)))  # noqa: E731
    moving = 0
    for t in ts:
        th, dth, ddth = f(t)
        p, m = f(t + h), f(t - h)
        assert (p[0] - m[0]) / (2 * h) == pytest.approx(dth, abs=1e-7), t
        assert (p[1] - m[1]) / (2 * h) == pytest.approx(ddth, abs=1e-6), t
        assert (p[0] - 2 * th + m[0]) / h ** 2 == pytest.approx(ddth, abs=2e-4), t
        moving += abs(dth) > 1e-3
    assert moving > 100                        # the check covered the moves, not only the holds


@pytest.mark.parametrize("name", ["quintic", "trapezoidal", "cycloidal"])
def test_point_to_point_shape(name):
    """Start, end, midpoint and peak speed of each move, from the profile's formula."""
    exp = experiment("headline", COMMON + PROFILES[name])
    theta_ref = theta_ref_of(_packed("headline", COMMON + PROFILES[name]).controller.P)
    pa = exp.reference.path
    t0, T, span = pa.t_start, pa.duration, pa.phi1 - pa.phi0
    l1, l2, _, hc = _geometry(exp)
    d = math.acos(hc)
    off = math.atan2(l2 * math.sin(d), l1 + l2 * math.cos(d))     # theta = phi + off (elbow down)
    assert theta_ref(0.0) == pytest.approx((pa.phi0 + off, 0.0, 0.0), abs=1e-14)
    assert theta_ref(t0 + T + 1.0) == pytest.approx((pa.phi1 + off, 0.0, 0.0), abs=1e-14)
    th, dth, _ = theta_ref(t0 + T / 2)
    assert th == pytest.approx(pa.phi0 + off + span / 2, abs=1e-12)   # all three are symmetric
    peak = {"quintic": 15.0 / 8.0, "cycloidal": 2.0, "trapezoidal": 1.0 / (1.0 - pa.accel_fraction)}[name]
    assert dth == pytest.approx(peak * span / T, rel=1e-12)
    ts = np.linspace(0, 8, 4001)
    v = np.array([theta_ref(t)[1] for t in ts])
    assert v.max() == pytest.approx(peak * span / T, rel=1e-3) and v.min() >= -1e-15


def test_periodic_motion_is_periodic_and_mirrored():
    theta_ref = theta_ref_of(_packed("headline", COMMON + PROFILES["periodic"]).controller.P)
    exp = experiment("headline", COMMON + PROFILES["periodic"])
    pa = exp.reference.path
    t0, T, dw = pa.t_start, pa.duration, pa.dwell
    period = 2 * (T + dw)
    for tau in np.linspace(0.01, T - 0.01, 17):
        fwd = theta_ref(t0 + tau)
        again = theta_ref(t0 + 2 * period + tau)
        back = theta_ref(t0 + T + dw + (T - tau))       # the way back at the mirrored time
        assert again == pytest.approx(fwd, abs=1e-12)
        assert back[0] == pytest.approx(fwd[0], abs=1e-12)
        assert back[1] == pytest.approx(-fwd[1], abs=1e-12)
    th_hold = theta_ref(t0 + T + dw / 2)
    assert th_hold[1] == th_hold[2] == 0.0
    assert theta_ref(t0 + period - dw / 2)[0] == pytest.approx(theta_ref(0.0)[0], abs=1e-14)


@pytest.mark.parametrize("unit", ["lambda", "N"])
def test_force_ref_profiles(unit):
    from nfexp.models.reference import force_ref

    R = 0.5
    scale = 1.0 / (2 * R) if unit == "N" else 1.0          # F_tip = 2 R lam (NOTES.md)
    base = [f"reference.force.unit={unit}", "reference.force.value=12.0", "reference.force.t_start=0.5"]

    P = _packed("headline", base + ["reference.force.profile=constant"]).controller.P
    assert force_ref(0.0, P) == force_ref(3.0, P) == pytest.approx(12.0 * scale)

    P = _packed("headline", base + ["reference.force.profile=step"]).controller.P
    assert force_ref(0.49, P) == 0.0 and force_ref(0.5, P) == pytest.approx(12.0 * scale)

    P = _packed("headline", base + ["reference.force.profile=quintic_ramp", "reference.force.rise_time=2.0"]).controller.P
    ts = np.linspace(0, 4, 801)
    lam = np.array([force_ref(t, P) for t in ts])
    assert np.all(lam[ts <= 0.5] == 0.0)
    np.testing.assert_allclose(lam[ts >= 2.5], 12.0 * scale, rtol=1e-14)
    assert np.all(np.diff(lam) >= -1e-15)                     # monotone
    assert force_ref(1.5, P) == pytest.approx(6.0 * scale, rel=1e-12)     # symmetric: half at mid-rise
    tau = 0.3
    assert force_ref(0.5 + 2 * tau, P) == pytest.approx(12.0 * scale * (10 * tau**3 - 15 * tau**4 + 6 * tau**5))

    P = _packed("headline", base + ["reference.force.profile=sine", "reference.force.amplitude=3.0",
                                    "reference.force.frequency=2.0"]).controller.P
    for t in (0.5, 0.6, 1.37):
        assert force_ref(t, P) == pytest.approx(scale * (12.0 + 3.0 * math.sin(2 * math.pi * 2.0 * (t - 0.5))))


# ----------------------------------------------------------------------------- Gaussian rule base


def _random_rules(rng, n=9):
    c = rng.uniform(-1, 1, size=(n, 2))
    r = rng.uniform(0.5, 3.0, size=(n, 2))
    return c, r


def _phi_ref(X, c, r):
    """eq. 4.5, written out: prod_i exp(-r_ji^2 (x_i - c_ji)^2)."""
    out = np.ones((len(X), len(c)))
    for i in range(2):
        out *= np.exp(-(r[:, i] ** 2) * (X[:, i:i + 1] - c[:, i]) ** 2)
    return out


def test_phi_and_grads_finite_differences():
    from nfexp.models.fuzzy import phi_and_grads

    rng = np.random.default_rng(1)
    c, r = _random_rules(rng)
    X = rng.uniform(-1.5, 1.5, size=(40, 2))
    phi, dc, dr = phi_and_grads(X, c, r)
    assert phi.shape == (40, 9) and dc.shape == dr.shape == (40, 9, 2)
    np.testing.assert_allclose(phi, _phi_ref(X, c, r), rtol=1e-14, atol=1e-300)
    h = 1e-6
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        # phi_j depends on rule j's own parameters only, so shifting every rule at once is safe
        fd_c = (_phi_ref(X, c + e, r) - _phi_ref(X, c - e, r)) / (2 * h)
        fd_r = (_phi_ref(X, c, r + e) - _phi_ref(X, c, r - e)) / (2 * h)
        np.testing.assert_allclose(dc[..., i], fd_c, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(dr[..., i], fd_r, rtol=1e-6, atol=1e-9)
    assert np.abs(dc).max() > 0.1 and np.abs(dr).max() > 0.1     # the points are not all in the tails


def test_kernel_matches_vectorised():
    """nfexp.models.fuzzy.premises (the per-step kernel) against the vectorised numpy form."""
    from nfexp.layout import RULE_WORK, RW
    from nfexp.models.fuzzy import phi_and_grads, premises

    rng = np.random.default_rng(2)
    NR = 18
    c, r = _random_rules(rng, NR)
    w = rng.normal(size=NR)
    z = np.concatenate([w, c[:, 0], c[:, 1], r[:, 0], r[:, 1]])
    X = rng.uniform(-1.5, 1.5, size=(NR, 2))            # every rule its own inputs
    Rw = np.full((len(RULE_WORK), NR), np.nan)
    Rw[RW.x1], Rw[RW.x2] = X[:, 0], X[:, 1]
    premises(z, Rw)
    for j in range(NR):
        pv, dcv, drv = phi_and_grads(X[j:j + 1], c[j:j + 1], r[j:j + 1])
        assert Rw[RW.phi, j] == pytest.approx(pv[0, 0], rel=1e-13, abs=1e-300)
        np.testing.assert_allclose([Rw[RW.dphi_dc1, j], Rw[RW.dphi_dc2, j]], dcv[0, 0], rtol=1e-13, atol=1e-300)
        np.testing.assert_allclose([Rw[RW.dphi_dr1, j], Rw[RW.dphi_dr2, j]], drv[0, 0], rtol=1e-13, atol=1e-300)
    assert np.all(np.isfinite(Rw[:5])) and np.abs(Rw[RW.phi]).max() > 0.1


# ----------------------------------------------------------------------------- offline fit (eq. 3.7)


def _g_nominal(exp, target, x1, x2):
    """g1..g6 of eq. 3.7 from the controller's nominal physical data, on the paper's default inputs."""
    pl = exp.controller.model
    m1, m2, l1, l2, lc1, lc2, I1, I2 = pl.m1, pl.m2, pl.l1, pl.l2, pl.lc1, pl.lc2, pl.I1, pl.I2
    g = pl.g
    a1 = m1 * lc1 ** 2 + I1 + m2 * l1 ** 2
    a2 = m2 * l1 * lc2
    a3 = m2 * lc2 ** 2 + I2
    a6 = (m1 * lc1 + m2 * l1) * g
    a7 = m2 * lc2 * g
    R = exp.constraint.radius
    hc = (R * R - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    sq = math.sqrt(1 - hc * hc)
    return {
        "g1": lambda th, dv: (a1 + a2 * hc) * dv,
        "g2": lambda dth, v: a2 * sq * dth * v,
        "g3": lambda th, dth: pl.b1 * dth + a6 * np.cos(th),
        "g4": lambda th, dv: (a2 * hc + a3) * dv,
        "g5": lambda dth, v: -a2 * sq * dth * v,
        "g6": lambda th, dth: pl.b2 * dth + a7 * np.cos(th - math.acos(hc)),
    }[target](x1, x2)


def _my_mfs(inp):
    lo, hi = inp.range
    c = np.linspace(lo, hi, inp.n)
    r = np.full(inp.n, math.sqrt(-math.log(inp.overlap)) / ((hi - lo) / (inp.n - 1) / 2))
    return c, r


def _fit_case(sets):
    sets = ["constraint.radius=0.6"] + list(sets)                                 # hc != 0
    exp = experiment("paper-pretrained", sets)
    ctl = packed("paper-pretrained", sets).controller
    return (exp, *rule_base(ctl.z0, ctl.n_rules))


def test_fit_is_ridge_least_squares_to_eq_3_7():
    exp, W0, C0, R0 = _fit_case([])
    fo = exp.controller.compensator.fit
    first = 0
    for sub in exp.controller.compensator.subsystems:
        (c1, r1), (c2, r2) = _my_mfs(sub.inputs[0]), _my_mfs(sub.inputs[1])
        c = np.array([(a, b) for a in c1 for b in c2])          # input 2 fastest
        r = np.array([(a, b) for a in r1 for b in r2])
        n = len(c)
        np.testing.assert_allclose(C0[first:first + n], c, rtol=1e-12)
        np.testing.assert_allclose(R0[first:first + n], r, rtol=1e-12)
        axes = [np.linspace(cc.min() - fo.margin * np.ptp(cc), cc.max() + fo.margin * np.ptp(cc), fo.grid)
                for cc in (c1, c2)]
        X = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 2)
        y = _g_nominal(exp, sub.target, X[:, 0], X[:, 1])
        Phi = _phi_ref(X, c, r)
        A = Phi.T @ Phi
        w = np.linalg.solve(A + fo.ridge * np.mean(np.diag(A)) * np.eye(n), Phi.T @ y)
        np.testing.assert_allclose(W0[first:first + n], w, rtol=1e-8, atol=1e-10 * np.abs(w).max())
        # it is a fit: better than no compensation at all on the grid
        assert np.linalg.norm(Phi @ w - y) < 0.9 * np.linalg.norm(y)
        first += n
    assert first == len(W0)


def test_fit_interpolates_nominal_g_on_centre_grid():
    """grid 3, margin 0, no ridge: 9 points for 9 rules, so the fit must reproduce g_k there."""
    exp, W0, C0, R0 = _fit_case(["controller.compensator.fit.grid=3", "controller.compensator.fit.margin=0",
                                 "controller.compensator.fit.ridge=0"])
    first = 0
    for sub in exp.controller.compensator.subsystems:
        n = sub.inputs[0].n * sub.inputs[1].n
        c, r, w = C0[first:first + n], R0[first:first + n], W0[first:first + n]
        y = _g_nominal(exp, sub.target, c[:, 0], c[:, 1])         # the grid points are the centres
        fit = _phi_ref(c, c, r) @ w
        np.testing.assert_allclose(fit, y, rtol=0, atol=1e-10 * max(1.0, np.abs(y).max()))
        assert np.abs(y).max() > 1e-3           # a non-trivial target on every subsystem
        first += n


def test_logged_phi_is_on_the_branch_of_phi_d():
    """phi - phi_d = -(theta_d - theta) = -e, since theta = q1 = phi + constant offset."""
    from conftest import run

    df = run("computed-torque", ["reference.path.start_deg=150", "reference.path.end_deg=250",
                                 "reference.path.duration=4.0", "simulation.t_end=5.0"]).signals
    np.testing.assert_allclose(df["phi"] - df["phi_d"], -df["e"], atol=1e-9)
