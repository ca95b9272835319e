"""The regressor (Slotine-Li) and RBF compensators (issue 19): their mathematics against
independent references, what they do in a run, and their bad input.

The golden vectors of both laws (tests/golden/controller_vectors.json: the cases named regressor*
and rbf*) are checked in tests/test_models.py like every other compensator's.
"""
from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

import _arm
import _ctrl

ROOT = Path(__file__).resolve().parents[1]
EXP = ROOT / "experiments"


def _phys(rng):
    p = {"m1": rng.uniform(0.5, 2), "m2": rng.uniform(0.3, 1.5), "l1": rng.uniform(0.2, 0.6), "l2": rng.uniform(0.2, 0.5),
         "I1": rng.uniform(0, 0.05), "I2": rng.uniform(0, 0.05), "b1": rng.uniform(0, 1), "b2": rng.uniform(0, 1),
         "g": 9.81, "R": 0.5}
    p["lc1"], p["lc2"] = rng.uniform(0.1, 1) * p["l1"], rng.uniform(0.1, 1) * p["l2"]
    return p


def _lumped(p, m_tip=0.0):
    """a1..a7 of eq. 2.5 from the physical data (a tip mass adds m l l terms)."""
    l1, l2 = p["l1"], p["l2"]
    return np.array([p["m1"] * p["lc1"] ** 2 + p["I1"] + (p["m2"] + m_tip) * l1 ** 2, (p["m2"] * p["lc2"] + m_tip * l2) * l1,
                     p["m2"] * p["lc2"] ** 2 + p["I2"] + m_tip * l2 ** 2, p["b1"], p["b2"],
                     (p["m1"] * p["lc1"] + (p["m2"] + m_tip) * l1) * p["g"], (p["m2"] * p["lc2"] + m_tip * l2) * p["g"]])


@pytest.mark.parametrize("seed", range(5))
def test_regressor_times_a_is_the_arms_own_dynamics(seed):
    """Y(q, q', q', q'') a = M q'' + C q' + F + G of the independent arm model (tests/_arm.py),
    for random arms (with a tip payload) and random states, so the regressor cannot drift from the plant."""
    from nfexp.models.arm import regressor

    rng = np.random.default_rng(seed)
    p = _phys(rng)
    m_tip = rng.uniform(0, 0.5)
    a = _lumped(p, m_tip)
    for _ in range(20):
        q1, q2, dq1, dq2, ddq1, ddq2 = rng.uniform(-3, 3, 6)
        M, Cdq, Fv, G = _arm.dynamics(p, q1, q2, dq1, dq2, m_tip)
        want = M @ np.array([ddq1, ddq2]) + Cdq + Fv + G
        Y1, Y2 = regressor(q1, q2, dq1, dq2, dq1, dq2, ddq1, ddq2)
        got = np.array([np.dot(Y1, a), np.dot(Y2, a)])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_regressor_matches_the_independent_matrix_form_with_separate_reference_rates():
    """With q'_r != q' (the law's use) nfexp's Y equals tests/_ctrl.py's Y built from M, C, F, G."""
    from nfexp.models.arm import regressor

    rng = np.random.default_rng(7)
    for _ in range(50):
        q, dq, dqr, ddqr = (rng.uniform(-3, 3, 2) for _ in range(4))
        Y1, Y2 = regressor(q[0], q[1], dq[0], dq[1], dqr[0], dqr[1], ddqr[0], ddqr[1])
        np.testing.assert_allclose(np.array([Y1, Y2]), _ctrl.regressor_matrix(q, dq, dqr, ddqr), rtol=1e-13, atol=1e-13)


def _outputs(sets, t=3.0, dtheta_err=0.0):
    """Controller outputs of the regressor.yaml set-up on the constraint at time t."""
    from nfexp.prepare import pack, resolve
    from nfexp.config import load_experiment
    from nfexp.layout import CO
    from nfexp.models.controller import controller_outputs
    from nfexp.sim.loops import workspace

    ctl = pack(resolve(load_experiment(EXP / "regressor.yaml", sets=sets))).controller
    from nfexp.layout import PC
    q1 = 1.2
    q2 = q1 - ctl.P[PC.delta]
    _, Rw, y, _, _, _ = workspace(ctl.n_rules, ctl.n_sub, 4 + ctl.z0.size)
    controller_outputs(t, q1, q2, 0.3 + dtheta_err, 0.3 + dtheta_err, 4.0, ctl.z0.copy(), ctl.P, ctl.NF, Rw, y)
    return y, CO


def test_regressor_with_the_nominal_estimate_is_the_exact_compensator():
    """On the constraint, Y(q, q', Lv, Ldv) a = f of eq. 3.4 (the exact compensator's g1..g6 summed)."""
    # (the robust term scales with ||W||, which is ||a_hat|| here and 0 for the exact compensator)
    y_r, CO = _outputs(["controller.regressor.initial=nominal", "controller.robust.K_z=0"])
    y_e, _ = _outputs(["controller.compensator.type=exact", "controller.robust.K_z=0"])
    for name in ("uc1", "uc2", "u1", "u2"):
        assert abs(y_r[getattr(CO, name)] - y_e[getattr(CO, name)]) <= 1e-12 * max(1.0, abs(y_e[getattr(CO, name)])), name
    from nfexp.layout import CO_N
    np.testing.assert_allclose(y_r[CO_N:CO_N + 6], y_e[CO_N:CO_N + 6], rtol=1e-12, atol=1e-12)
    assert abs(y_e[CO.uc1]) > 0.1


