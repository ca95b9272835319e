"""``nfexp cosim`` = ``nfexp run`` sampled on every shipped experiment the co-simulation supports,
bit for bit, and on multi-rate cases (issue 15 §6).

Two things made them differ: ``run`` evaluated tau_d at each RK4 stage while the plant FMU held
its tau_d input over a step (headline-disturbed: 1.1e-6 rad in q1, 0.063 N/m in lam), and with
controller_dt = m dt the time grids were k (m dt) against (k m) dt.  Now the plant FMU evaluates
the torque events itself at its stage times, and one grid serves both (docs/fmu.md "One time grid").
"""
from __future__ import annotations

import numpy as np
import pytest

from _fmucache import fmu_builds_once  # noqa: F401  (an FMU of the same content is built once)
from conftest import EXPERIMENTS, experiment

SAMPLED = ["simulation.controller=sampled"]


def _here(name: str) -> bool:
    """nfexp cosim takes every shipped experiment; one that starts off the surface (a gap: the approach
    phase, contact-approach) runs in tests/test_cosim.py instead, for 0.4 s through the contact
    detection and the transfer on the FMUs built there (its 10 s here would cost a build and 10 s more)."""
    return experiment(name).simulation.initial.gap == 0


SHIPPED = sorted(p.stem for p in EXPERIMENTS.glob("*.yaml"))
COSIM = [n for n in SHIPPED if _here(n)]


def test_the_cosim_grid_covers_the_shipped_experiments():
    assert set(SHIPPED) - set(COSIM) <= {"contact-approach"} and "headline-disturbed" in COSIM, (SHIPPED, COSIM)


def _same(name, sets, tmp_path, sides=("fmu", "fmu"), fmi_version=None):
    from nfexp.fmu.cosim import cosimulate
    from nfexp.sim import simulate

    res = experiment(name, SAMPLED + list(sets))
    ref = simulate(res)
    got = cosimulate(res, *sides, fmi_version=fmi_version, folder=tmp_path)
    assert ref.status == got.status == "ok", (ref.message, got.message)
    m = ref.packed.ctrl_every
    a, b = got.signals, ref.signals.iloc[::m]
    assert list(a.columns) == list(b.columns) and len(a) == len(b)
    x, y = a.to_numpy(), b.to_numpy()
    bad = ~((x == y) | (np.isnan(x) & np.isnan(y)))
    rows, cols = np.nonzero(bad)
    assert not bad.any(), (f"{name}: first difference at t = {x[rows[0], 0]} in "
                           f"{sorted(set(a.columns[cols[rows == rows[0]]]))}, max {np.nanmax(np.abs(x - y)):.3g}")
    return got


@pytest.mark.parametrize("name", COSIM)
def test_cosim_equals_the_sampled_run_on_every_shipped_experiment(name, tmp_path):
    """Both sides our FMUs (FMI 2), the experiment's own length, rates and delay.  regressor.yaml at
    Gamma = 100 I: its shipped Gamma = 872 I, tuned in continuous time, makes the loop sampled at 1 kHz
    diverge in 24 ms, in Python and in the FMU alike (docs/studies.md), which would compare 24 rows."""
    _same(name, ["controller.regressor.Gamma=100"] if name == "regressor" else [], tmp_path)


@pytest.mark.parametrize("sides", [("fmu", "fmu"), ("python", "python")])
@pytest.mark.parametrize("sets", [
    ["simulation.controller_dt=0.01", "controller.gains.K_F=0.5", "simulation.t_end=6.0"],
    ["simulation.controller_dt=0.004", "simulation.delay=1", "controller.gains.K_F=0.5", "simulation.t_end=2.0",
     "disturbances=[{type: torque_sine, joint: 2, amplitude: 0.3, frequency: 3.0, t_start: 0.5, phase: 0.2}, "
     "{type: torque_step, joint: 1, t_start: 1.0, t_end: 1.5, amplitude: 0.4}, {type: payload, t: 1.25, mass: 0.2}]"],
], ids=["10dt-step-payload", "4dt-delay1-sine-window"])
def test_multi_rate_cosim_equals_the_sampled_run(sides, sets, tmp_path):
    """controller_dt = 10 dt (the grids first differed at k = 11) and 4 dt with delay 1, a sine,
    a step that ends and a payload inside a communication step."""
    got = _same("headline-disturbed", sets, tmp_path, sides)
    s = got.signals
    if "0.4" in " ".join(sets):    # the step's window is logged as the run logs it
        on = s["tau_d1"].to_numpy() != 0.0
        assert on.any() and s.t[on].min() >= 1.0 and s.t[on].max() < 1.5


