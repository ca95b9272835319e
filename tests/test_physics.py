"""Physical consistency of the logged signals, checked against an independent model (tests/_arm.py).

Every check reads only what a run folder holds (timeseries.parquet and config.resolved.yaml);
M, C q', F, G, h and J are rebuilt here from the physical data, never imported from nfexp.plant.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml

import _arm
from conftest import EXPERIMENTS, experiment

T_END = 3.0

# Tolerances.  The logged accelerations and multiplier are solved from the equations of motion
# at the logged state, so the residual is round-off only (~1e-15 on terms of a few N m); the
# Baumgarte-stabilised RK4 keeps h at round-off too (~1e-16 m^2).  The bounds leave a wide
# margin above round-off and are far below any modelling error (a missing 0.24 kg payload
# leaves a residual of ~0.7 N m, see test_payload_is_seen_by_the_check).
RES_TOL = 1e-8        # N m
H_TOL = 1e-9          # m^2
EXACT = 1e-12         # identities between logged columns (sums, products)


def _disturbed_yaml(tmp_path):
    cfg = yaml.safe_load((EXPERIMENTS / "headline.yaml").read_text())
    cfg["name"] = "physics-disturbed"
    cfg["disturbances"] = [
        {"type": "torque_step", "joint": 1, "t_start": 1.0, "amplitude": 0.5},
        {"type": "payload", "t": 1.5, "mass": 0.24},
    ]
    cfg["simulation"]["t_end"] = T_END
    cfg["constraint"]["radius"] = 0.58         # q1 - q2 != 90 deg: the payload's M12 term is seen too
    p = tmp_path / "disturbed.yaml"
    p.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return p


def _run_folder(path, sets, base):
    from nfexp.config import load_experiment
    from nfexp.runs import run_to_folder

    run = run_to_folder(load_experiment(path, sets=list(sets)), base)
    assert run.status == "ok", run.message
    df = pd.read_parquet(run.folder / "timeseries.parquet")
    cfg = yaml.safe_load((run.folder / "config.resolved.yaml").read_text())
    return df, cfg


def _expected_disturbances(cfg, t):
    """tau_d (n, 2) and the tip payload mass (n,) at times t, from the resolved config alone."""
    tau = np.zeros((len(t), 2))
    m_tip = np.zeros(len(t))
    for d in cfg.get("disturbances") or []:
        if d["type"] == "torque_step":
            t1 = d.get("t_end")
            on = (t >= d["t_start"]) & ((t < t1) if t1 is not None else True)
            tau[on, d["joint"] - 1] += d["amplitude"]
        elif d["type"] == "payload":
            m_tip[t >= d["t"]] += d["mass"]
        else:  # pragma: no cover - the tests below use only these two kinds
            raise AssertionError(f"unexpected disturbance {d['type']}")
    return tau, m_tip


def _residual(df, p, tau, m_tip):
    q1, q2, dq1, dq2 = (df[c].to_numpy() for c in ("q1", "q2", "dq1", "dq2"))
    M, Cdq, F, G = _arm.dynamics(p, q1, q2, dq1, dq2, m_tip)
    _, J = _arm.constraint(p, q1, q2)
    ddq = df[["ddq1", "ddq2"]].to_numpy()
    u = df[["u1", "u2"]].to_numpy()
    lam = df["lam"].to_numpy()
    return np.einsum("nij,nj->ni", M, ddq) + Cdq + F + G + tau - u - J * lam[:, None]


CASES = {
    "continuous": ("headline", [f"simulation.t_end={T_END}"]),
    "sampled": ("headline", [f"simulation.t_end={T_END}", "simulation.controller=sampled"]),
    "solve_ivp": ("headline", [f"simulation.t_end={T_END}", "simulation.integrator=solve_ivp"]),
    "disturbed": (None, []),
    # R = 0.5 makes q1 - q2 = 90 deg, where every cos(q1 - q2) term (M12, the J' q' curvature)
    # vanishes; another radius and the other branch exercise them
    "elbow_up_R062": ("headline", [f"simulation.t_end={T_END}", "constraint.radius=0.62",
                                   "constraint.elbow=up"]),
    "sampled_R035": ("headline", [f"simulation.t_end={T_END}", "constraint.radius=0.35",
                                  "simulation.controller=sampled"]),
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("physics")
    out = {}
    for key, (name, sets) in CASES.items():
        path = EXPERIMENTS / f"{name}.yaml" if name else _disturbed_yaml(base)
        out[key] = _run_folder(path, sets, base / "results")
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_equations_of_motion_row_by_row(runs, case):
    df, cfg = runs[case]
    p = _arm.phys_from_yaml(cfg)
    t = df["t"].to_numpy()
    assert len(df) == int(round(T_END / cfg["simulation"]["dt"])) + 1
    tau, m_tip = _expected_disturbances(cfg, t)
    np.testing.assert_array_equal(df[["tau_d1", "tau_d2"]].to_numpy(), tau)
    res = _residual(df, p, tau, m_tip)
    assert np.all(np.isfinite(res))
    assert np.abs(res).max() <= RES_TOL
    # the check is not vacuous: the terms balanced are of order N m
    assert np.abs(df[["u1", "u2"]].to_numpy()).max() > 1.0
    assert np.abs(df["lam"].to_numpy()).max() > 5.0


def test_payload_is_seen_by_the_check(runs):
    """Leaving the payload out of the independent model must break the balance after t = 1.5 s."""
    df, cfg = runs["disturbed"]
    p = _arm.phys_from_yaml(cfg)
    t = df["t"].to_numpy()
    tau, m_tip = _expected_disturbances(cfg, t)
    assert m_tip.max() == pytest.approx(0.24)
    res = _residual(df, p, tau, np.zeros_like(m_tip))
    before, after = t < 1.5, t >= 1.5
    assert np.abs(res[before]).max() <= RES_TOL
    assert np.abs(res[after]).max() > 1e-2          # tip mass 0.24 kg: terms ~0.24 * g * 0.3 N m
    # and the torque step, if ignored, leaves exactly its amplitude on joint 1
    res_no_tau = _residual(df, p, np.zeros_like(tau), m_tip)
    on = (t >= 1.0)
    np.testing.assert_allclose(res_no_tau[on, 0], -0.5, atol=RES_TOL)
    assert np.abs(res_no_tau[~on]).max() <= RES_TOL


@pytest.mark.parametrize("case", list(CASES))
def test_constraint_and_kinematics(runs, case):
    df, cfg = runs[case]
    p = _arm.phys_from_yaml(cfg)
    q1, q2 = df["q1"].to_numpy(), df["q2"].to_numpy()
    h, _ = _arm.constraint(p, q1, q2)
    assert np.abs(h).max() <= H_TOL
    np.testing.assert_allclose(df["h"].to_numpy(), h, rtol=0, atol=EXACT)
    x, y = _arm.tip(p, q1, q2)
    np.testing.assert_allclose(df["x"].to_numpy(), x, rtol=0, atol=EXACT)
    np.testing.assert_allclose(df["y"].to_numpy(), y, rtol=0, atol=EXACT)
    np.testing.assert_allclose(df["phi"].to_numpy(), np.arctan2(y, x), rtol=0, atol=EXACT)
    lam = df["lam"].to_numpy()
    np.testing.assert_allclose(df["F_tip"].to_numpy(), 2.0 * p["R"] * lam, rtol=1e-14, atol=0)
    # the velocity is tangent to the circle: J q' = 0 up to the stabilised drift
    _, J = _arm.constraint(p, q1, q2)
    hdot = np.sum(J * df[["dq1", "dq2"]].to_numpy(), -1)
    assert np.abs(hdot).max() <= 1e-8


@pytest.mark.parametrize("case", list(CASES))
def test_control_parts(runs, case):
    """u = uc + upd - uf - ur (nfexp/controller.py) and the parts follow eq. 3.1 and 3.5."""
    df, cfg = runs[case]
    for i in (1, 2):
        total = df[f"uc{i}"] + df[f"upd{i}"] - df[f"uf{i}"] - df[f"ur{i}"]
        np.testing.assert_allclose(df[f"u{i}"].to_numpy(), total.to_numpy(), rtol=0, atol=EXACT)
    p = _arm.phys_from_yaml(cfg)
    g = cfg["controller"]["gains"]
    KD, Lam, KF = g["K_D"], g["Lambda"], g["K_F"]
    e = df["theta_d"] - df["q1"]
    de = df["dtheta_d"] - df["dq1"]
    np.testing.assert_allclose(df["e"], e, atol=EXACT)
    np.testing.assert_allclose(df["s"], de + Lam * e, atol=EXACT)
    # (sampled mode holds upd from the last tick; with controller_dt = dt every row is a tick)
    np.testing.assert_allclose(df["upd1"], KD[0] * df["s"], atol=1e-10)
    np.testing.assert_allclose(df["upd2"], KD[1] * df["s"], atol=1e-10)
    _, J = _arm.constraint(p, df["q1"].to_numpy(), df["q2"].to_numpy())
    lam_d, lam_meas = df["lam_d"].to_numpy(), df["lam_meas"].to_numpy()
    lam_f = lam_d + KF * (lam_d - lam_meas)
    np.testing.assert_allclose(df["uf1"], J[:, 0] * lam_f, atol=1e-10)
    np.testing.assert_allclose(df["uf2"], J[:, 1] * lam_f, atol=1e-10)
    np.testing.assert_allclose(df["lam_err"], lam_d - df["lam"].to_numpy(), atol=EXACT)
    if "sampled" in case:
        # the controller sees the force of the previous hold, not the one it causes
        assert np.abs(df["lam_meas"] - df["lam"]).max() > 1e-6
    else:
        np.testing.assert_array_equal(df["lam_meas"], df["lam"])


# ----------------------------------------------------------------------------- energy

UNFORCED = ["plant.b1=0", "plant.b2=0", "controller.compensator.type=none",
            "controller.gains.K_D=[0,0]", "controller.gains.K_F=0", "controller.robust.K_z=0",
            "reference.force.profile=constant", "reference.force.value=0",
            "simulation.initial.dtheta=1.0", "simulation.t_end=5.0"]


def _energy_drift(dt, extra=()):
    from nfexp.sim import simulate

    exp = experiment("headline", UNFORCED + [f"simulation.dt={dt}"] + list(extra))
    r = simulate(exp)
    assert r.status == "ok", r.message
    df = r.signals
    p = _arm.phys_of(exp)
    q = [df[c].to_numpy() for c in ("q1", "q2", "dq1", "dq2")]
    E = _arm.energy(p, *q)
    T = _arm.energy({**p, "g": 0.0}, *q)           # kinetic part alone
    assert np.abs(df[["u1", "u2"]].to_numpy()).max() == 0.0        # really unforced
    return np.abs(E - E[0]).max(), T.max(), np.ptp(q[0])


@pytest.mark.parametrize("geometry", [(), ("constraint.radius=0.62", "constraint.elbow=up")],
                         ids=["R050_down", "R062_up"])
def test_energy_conserved_frictionless_unforced(geometry):
    """The constraint force does no work: kinetic + potential energy is constant.

    Measured here: max|E - E0| / max(T) = 4.2e-12 at dt = 1e-3 and 2.5e-13 at dt = 5e-4
    (ratio 16.5, RK4's 2^4).  The bound 1e-10 is 25x the measured drift, and the halving ratio
    is checked to lie around 16, so the drift is the integrator's, not a modelling error (a
    missing or wrong term would not shrink with dt).
    """
    d1, Tmax, swing = _energy_drift(1e-3, geometry)
    d2, _, _ = _energy_drift(5e-4, geometry)
    print(f"energy drift {geometry}: {d1 / Tmax:.3g} (dt = 1e-3), {d2 / Tmax:.3g} (dt = 5e-4), ratio {d1 / d2:.3g}")
    assert Tmax > 1.0 and swing > 1.0                 # the arm really swings (about 9.6 J of kinetic energy)
    assert d1 / Tmax <= 1e-10
    assert 11.0 <= d1 / d2 <= 23.0


def test_logged_g_k_are_eq_3_7_of_the_true_plant(runs):
    """g_k columns: the paper's g1..g6 (eq. 3.7) of the plant as it is, payload included.

    Rebuilt from the independent model on the constraint (q2 = q1 - delta, q' = L theta'):
    g1, g4 = (M L) dv;  g2, g5 = (C(q, L) L) theta' v  (C q' is quadratic: C(q, L theta') L v =
    theta' v C(q, L) L);  g3, g6 = F + G.
    """
    df, cfg = runs["disturbed"]
    p = _arm.phys_from_yaml(cfg)
    t = df["t"].to_numpy()
    _, m_tip = _expected_disturbances(cfg, t)
    hc = (p["R"] ** 2 - p["l1"] ** 2 - p["l2"] ** 2) / (2 * p["l1"] * p["l2"])
    th, dth, v, dv = (df[c].to_numpy() for c in ("theta", "dtheta", "v", "dv"))
    q2 = th - np.arccos(hc)
    one = np.ones_like(th)
    M, C1, _, G = _arm.dynamics(p, th, q2, one, one, m_tip)      # C1 = C(q, L) L
    ML = M.sum(-1)
    g = [ML[:, 0] * dv, C1[:, 0] * dth * v, p["b1"] * dth + G[:, 0],
         ML[:, 1] * dv, C1[:, 1] * dth * v, p["b2"] * dth + G[:, 1]]
    for k in range(6):
        scale = max(1e-3, np.abs(g[k]).max())
        np.testing.assert_allclose(df[f"g_{k + 1}"], g[k], rtol=0, atol=1e-12 * scale, err_msg=f"g_{k + 1}")
    # the payload really changed them: without it, g3 and g6 would be off by ~m g l ~ 0.7 N m
    after = t >= 1.5
    _, _, _, G0 = _arm.dynamics(p, th, q2, one, one, 0.0)
    assert np.abs(G - G0)[after].max() > 0.1
    assert np.abs(G - G0)[~after].max() == 0.0


def test_metrics_file_recomputed_from_parquet(tmp_path):
    """metrics.json holds what its docstring says, recomputed here from the table alone."""
    import json

    from nfexp.config import load_experiment
    from nfexp.runs import run_to_folder

    run = run_to_folder(load_experiment(EXPERIMENTS / "headline.yaml", sets=[f"simulation.t_end={T_END}"]),
                        tmp_path)
    df = pd.read_parquet(run.folder / "timeseries.parquet")
    cfg = yaml.safe_load((run.folder / "config.resolved.yaml").read_text())
    m = json.loads((run.folder / "metrics.json").read_text())
    rec = json.loads((run.folder / "run.json").read_text())
    assert rec["status"] == "ok"
    win, f0 = cfg["metrics"]["last_window"], cfg["metrics"]["force_from"]
    t, e = df["t"].to_numpy(), df["e"].to_numpy()
    last = t >= t[-1] - win - 1e-12
    f = t >= f0 - 1e-12
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    assert m["e_rms"] == pytest.approx(rms(e), rel=1e-12)
    assert m["e_max"] == pytest.approx(np.abs(e).max(), rel=1e-12)
    assert m["e_rms_last"] == pytest.approx(rms(e[last]), rel=1e-12)
    lam_err = (df["lam_d"] - df["lam"]).to_numpy()[f]
    assert m["force_err_rms_pct"] == pytest.approx(100 * rms(lam_err) / rms(df["lam_d"].to_numpy()[f]), rel=1e-9)
    assert m["h_max"] == pytest.approx(np.abs(df["h"]).max(), rel=1e-12, abs=1e-300)
    assert m["sim_s"] == pytest.approx(T_END)
    assert m["samples"] == len(df) == int(round(T_END / cfg["simulation"]["dt"])) + 1