def _metrics(name, sets=()):
    from nfexp.prepare import resolve
    from nfexp.config import load_experiment
    from nfexp.runs.metrics import compute_metrics
    from nfexp.sim import simulate

    exp = resolve(load_experiment(EXP / f"{name}.yaml", sets=list(sets)))
    r = simulate(exp)
    assert r.status == "ok", r.message
    return compute_metrics(r.signals, exp.metrics.last_window, exp.metrics.force_from), r


def test_regressor_exact_structure_and_estimate_tracks_as_computed_torque():
    """The model structure right and a_hat(0) = a: the law is computed torque (the tracking error
    stays at round-off, as tests/test_golden.py's computed-torque run), and a_hat does not move.
    At computed-torque.yaml's gains (the effort is compared with that run) and Gamma = 100 I: the
    shipped, tuned Gamma = 872 I integrates the round-off that E carries 9x faster (a_hat moves by
    2e-7 of |a|, the force error reaches 6e-5 %: integration error, not the law's)."""
    m, r = _metrics("regressor", ["controller.regressor.initial=nominal", "controller.gains.K_D=[20,20]",
                                  "controller.gains.Lambda=5", "controller.gains.K_F=1", "controller.regressor.Gamma=100"])
    ct, _ = _metrics("computed-torque")
    assert m["e_max"] <= 1e-8 and m["force_err_max_pct"] <= 1e-5
    assert abs(m["effort_rms"] - ct["effort_rms"]) <= 1e-6 * ct["effort_rms"]
    a = r.packed.controller.z0[:7]
    W = r.rulebase[[c for c in r.rulebase.columns if c.startswith("W_")][:7]].to_numpy()
    assert np.abs(W - a).max() <= 1e-6 * np.abs(a).max()


def test_shipped_regressor_and_rbf_reach_the_headline_targets():
    """From a_hat = 0 (regressor) and W = 0 (rbf): the headline's acceptance figures
    (tests/test_experiments.py) and far better than PD (the golden baseline-pd numbers)."""
    import json
    pd = json.loads((ROOT / "tests" / "golden" / "metrics.json").read_text())["baseline-pd"]
    for name in ("regressor", "rbf"):
        m, _ = _metrics(name)
        assert m["force_err_rms_pct"] <= 0.5, name
        assert m["e_rms_last"] <= 2e-3, name
        assert m["e_rms_last"] < 0.1 * pd["e_rms_last"], name


def test_projection_keeps_the_estimate_inside_its_bounds():
    """a6 bounded to [0, 1] N m (its true value is several N m): it rises to the bound and stays there
    (within one RK4 step's rate), and the run still keeps the force."""
    m, r = _metrics("regressor", ["controller.regressor.bounds={a6: [0.0, 1.0]}"])
    free, rf = _metrics("regressor")
    W6 = r.rulebase[[c for c in r.rulebase.columns if c.startswith("W_")][5]].to_numpy()
    W6_free = rf.rulebase[[c for c in rf.rulebase.columns if c.startswith("W_")][5]].to_numpy()
    assert W6_free.max() > 2.0                      # unbounded, the estimate goes past the bound
    # the projection acts on the rate, so a step that starts inside may end past the bound by at most
    # one step of the fastest rate seen (its samples are output.rulebase_every steps apart)
    t = r.rulebase["t"].to_numpy()
    step = np.max(np.abs(np.diff(W6)) / np.diff(t)) * r.packed.dt
    assert W6.max() <= 1.0 + step and W6[-1] >= 1.0 - step and step < 0.1
    assert W6.min() >= -step


def test_rbf_normalise_switch_is_the_normalised_basis():
    """normalise: true divides each subsystem's basis by its sum: ghat_k = W^T Phi / sum Phi,
    checked against the unnormalised network's Phi with the same weights."""
    from nfexp.prepare import pack, resolve
    from nfexp.config import load_experiment
    from nfexp.layout import CO_N, RW
    from nfexp.models.controller import controller_outputs
    from nfexp.sim.loops import workspace
    from nfexp.layout import NF as NFC

    out = {}
    for norm in (False, True):
        ctl = pack(resolve(load_experiment(EXP / "rbf.yaml", sets=[f"controller.compensator.normalise={str(norm).lower()}"]))).controller
        rng = np.random.default_rng(3)
        z = ctl.z0.copy()
        z[:ctl.n_rules] = rng.normal(size=ctl.n_rules)
        _, Rw, y, _, _, _ = workspace(ctl.n_rules, ctl.n_sub, 4 + z.size)
        controller_outputs(2.0, 1.0, 1.0 - 1.4, 0.2, 0.2, 3.0, z, ctl.P, ctl.NF, Rw, y)
        out[norm] = (y[CO_N:CO_N + ctl.n_sub].copy(), Rw[RW.phi].copy(), z, ctl.NF)
    (g0, phi0, z, NF), (g1, _, _, _) = out[False], out[True]
    for k in range(NF.shape[0]):
        sl = slice(NF[k, NFC.first], NF[k, NFC.first] + NF[k, NFC.n1] * NF[k, NFC.n2])
        assert math.isclose(g0[k], z[sl] @ phi0[sl], rel_tol=1e-12, abs_tol=1e-14)
        assert math.isclose(g1[k], z[sl] @ phi0[sl] / phi0[sl].sum(), rel_tol=1e-12, abs_tol=1e-14)


