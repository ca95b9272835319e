"""Real contact (issue 18 §1): the compliant one-sided surface, friction, sub-steps, bad input.

The checks are independent of the kernels: the arm's dynamics come from tests/_arm.py (built from
the link kinematics), the contact laws are written out here from docs/model.md, and the energy
is the arm's kinetic and potential energy plus the spring's.
"""
from __future__ import annotations

import numpy as np
import pytest

import _arm
from conftest import experiment, packed, run

COMPLIANT = ["constraint.contact=compliant", "reference.force.profile=constant", "simulation.t_end=0.6",
             "reference.path.duration=0.6"]


def _normal_force(law, k, c, alpha, n, pen, dpen):
    """The laws of docs/model.md, written again: F_n >= 0, zero off the surface."""
    if law == "linear":
        f = k * pen + c * dpen
    else:
        f = k * np.abs(pen) ** n * (1.0 + 1.5 * alpha * dpen)
    return np.where(pen > 0.0, np.maximum(f, 0.0), 0.0)


def _tip_jacobian(p, q1, q2):
    """d(x, y)/dq (n, 2, 2) of the tip."""
    return np.stack([np.stack([-p["l1"] * np.sin(q1), -p["l2"] * np.sin(q2)], -1),
                     np.stack([p["l1"] * np.cos(q1), p["l2"] * np.cos(q2)], -1)], -2)


def _contact_forces(p, cc, fr, q1, q2, dq1, dq2):
    """(F_n, generalised normal + friction force (n, 2), penetration, sliding speed) from the state."""
    x, y = _arm.tip(p, q1, q2)
    r = np.hypot(x, y)
    Jp = _tip_jacobian(p, q1, q2)
    v = np.einsum("...ij,...j->...i", Jp, np.stack([dq1, dq2], -1))
    nrm = np.stack([x / r, y / r], -1)                 # outward normal
    tan = np.stack([-y / r, x / r], -1)                # tangent (counter-clockwise)
    pen = p["R"] - r
    dpen = -np.sum(nrm * v, -1)
    Fn = _normal_force(cc.law, cc.stiffness, cc.damping, cc.dissipation, cc.exponent, pen, dpen)
    vt = np.sum(tan * v, -1)
    Ft = np.where(Fn > 0, -(fr.mu * Fn * np.tanh(vt / fr.v_stick) + fr.viscous * vt), 0.0)
    f_tip = Fn[..., None] * nrm + Ft[..., None] * tan
    Q = np.einsum("...ji,...j->...i", Jp, f_tip)       # J_tip^T f
    return Fn, Q, pen, vt


@pytest.mark.parametrize("law_sets", [
    ["constraint.compliant.law=linear", "constraint.compliant.stiffness=1e5", "constraint.compliant.damping=80"],
    ["constraint.compliant.law=hunt_crossley", "constraint.compliant.stiffness=3e6", "constraint.compliant.exponent=1.5",
     "constraint.compliant.dissipation=5"],
])
@pytest.mark.parametrize("mode", [["simulation.controller=continuous"],
                                  ["simulation.controller=sampled", "simulation.dt=0.0002",
                                   "simulation.controller_dt=0.001"]])
def test_every_row_satisfies_the_equations_of_motion(law_sets, mode):
    """M q'' + C q' + F + G + tau_d = u + J_tip^T (F_n n + F_t t), with F_n and F_t recomputed from the
    logged state; the logged penetration is R - |tip| and lam = F_n / (2 R)."""
    sets = COMPLIANT + law_sets + mode + ["constraint.friction.mu=0.3", "constraint.friction.viscous=0.5",
                                          "constraint.friction.v_stick=0.02", "simulation.initial.dtheta=0.3"]
    from nfexp.sim import simulate

    exp = experiment("headline", sets)
    s = simulate(exp).signals          # (a run that bounces off and diverges keeps its rows: they count too)
    assert s["t"].iloc[-1] >= 0.1
    p = _arm.phys_of(exp)
    q1, q2, dq1, dq2 = (s[c].to_numpy() for c in ("q1", "q2", "dq1", "dq2"))
    Fn, Q, pen, vt = _contact_forces(p, exp.constraint.compliant, exp.constraint.friction, q1, q2, dq1, dq2)
    np.testing.assert_allclose(s["penetration"].to_numpy(), pen, atol=1e-12)
    np.testing.assert_allclose(s["lam"].to_numpy(), Fn / (2 * p["R"]), rtol=1e-9, atol=1e-9)
    assert (s["lam"] >= 0).all()
    np.testing.assert_array_equal(s["contact"].to_numpy(), (Fn > 0).astype(float))
    assert s["contact"].sum() >= 100 and np.abs(vt).max() > 0.01        # the test exercises contact and sliding
    M, Cdq, F, G = _arm.dynamics(p, q1, q2, dq1, dq2)
    ddq = np.stack([s["ddq1"], s["ddq2"]], -1)
    lhs = np.einsum("nij,nj->ni", M, ddq) + Cdq + F + G + np.stack([s["tau_d1"], s["tau_d2"]], -1)
    rhs = np.stack([s["u1"], s["u2"]], -1) + Q
    np.testing.assert_allclose(lhs, rhs, rtol=1e-9, atol=1e-9)


