"""The controller and the plant as models: their functions against golden vectors and independent physics.

The golden vectors (tests/golden/controller_vectors.json, made by tests/golden/make_golden.py) hold
random controller inputs and rule bases for several configurations, with the outputs and the
rule base's derivative computed by the independent implementation tests/_ctrl.py.  The C FMU's
functions are checked against the same file.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import _arm
import _ctrl

GOLDEN = json.loads((Path(__file__).parent / "golden" / "controller_vectors.json").read_text())
CASES = [(key, i) for key, g in GOLDEN.items() for i in range(len(g["cases"]))]
RTOL = 1e-12


def _blocks(cfg: dict):
    from nfexp.prepare import pack
    from nfexp.config import load_experiment

    return pack(load_experiment(text=yaml.safe_dump(cfg))).controller


def _run_controller(ctl, c):
    """nfexp.models.controller on one golden case: (outputs y, derivative dz, workspace)."""
    from nfexp.layout import CO_N
    from nfexp.sim.loops import workspace
    from nfexp.models.controller import controller_derivative, controller_outputs

    W, C, R = np.array(c["W"]), np.array(c["C"]), np.array(c["R"])
    z = np.concatenate([W, C[:, 0], C[:, 1], R[:, 0], R[:, 1]])
    _, Rw, y, _, _, _ = workspace(len(W), ctl.n_sub, 4 + z.size)
    y[:] = np.nan
    controller_outputs(c["t"], *c["q"], *c["dq"], c["lam_meas"], z, ctl.P, ctl.NF, Rw, y)
    dz = np.full(z.size, np.nan)
    controller_derivative(z, ctl.P, ctl.NF, Rw, y, dz)
    assert np.all(np.isfinite(y[:CO_N + ctl.n_sub])) and np.all(np.isfinite(dz))
    return y, dz


def _close(a, b, scale=None):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(np.abs(b).max(initial=0.0), 1e-300) if scale is None else scale
    np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL * scale)


@pytest.mark.parametrize("key,i", CASES, ids=[f"{k}-{i}" for k, i in CASES])
def test_controller_outputs_and_derivative_match_golden(key, i):
    from nfexp.layout import CO, CO_N

    g = GOLDEN[key]
    c, ex = g["cases"][i], g["cases"][i]["expect"]
    ctl = _blocks(g["config"])
    y, dz = _run_controller(ctl, c)
    _close([y[CO.u1], y[CO.u2]], ex["u"])
    _close([y[CO.uc1], y[CO.uc2]], ex["uc"], scale=np.abs(ex["u"]).max())
    _close([y[CO.upd1], y[CO.upd2]], ex["upd"])
    _close([y[CO.uf1], y[CO.uf2]], ex["uf"])
    _close([y[CO.ur1], y[CO.ur2]], ex["ur"], scale=max(np.abs(ex["ur"]).max(), 1e-12))
    _close([y[CO.E1], y[CO.E2]], ex["E"])
    _close([y[CO.J1], y[CO.J2]], ex["J"])
    _close(y[CO_N:CO_N + ctl.n_sub], ex["ghat"], scale=np.abs(ex["u"]).max())
    for name in ("W_norm", "lam_d", "lam_tilde", "phi_d"):
        _close(y[getattr(CO, name)], ex[name], scale=max(1.0, abs(ex[name])))
    for name, v in ex["sig"].items():
        _close(y[getattr(CO, name)], v, scale=max(1.0, abs(v)))
    NR = len(c["W"])
    dC, dR = np.array(ex["dC"]), np.array(ex["dR"])
    expect_dz = np.concatenate([ex["dW"], dC[:, 0], dC[:, 1], dR[:, 0], dR[:, 1]])
    _close(dz, expect_dz, scale=max(np.abs(expect_dz).max(), 1e-12))
    assert np.abs(ex["u"]).max() > 1e-3 and len(dz) == 5 * NR


@pytest.mark.parametrize("key,i", CASES, ids=[f"{k}-{i}" for k, i in CASES])
def test_golden_vectors_are_the_independent_implementation(key, i):
    """The stored expectations are what tests/_ctrl.py computes now (the file is not stale)."""
    g = GOLDEN[key]
    c, ex = g["cases"][i], g["cases"][i]["expect"]
    W, C, R = np.array(c["W"]), np.array(c["C"]), np.array(c["R"])
    o = _ctrl.outputs(g["config"], c["t"], c["q"], c["dq"], c["lam_meas"], W, C, R)
    dW, dC, dR = _ctrl.derivative(g["config"], o, W, C, R)
    for k in ("u", "uc", "upd", "uf", "ur", "E", "ghat", "J"):
        np.testing.assert_allclose(o[k], ex[k], rtol=1e-13, atol=1e-13 * max(1.0, np.abs(ex["u"]).max()))
    np.testing.assert_allclose(dW, ex["dW"], rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(dC, ex["dC"], rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(dR, ex["dR"], rtol=1e-13, atol=1e-300)


def test_golden_vectors_cover_every_compensator_and_the_switches():
    comps = {g["config"]["controller"]["compensator"]["type"] for g in GOLDEN.values()}
    assert comps == {"none", "exact", "neuro_fuzzy", "regressor", "rbf"}
    sw = GOLDEN["mismatch-switches"]
    assert sw["config"]["controller"]["adaptation"]["centres"] is False
    assert np.abs(sw["cases"][0]["expect"]["dC"]).max() == 0.0 and np.abs(sw["cases"][0]["expect"]["dW"]).max() > 0
    assert sw["config"]["controller"]["model"]["l1"] != sw["config"]["plant"]["l1"]


# ----------------------------------------------------------------------------- the controller's structure


def test_outputs_are_affine_in_the_measured_force():
    """u(lam) = u(0) + K_F J^T lam (the feedthrough the continuous loop closes exactly)."""
    from nfexp.layout import CO
    from nfexp.models.controller import force_feedthrough

    g = GOLDEN["headline-R062-forcegain"]
    ctl = _blocks(g["config"])
    c = dict(g["cases"][0])
    y0, _ = _run_controller(ctl, {**c, "lam_meas": 0.0})
    y1, _ = _run_controller(ctl, {**c, "lam_meas": 7.5})
    D1, D2 = force_feedthrough(ctl.P, y1)
    KF = g["config"]["controller"]["gains"]["K_F"]
    np.testing.assert_allclose([D1, D2], KF * np.array([y1[CO.J1], y1[CO.J2]]), rtol=1e-15)
    np.testing.assert_allclose([y1[CO.u1] - y0[CO.u1], y1[CO.u2] - y0[CO.u2]], 7.5 * np.array([D1, D2]),
                               rtol=1e-11, atol=1e-11)


# ----------------------------------------------------------------------------- the plant


@pytest.mark.parametrize("radius,elbow", [(0.5, "down"), (0.62, "up"), (0.35, "down")])
def test_plant_solve_is_the_constrained_dynamics(radius, elbow):
    """plant_solve against the independent arm (tests/_arm.py): M q'' + C q' + F + G + tau_d = u + (J^T + D) lam,
    J q'' + J' q' = -2 alpha J q' - beta^2 h."""
    from conftest import experiment, packed
    from nfexp.layout import PP
    from nfexp.models.plant import plant_segment, plant_solve

    sets = [f"constraint.radius={radius}", f"constraint.elbow={elbow}"]
    exp = experiment("headline", sets)
    pl = packed("headline", sets).plant
    p = _arm.phys_of(exp)
    rng = np.random.default_rng(5)
    a = np.empty(7)
    al, be = exp.simulation.baumgarte.alpha, exp.simulation.baumgarte.beta
    for _ in range(5):
        q1 = rng.uniform(-2, 2)
        q = np.array([q1, q1 - pl.P[PP.delta] + rng.normal(scale=0.05)])   # slightly off the constraint
        dq = rng.normal(size=2)
        u, td, D = rng.normal(size=2) * 3, rng.normal(size=2) * 0.2, rng.normal(size=2) * 0.1
        plant_segment(0.0, pl.SEG, a)
        ddq1, ddq2, lam, h = plant_solve(a, pl.P, q[0], q[1], dq[0], dq[1], u[0], u[1], td[0], td[1], D[0], D[1])
        M, Cdq, F, G = (v[0] for v in _arm.dynamics(p, *(np.array([x]) for x in (*q, *dq))))
        hh, J = _arm.constraint(p, np.array([q[0]]), np.array([q[1]]))
        ddq = np.array([ddq1, ddq2])
        np.testing.assert_allclose(M @ ddq + Cdq + F + G + td, u + (J[0] + D) * lam, rtol=1e-11, atol=1e-11)
        # the constraint's second derivative by finite differences of J along the motion
        eps = 1e-6
        _, Jp = _arm.constraint(p, np.array([q[0] + eps * dq[0]]), np.array([q[1] + eps * dq[1]]))
        _, Jm = _arm.constraint(p, np.array([q[0] - eps * dq[0]]), np.array([q[1] - eps * dq[1]]))
        Jdot_dq = ((Jp[0] - Jm[0]) / (2 * eps)) @ dq
        assert J[0] @ ddq + Jdot_dq == pytest.approx(-2 * al * (J[0] @ dq) - be ** 2 * hh[0], abs=1e-6)
        assert h == pytest.approx(hh[0], abs=1e-15)