BAD = [
    (["controller.regressor.Gamma=[1,2,3,4,5,6,-1]"], "controller.regressor.Gamma", "positive definite"),
    (["controller.regressor.Gamma=[[1,2,0,0,0,0,0],[2,1,0,0,0,0,0],[0,0,1,0,0,0,0],[0,0,0,1,0,0,0],"
      "[0,0,0,0,1,0,0],[0,0,0,0,0,1,0],[0,0,0,0,0,0,1]]"], "controller.regressor.Gamma", "positive definite"),
    (["controller.regressor.Gamma=[[1,2,0,0,0,0,0],[0,1,0,0,0,0,0],[0,0,1,0,0,0,0],[0,0,0,1,0,0,0],"
      "[0,0,0,0,1,0,0],[0,0,0,0,0,1,0],[0,0,0,0,0,0,1]]"], "controller.regressor.Gamma", "symmetric"),
    (["controller.regressor.Gamma=[1,2,3]"], "controller.regressor.Gamma", "7"),
    (["controller.regressor.bounds={a2: [1.0, 0.5]}"], "controller.regressor.bounds.a2", "min 1 > max 0.5"),
    (["controller.regressor.bounds={a6: [1.0, 2.0]}"], "controller.regressor.initial", "outside"),
    (["controller.regressor.initial=[1,2,3]"], "controller.regressor.initial", "a1..a7"),
    (["controller.regressor.initial=nominal", "controller.regressor.bounds={a6: [0.0, 1.0]}"],
     "controller.regressor.initial", "the nominal a6"),
    (["controller.compensator.subsystems=[{target: g1, output: 1, inputs: [{signal: theta, n: 2}, {signal: dv, n: 2}]}]"],
     "controller.compensator.subsystems", "at least 7 rules"),
]


@pytest.mark.parametrize("sets,where,why", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_bad_regressor_input_is_a_located_error(sets, where, why, tmp_path):
    args = ["nfexp", "validate", str(EXP / "regressor.yaml")]
    for s in sets:
        args += ["--set", s]
    p = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert any(where in ln and why in ln for ln in lines), p.stderr
    assert not list(tmp_path.iterdir())


def test_too_large_rbf_grid_is_refused(tmp_path):
    """An RBF grid over the rule limit (MAX_RULES in all): exit 2, located, nothing written."""
    from nfexp.config.schema import MAX_RULES

    n_sub = MAX_RULES // 225 + 1
    sub = "{target: g1, output: 1, inputs: [{signal: theta, n: 15}, {signal: dv, n: 15}]}"
    p = subprocess.run(["nfexp", "validate", str(EXP / "rbf.yaml"), "--set",
                        "controller.compensator.subsystems=[" + ", ".join([sub] * n_sub) + "]"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "controller.compensator.subsystems" in p.stderr and f"more than {MAX_RULES} rules" in p.stderr, p.stderr
    assert not list(tmp_path.iterdir())


def test_the_three_tuning_studies_are_the_same_study():
    """Issue 19's fairness: tune-neuro-fuzzy, tune-regressor and tune-rbf search the same gains over the
    same ranges with the same objective, constraints, budget and seed, and differ only in the law's
    own rate (F_W or Gamma), so the shipped regressor.yaml and rbf.yaml (their best trials) were
    tuned as the headline's law would be."""
    from nfexp.studies.tune import load_tune

    rates = {"tune-neuro-fuzzy": "controller.adaptation.F_W", "tune-regressor": "controller.regressor.Gamma",
             "tune-rbf": "controller.adaptation.F_W"}
    specs = {}
    for name, rate in rates.items():
        tn = load_tune(EXP / "sweeps" / f"{name}.yaml")
        d = tn.spec.model_dump(mode="json")
        params = [p for p in d.pop("params") if p["path"] not in ([rate], rate)]
        assert len(params) == len(tn.spec.params) - 1, name          # the rate is searched, once
        for k in ("description", "name", "base"):
            d.pop(k, None)
        specs[name] = {**d, "params": params}
        assert tn.spec.start_from_base and tn.spec.trials == 40 and not tn.spec.set
    first = next(iter(specs.values()))
    assert all(s == first for s in specs.values())