def test_rigid_friction_rows_satisfy_the_equations_of_motion():
    """Rigid contact with friction: the multiplier's normal force 2 r |lam| drives the Coulomb part."""
    sets = ["simulation.t_end=0.5", "reference.path.duration=0.5", "constraint.friction.mu=0.3",
            "constraint.friction.viscous=0.5", "simulation.initial.dtheta=0.3"]
    exp = experiment("headline", sets)
    s = run("headline", sets).signals
    p = _arm.phys_of(exp)
    fr = exp.constraint.friction
    q1, q2, dq1, dq2 = (s[c].to_numpy() for c in ("q1", "q2", "dq1", "dq2"))
    lam = s["lam"].to_numpy()
    x, y = _arm.tip(p, q1, q2)
    r = np.hypot(x, y)
    Jp = _tip_jacobian(p, q1, q2)
    tan = np.stack([-y / r, x / r], -1)
    vt = np.sum(tan * np.einsum("nij,nj->ni", Jp, np.stack([dq1, dq2], -1)), -1)
    Ft = -(fr.mu * 2 * r * np.abs(lam) * np.tanh(vt / fr.v_stick) + fr.viscous * vt)
    _, J = _arm.constraint(p, q1, q2)
    M, Cdq, F, G = _arm.dynamics(p, q1, q2, dq1, dq2)
    lhs = np.einsum("nij,nj->ni", M, np.stack([s["ddq1"], s["ddq2"]], -1)) + Cdq + F + G
    rhs = np.stack([s["u1"], s["u2"]], -1) + J * lam[:, None] + np.einsum("nji,nj->ni", Jp, Ft[:, None] * tan)
    assert np.abs(vt).max() > 0.01
    np.testing.assert_allclose(lhs, rhs, rtol=1e-9, atol=1e-9)


def _free_plant(sets, dt, t_end, xp0=None):
    """The plant alone (u = 0, tau_d = 0) by RK4 at dt: the states over time and the physical data."""
    from nfexp.models.plant import plant_rk4_step

    exp = experiment("headline", sets)
    pl = packed("headline", sets).plant
    xp = pl.xp0.copy() if xp0 is None else xp0.copy()
    a, work, td = np.empty(7), np.zeros((5, 4)), np.zeros((3, 2))
    X = [xp.copy()]
    for n in range(int(round(t_end / dt))):
        plant_rk4_step(n * dt, dt, xp, 0.0, 0.0, td, pl.P, pl.SEG, a, work)
        X.append(xp.copy())
    return np.array(X), exp


def _energy(exp, X, law="linear"):
    p = _arm.phys_of(exp)
    cc = exp.constraint.compliant
    E = _arm.energy(p, X[:, 0], X[:, 1], X[:, 2], X[:, 3])
    x, y = _arm.tip(p, X[:, 0], X[:, 1])
    pen = np.maximum(p["R"] - np.hypot(x, y), 0.0)
    if law == "linear":
        return E + 0.5 * cc.stiffness * pen ** 2
    return E + cc.stiffness * pen ** (cc.exponent + 1) / (cc.exponent + 1)


FREE = ["constraint.contact=compliant", "plant.b1=0", "plant.b2=0", "simulation.initial.constraint_offset=0.02",
        "simulation.initial.dtheta=0.5"]