def test_the_tau_d_inputs_add_to_the_plant_fmus_own_torque_events(tmp_path):
    """The plant FMU built for headline-disturbed evaluates its 0.5 N m step itself (tau_d inputs
    0): driven by hand with a held u, its lam equals the KKT solve under tau_d1 = 0.5 from 4 s on,
    and an input tau_d1 = -0.5 cancels the step."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from nfexp.prepare import pack
    from nfexp.fmu.export import export_fmu
    from nfexp.models.plant import plant_segment, plant_solve

    res = experiment("headline-disturbed", SAMPLED)
    path = export_fmu(res, "plant", tmp_path / "p.fmu", 2, platforms=("host",)).path
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert {"torque_1.kind", "torque_1.amplitude", "torque_1.t_start", "dt"} <= set(vr)
    p = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), str(tmp_path / "x")),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="p")
    p.instantiate()
    p.setupExperiment(startTime=3.99)
    p.enterInitializationMode()
    p.exitInitializationMode()
    pl = pack(res).plant
    a = np.zeros(7)
    plant_segment(4.0, pl.SEG, a)
    io = [vr[n] for n in ("q1", "q2", "dq1", "dq2", "lam")]
    u = p.getReal([vr["u1"], vr["u2"]])
    p.doStep(3.99, 0.01)                       # to t = 4.0: the step is on
    q1, q2, dq1, dq2, lam = p.getReal(io)
    assert lam == plant_solve(a, pl.P, q1, q2, dq1, dq2, *u, 0.5, 0.0, 0.0, 0.0)[2]
    p.setReal([vr["tau_d1"]], [-0.5])
    lam0 = p.getReal([vr["lam"]])[0]
    assert lam0 == plant_solve(a, pl.P, q1, q2, dq1, dq2, *u, 0.0, 0.0, 0.0, 0.0)[2] and lam0 != lam
    p.terminate()
    p.freeInstance()


#: issue 18 §4: the real contact in the co-simulation, one case per kind (the battery's contact scenarios
#: on the headline, and the rest of the models: Hunt-Crossley with sub-steps, the force sensor, the filter)
CONTACT_CASES = {
    "battery-compliant-1e5": ["constraint.contact=compliant", "constraint.compliant.stiffness=1e5",
                              "constraint.compliant.damping=200", "reference.force.start_value=2.0",
                              "controller.gains.K_F=0.2"],
    "battery-friction-0.2": ["constraint.friction.mu=0.2"],
    "hunt-crossley-friction-substeps": [
        "constraint.contact=compliant", "constraint.compliant.law=hunt_crossley", "constraint.compliant.stiffness=1e6",
        "constraint.compliant.dissipation=1.0", "constraint.compliant.substeps=4", "reference.force.start_value=2.0",
        "constraint.friction.mu=0.1", "constraint.friction.viscous=0.5", "controller.gains.K_F=0.2"],
    "sensor-and-force-filter": ["constraint.contact=compliant", "constraint.compliant.stiffness=1e5",
                                "constraint.compliant.damping=200", "reference.force.start_value=2.0",
                                "constraint.sensor_bandwidth=300", "controller.force_filter=200",
                                "disturbances=[{type: force_noise, rms: 0.3}]", "controller.gains.K_F=0.2"],
}


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("case", sorted(CONTACT_CASES))
def test_cosim_equals_the_sampled_run_with_real_contact(case, delay, fmi, tmp_path):
    """Compliant contact, friction, the contact sub-steps, the sensor (the plant FMU's low-pass) and the
    force filter (the controller FMU's): our FMUs (FMI 2 and 3) give nfexp run sampled bit for bit, every
    column of every row.  Measured: the Hunt-Crossley case (k = 1e6 N/m^1.5) and the sensor case with
    delay 1 diverge at 0.13-0.16 s with the headline's gains (the sampled force loop on a compliant
    surface, docs/model.md); then both stop at the same sample, with the same rows."""
    from nfexp.fmu.cosim import cosimulate
    from nfexp.sim import simulate

    res = experiment("headline", SAMPLED + CONTACT_CASES[case] + [f"simulation.delay={delay}", "simulation.t_end=1.0"])
    ref = simulate(res)
    got = cosimulate(res, "fmu", "fmu", fmi_version=fmi, folder=tmp_path)
    assert ref.status == got.status, (ref.message, got.message)
    if case.startswith("battery") or (case.startswith("sensor") and delay == 0):
        assert ref.status == "ok", ref.message
    a, b = got.signals, ref.signals.iloc[::ref.packed.ctrl_every]
    assert list(a.columns) == list(b.columns) and len(a) > 100
    if ref.status == "ok":
        assert len(a) == len(b)
    else:      # the plant FMU refuses the diverging step itself; nfexp run logs the sample that shows it
        assert abs(len(a) - len(b)) <= 1, (len(a), len(b))
        n = min(len(a), len(b)) - 1
        a, b = a.iloc[:n], b.iloc[:n]
    x, y = a.to_numpy(), b.to_numpy()
    bad = ~((x == y) | (np.isnan(x) & np.isnan(y)))
    assert not bad.any(), (case, sorted(set(a.columns[np.nonzero(bad)[1]])))
    if "contact=compliant" in " ".join(CONTACT_CASES[case]):
        assert (b["penetration"] > 0).any() and b["lam"].max() > 1.0       # the surface really pushed
    if "sensor_bandwidth" in " ".join(CONTACT_CASES[case]):
        assert np.abs(b["lam_meas"] - b["lam"]).max() > 0.01                 # the sensor and the filter lag


@pytest.mark.parametrize("sides, fmi", [(("fmu", "fmu"), 3), (("python", "python"), None)])
def test_cosim_equals_the_sampled_run_with_the_predictor(sides, fmi, tmp_path):
    """controller.delay_compensation: predictor at 200 Hz, delay 1 (the controller FMU's nominal-model
    step and its held controls, fmu/controller.c; the Python controller side's): nfexp cosim gives
    nfexp run bit for bit (FMI 2: the shipped sampled-200hz-predictor.yaml in the test above)."""
    got = _same("headline", ["simulation.controller_dt=0.005", "simulation.delay=1", "simulation.t_end=0.5",
                             "controller.delay_compensation=predictor"], tmp_path, sides, fmi)
    assert len(got.signals) == 101