def test_plant_segments_follow_payload_and_parameter_change():
    """The plant's a1..a7 over time: a tip payload m adds m l1^2, m l1 l2, m l2^2, 0, 0, m g l1, m g l2."""
    from conftest import experiment, packed
    from nfexp.models.plant import plant_segment

    sets = ["disturbances=[{type: payload, t: 1.0, mass: 0.3}, {type: parameter_change, t: 2.0, scale: {a4: 3.0, a6: 0.5}}]"]
    exp = experiment("headline", sets)
    seg = packed("headline", sets).plant.SEG
    pl = exp.plant
    a0 = np.array(pl.lumped())
    pay = 0.3 * np.array([pl.l1 ** 2, pl.l1 * pl.l2, pl.l2 ** 2, 0, 0, pl.g * pl.l1, pl.g * pl.l2])
    a = np.empty(7)
    for t, expect in [(0.5, a0), (1.0, a0 + pay), (1.5, a0 + pay), (2.5, (a0 + pay) * [1, 1, 1, 3, 1, 0.5, 1])]:
        plant_segment(t, seg, a)
        np.testing.assert_allclose(a, expect, rtol=1e-15)


def test_nominal_model_defaults_to_the_plant_and_can_differ():
    from conftest import experiment, packed
    from nfexp.layout import PC, PP

    exp = experiment("headline")
    pk = packed("headline")
    np.testing.assert_array_equal(pk.controller.P[PC.a1:PC.a7 + 1], exp.plant.lumped())
    assert pk.controller.P[PC.l1] == pk.plant.P[PP.l1] == 0.4
    sets = ["controller.model.l1=0.42", "controller.model.m2=0.96", "controller.model.scale={a4: 2.0}"]
    exp = experiment("headline", sets)
    pk = packed("headline", sets)
    pl = exp.plant
    # the believed lumped parameters from the believed physical data (eq. 2.5)
    l1, m1, m2, lc1, lc2 = 0.42, pl.m1, 0.96, pl.lc1, pl.lc2
    a_nom = [m1 * lc1 ** 2 + pl.I1 + m2 * l1 ** 2, m2 * l1 * lc2, m2 * lc2 ** 2 + pl.I2, 2.0 * pl.b1, pl.b2,
             (m1 * lc1 + m2 * l1) * pl.g, m2 * lc2 * pl.g]
    np.testing.assert_allclose(pk.controller.P[PC.a1:PC.a7 + 1], a_nom, rtol=1e-15)
    np.testing.assert_array_equal(pk.plant.SEG[0, 1:], pl.lumped())          # the plant is not told
    assert pk.controller.P[PC.l1] == 0.42 and pk.plant.P[PP.l1] == 0.4
    hc = (0.25 - 0.42 ** 2 - 0.09) / (2 * 0.42 * 0.3)
    assert pk.controller.P[PC.delta] == pytest.approx(math.acos(hc), rel=1e-15)