@pytest.mark.parametrize("law", ["linear", "hunt_crossley"])
def test_elastic_contact_conserves_energy_to_the_integrators_order(law):
    """Frictionless, undamped: kinetic + gravity + spring energy is conserved, and the drift falls with
    the step.  RK4 is of order 4 on smooth forces; the clipped force has a kink where contact is made
    and broken (its derivative jumps at delta = 0), which costs it two orders at every crossing: the
    measured slope is about 2.4 (docs/model.md), at least 1.8 is asked."""
    sets = FREE + [f"constraint.compliant.law={law}", "constraint.compliant.stiffness=2e4" if law == "linear"
                   else "constraint.compliant.stiffness=2e6"]
    steps = (4e-4, 2e-4, 1e-4, 5e-5)
    drift = []
    for dt in steps:
        X, exp = _free_plant(sets, dt, 0.4)
        E = _energy(exp, X, law)
        drift.append(np.abs(E - E[0]).max() / abs(E[0]))
        x, y = _arm.tip(_arm.phys_of(exp), X[:, 0], X[:, 1])
        assert (np.hypot(x, y) < exp.constraint.radius).any() and (np.hypot(x, y) > exp.constraint.radius).any()
    slope = np.polyfit(np.log(steps), np.log(drift), 1)[0]
    assert drift[-1] < 2e-6
    assert slope > 1.8, (slope, drift)


def test_friction_dissipates():
    """With Coulomb and viscous friction the energy only falls while sliding in contact, and it falls
    more than without; without friction it is kept (the spring undamped)."""
    base = FREE + ["plant.g=0", "constraint.compliant.stiffness=2e4", "simulation.initial.constraint_offset=0.01"]
    X0, exp0 = _free_plant(base, 1e-4, 0.3)
    X1, exp1 = _free_plant(base + ["constraint.friction.mu=0.4", "constraint.friction.viscous=2"], 1e-4, 0.3)
    E0, E1 = _energy(exp0, X0), _energy(exp1, X1)
    assert np.abs(E0 - E0[0]).max() < 1e-4 * E0[0]             # the integrator's error (see above)
    assert np.diff(E1).max() < 1e-5 * E1[0]                     # never gains (to the integrator's error)
    assert E1[-1] < 0.95 * E0[-1]


def test_stiff_contact_converges_by_step_halving():
    """k = 1e7 N/m at dt = 1 ms: the sub-stepped RK4 error falls as the sub-steps double (the 4 -> 8 change
    is many times the 8 -> 16 one), and it agrees with the rigid run."""
    base = ["constraint.contact=compliant", "constraint.compliant.stiffness=1e7", "constraint.compliant.damping=1000",
            "reference.force.profile=constant", "simulation.t_end=1.0", "reference.path.duration=1.0"]
    lam = {n: run("headline", base + [f"constraint.compliant.substeps={n}"]).signals["lam"].to_numpy()
           for n in (4, 8, 16)}
    d1 = np.abs(lam[4] - lam[8]).max()
    d2 = np.abs(lam[8] - lam[16]).max()
    assert d2 < d1 / 4, (d1, d2)
    rigid = run("headline", ["reference.force.profile=constant", "simulation.t_end=1.0",
                             "reference.path.duration=1.0"]).signals
    s = lam[16]
    late = rigid["t"].to_numpy() >= 0.2
    assert np.abs(s[late] - rigid["lam"].to_numpy()[late]).max() < 0.01 * 10.0      # 1 % of lam_d


@pytest.mark.parametrize("setting,message", [
    ("constraint.compliant.stiffness=-1", "constraint.compliant.stiffness"),
    ("constraint.compliant.damping=-3", "constraint.compliant.damping"),
    ("constraint.compliant.dissipation=-0.1", "constraint.compliant.dissipation"),
    ("constraint.friction.mu=-0.2", "constraint.friction.mu"),
    ("constraint.friction.viscous=-1", "constraint.friction.viscous"),
    ("constraint.friction.v_stick=0", "constraint.friction.v_stick"),
    ("constraint.compliant.substeps=0", "constraint.compliant.substeps"),
    ("constraint.sensor_bandwidth=-5", "constraint.sensor_bandwidth"),
    # above the Nyquist frequency of a 1 kHz sampled controller; and the continuous loop has no sensor model
    ("simulation.controller=sampled\nconstraint.sensor_bandwidth=600", "Nyquist"),
    ("constraint.sensor_bandwidth=50", "needs simulation.controller: sampled"),
])
def test_bad_contact_input_is_located(setting, message, tmp_path):
    from typer.testing import CliRunner

    from nfexp.cli import app
    from conftest import EXPERIMENTS

    sets = [a for s_ in setting.split("\n") for a in ("--set", s_)]
    res = CliRunner().invoke(app, ["validate", str(EXPERIMENTS / "headline.yaml"), *sets])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in res.output


@pytest.mark.parametrize("kind,says", [("me", "me"), ("both", "both"), (None, "both")])
def test_the_plant_fmu_takes_a_force_sensor_in_model_exchange(kind, says, tmp_path):
    """Before, the force sensor had no model-exchange state and --kind me|both was refused (the default
    fell back to cs); now the model-exchange plant carries it as a state (tests/test_fmu_describe.py
    exports --kind me with a sensor and runs it): the export's checks pass, the default kind is both
    (--dry-run: nothing built)."""
    from typer.testing import CliRunner

    from nfexp.cli import app
    from conftest import EXPERIMENTS

    sets = ["--set", "simulation.controller=sampled", "--set", "constraint.sensor_bandwidth=50"]
    res = CliRunner().invoke(app, ["fmu", "export", "plant", str(EXPERIMENTS / "headline.yaml"), *sets,
                                   "-o", str(tmp_path / "p.fmu"), *(["--kind", kind] if kind else []), "--dry-run"])
    assert res.exit_code == 0 and "error" not in res.output, res.output
    assert f"(plant, FMI 2, {says})" in res.output, res.output
    assert not any(tmp_path.iterdir())


def test_force_sensor_is_a_first_order_low_pass():
    """constraint.sensor_bandwidth: the force measured at each tick is the true lam through
    y' = 2 pi f_b (lam - y) (exact for lam held over a plant step; scipy's lfilter here), started settled."""
    from scipy.signal import lfilter, lfiltic

    fb, dt = 40.0, 2e-4
    sets = COMPLIANT + ["constraint.compliant.stiffness=1e4", "constraint.compliant.damping=80",
                        "simulation.controller=sampled", f"simulation.dt={dt}", "simulation.controller_dt=0.001",
                        f"constraint.sensor_bandwidth={fb}", "simulation.t_end=0.3"]
    s = run("headline", sets).signals
    lam = s["lam"].to_numpy()
    a = np.exp(-2 * np.pi * fb * dt)
    y = lfilter([0.0, 1 - a], [1.0, -a], lam, zi=lfiltic([0.0, 1 - a], [1.0, -a], [lam[0]], [lam[0]]))[0]
    tick = np.arange(len(lam)) % 5 == 0
    np.testing.assert_allclose(s["lam_meas"].to_numpy()[tick], y[tick], rtol=1e-10, atol=1e-10)
    assert np.abs(y - lam).max() > 0.05 * 10          # it does lag the true force
    ideal = run("headline", sets[:-2] + ["simulation.t_end=0.3"]).signals
    np.testing.assert_allclose(ideal["lam_meas"].to_numpy()[tick], ideal["lam"].to_numpy()[tick], atol=1e-12)


def test_a_gap_starts_the_tip_off_the_surface_at_rest():
    """simulation.initial.gap: |tip| = R + gap at the reference's start angle, at rest, no force."""
    sets = COMPLIANT + ["simulation.initial.gap=0.005", "simulation.t_end=0.002"]
    exp = experiment("headline", sets)
    s = run("headline", sets).signals
    p = _arm.phys_of(exp)
    x, y = _arm.tip(p, s["q1"].to_numpy()[:1], s["q2"].to_numpy()[:1])
    assert np.hypot(x, y)[0] == pytest.approx(p["R"] + 0.005, abs=1e-12)
    assert np.arctan2(y, x)[0] == pytest.approx(np.deg2rad(exp.reference.path.start_deg), abs=1e-12)
    assert s["dq1"].iloc[0] == 0 and s["dq2"].iloc[0] == 0
    assert s["lam"].iloc[0] == 0 and s["contact"].iloc[0] == 0
    assert s["penetration"].iloc[0] == pytest.approx(-0.005, abs=1e-12)


@pytest.mark.parametrize("sets,message", [
    (["simulation.initial.gap=0.01"], "a rigid contact cannot start off the surface"),
    (["constraint.contact=compliant", "simulation.initial.gap=0.25"], "beyond reach"),
])
def test_a_gap_the_arm_cannot_start_from_is_located(sets, message):
    from typer.testing import CliRunner

    from nfexp.cli import app
    from conftest import EXPERIMENTS

    res = CliRunner().invoke(app, ["validate", str(EXPERIMENTS / "headline.yaml"),
                                   *[a for s_ in sets for a in ("--set", s_)]])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "simulation.initial.gap" in lines[0] and message in lines[0]


@pytest.mark.parametrize("mode", [["simulation.controller=continuous"],
                                  ["simulation.controller=sampled", "simulation.dt=0.0005", "simulation.controller_dt=0.001",
                                   "constraint.sensor_bandwidth=60"]])
def test_a_chunked_contact_run_equals_one_chunk(mode):
    """Sub-steps, the sensor state and the noise carry over the chunks of a compliant run."""
    from nfexp.sim.engine import Simulation

    sets = COMPLIANT + mode + ["simulation.t_end=0.3", "constraint.compliant.stiffness=1e6",
                               "constraint.compliant.damping=300", "constraint.compliant.substeps=3",
                               "constraint.friction.mu=0.2", "disturbances=[{type: force_noise, rms: 0.3}]"]
    exp = experiment("headline", sets)
    one = Simulation(exp)
    a = one.advance(10 ** 6)
    many = Simulation(exp)
    parts = [many.advance(n).signals for n in (1, 2, 3, 50, 7)]
    while not many.done:
        parts.append(many.advance(97).signals)
    assert one.status == many.status
    np.testing.assert_array_equal(a.signals, np.concatenate(parts))


# ----------------------------------------------------------------------------- approach and impact (§2)


def test_contact_approach_meets_the_issue_goals():
    """experiments/contact-approach.yaml (5 mm gap, 20 mm/s): contact within 1 s, impact peak <= 3 lam_d,
    |lam - lam_d| <= 5 % lam_d from 0.5 s after contact on, force error RMS <= 1 % over the rest, no loss;
    the tip approaches at the set speed (its distance from the base by the independent kinematics)."""
    exp = experiment("contact-approach")
    s = run("contact-approach").signals
    t, lam, lam_d, ph = (s[c].to_numpy() for c in ("t", "lam", "lam_d", "phase"))
    assert ph[0] == 0 and ph[-1] == 1 and not (ph == 2).any()
    tc = t[np.argmax(ph == 1)]
    assert tc < 1.0
    assert lam.max() <= 3 * 10.0
    rest = t >= tc + 0.5
    assert np.abs(lam[rest] - lam_d[rest]).max() <= 0.05 * 10.0
    assert 100 * np.sqrt(np.mean((lam_d[rest] - lam[rest]) ** 2)) / 10.0 <= 1.0
    p = _arm.phys_of(exp)
    x, y = _arm.tip(p, s["q1"].to_numpy(), s["q2"].to_numpy())
    r = np.hypot(x, y)
    touch = t[np.argmax(lam > 0)]
    w = (t > touch - 0.15) & (t < touch - 0.02)             # the approach, past its start-up transient
    speed = -np.polyfit(t[w], r[w], 1)[0]
    assert speed == pytest.approx(exp.controller.approach.speed, rel=0.1)


def test_the_transfer_is_bumpless():
    """At the instant contact is detected the control is continuous: the hybrid law plus the transfer's
    offset gives the approach law's u at the same time and state (kernels called directly)."""
    from nfexp.prepare import pack
    from nfexp.layout import CO, PC
    from nfexp.sim.loops import approach_detect, approach_start, closed_loop, workspace

    exp = experiment("contact-approach", ["controller.approach.debounce=0"])
    pk = pack(exp)
    Pc, Pp, NF = pk.controller.P.copy(), pk.plant.P, pk.controller.NF
    a, Rw, yc, yp, _, X = workspace(pk.controller.n_rules, pk.controller.n_sub, 4 + pk.controller.z0.shape[0])
    xp = pk.plant.xp0.copy()
    approach_start(xp, Pc)
    # a state pressed into the surface (so the measured force is above the threshold), moving
    xp[1] -= 0.03
    xp[2:] = [0.05, -0.1]
    z = pk.controller.z0.copy()
    dz = np.zeros_like(z)
    NOISE = np.zeros((0, 3))
    t = 0.3
    closed_loop(t, xp, z, Pc, NF, Pp, pk.plant.SEG, pk.disturbances.DIST, NOISE, pk.disturbances.noise_dt, 0.0,
                a, Rw, yc, dz)
    u_a = yc[CO.u1], yc[CO.u2]
    assert Pc[PC.ap_phase] == 0 and yc[CO.lam_d] - yc[CO.lam_tilde] > Pc[PC.contact_threshold]
    assert approach_detect(t, 1e-3, xp, Pc, yc)
    assert Pc[PC.ap_phase] == 1
    closed_loop(t, xp, z, Pc, NF, Pp, pk.plant.SEG, pk.disturbances.DIST, NOISE, pk.disturbances.noise_dt, 0.0,
                a, Rw, yc, dz)
    assert yc[CO.u1] == pytest.approx(u_a[0], abs=1e-12) and yc[CO.u2] == pytest.approx(u_a[1], abs=1e-12)
    # without the offset the hybrid law would jump (what the transfer removes)
    Pc[PC.ap_ell] = 0.0
    closed_loop(t, xp, z, Pc, NF, Pp, pk.plant.SEG, pk.disturbances.DIST, NOISE, pk.disturbances.noise_dt, 0.0,
                a, Rw, yc, dz)
    assert abs(yc[CO.u1] - u_a[0]) > 0.5


@pytest.mark.parametrize("sets,path,message", [
    (["controller.approach.speed=0"], "controller.approach.speed", "greater than 0"),
    (["simulation.integrator=solve_ivp"], "simulation.initial.gap", "needs simulation.integrator: rk4"),
])
def test_bad_approach_input_is_located(sets, path, message):
    from typer.testing import CliRunner

    from nfexp.cli import app
    from conftest import EXPERIMENTS

    res = CliRunner().invoke(app, ["validate", str(EXPERIMENTS / "contact-approach.yaml"),
                                   *[a for s_ in sets for a in ("--set", s_)]])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and path in lines[0] and message in lines[0], lines


@pytest.mark.parametrize("argv", [["fmu", "export", "controller"], ["fmu", "export", "plant"], ["cosim"]])
def test_the_fmus_take_an_approach(argv, tmp_path):
    """The controller FMU mirrors the approach phase (tests/test_cosim.py runs it): a gap is no longer
    refused by the export or by nfexp cosim (their checks, --dry-run: nothing built)."""
    from typer.testing import CliRunner

    from nfexp.cli import app
    from conftest import EXPERIMENTS

    extra = ["-o", str(tmp_path / "c.fmu")] if argv[0] == "fmu" else ["--out", str(tmp_path / "res")]
    res = CliRunner().invoke(app, [*argv, str(EXPERIMENTS / "contact-approach.yaml"), *extra, "--dry-run"])
    assert res.exit_code == 0 and "error" not in res.output, res.output


@pytest.mark.parametrize("unit,scale", [("lambda", 1.0), ("N", 1.0 / (2 * 0.5))])
def test_ramp_from_a_preload_is_the_quintic_from_start_value(unit, scale):
    """reference.force.start_value: lam_d = s + (v - s) (10 x^3 - 15 x^4 + 6 x^5), x = (t - t0) / T_r
    clipped to [0, 1], written out here (in lambda units; a newton value is divided by 2 R)."""
    r = run("headline", ["reference.force.start_value=2", "reference.force.t_start=0.05",
                         "reference.force.rise_time=0.2", f"reference.force.unit={unit}", "simulation.t_end=0.4",
                         "reference.path.duration=0.4"])
    t = r.signals.t.to_numpy()
    x = np.clip((t - 0.05) / 0.2, 0.0, 1.0)
    want = scale * (2.0 + (10.0 - 2.0) * (10 * x**3 - 15 * x**4 + 6 * x**5))
    np.testing.assert_allclose(r.signals.lam_d.to_numpy(), want, rtol=1e-12, atol=1e-12)


def test_a_preload_keeps_the_headline_on_a_one_sided_surface():
    """The headline's ramp from zero lets the arm fall off a one-sided surface (nothing carries it:
    the run diverges); from a 2 N/m preload it stays in contact with the force tracked."""
    base = ["constraint.contact=compliant", "constraint.compliant.stiffness=1e5", "constraint.compliant.damping=200",
            "simulation.t_end=2.0"]
    from nfexp.sim import simulate

    off = simulate(experiment("headline", base))
    assert off.status != "ok"
    on = run("headline", base + ["reference.force.start_value=2"])
    s = on.signals
    assert s.contact.min() == 1.0
    late = s.t >= 1.0
    assert np.abs(s.lam[late] - s.lam_d[late]).max() < 0.05 * 10.0
