"""The plant as a model-exchange FMU, and what a tool reads in the FMUs (issue 15 section 4).

Model exchange is checked against the co-simulation plant (fmpy's CVode against the FMU's own RK4,
the same held inputs) and its derivatives against the Python model; the descriptions are read back
through fmpy (which validates them against the FMI schema) and checked against the FMI/Modelica
conventions independently of nfexp's unit code; the SSP against the SSP 1.0 schema; the HTML
documentation's wiring example is run.
"""
from __future__ import annotations

import html
import re
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from conftest import EXPERIMENTS, experiment

#: the two FMI versions' names for the FMUs the fixture builds
KEYS = [("plant", 2), ("plant", 3), ("controller", 2), ("controller", 3)]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The headline experiment's (sampled) FMUs for this machine only: (model, fmi) -> path; plus
    ("disturbed", fmi): the plant of headline-disturbed with its payload moved to t = 0.4 s, and
    ("sensor", fmi): the headline's plant with a 50 Hz force sensor (FMI 2: the default kind, both; FMI 3:
    --kind me, whose tests compare with the co-simulation interface of the FMI 2 archive)."""
    from nfexp.fmu.export import export_fmu

    d = tmp_path_factory.mktemp("fmu-describe")
    exp = experiment("headline", ["simulation.controller=sampled"])
    out = {}
    for model, v in KEYS:
        out[(model, v)] = export_fmu(exp, model, d / f"{model}{v}.fmu", v, platforms=("host",)).path
    dist = experiment("headline-disturbed", ["disturbances.1.t=0.4"])
    for v in (2, 3):
        out[("disturbed", v)] = export_fmu(dist, "plant", d / f"disturbed{v}.fmu", v, platforms=("host",)).path
    sensor = experiment("headline", ["simulation.controller=sampled", "constraint.sensor_bandwidth=50"])
    for v, kind in ((2, None), (3, "me")):
        out[("sensor", v)] = export_fmu(sensor, "plant", d / f"sensor{v}.fmu", v, platforms=("host",), kind=kind).path
    return out


# ----------------------------------------------------------------------------- model exchange

STATES = ["q1", "q2", "dq1", "dq2"]


def _me(path, rtol, t_end, out, interval=0.01, **kw):
    """fmpy's model-exchange simulation (CVode); at a time event ME records the instant twice (before and
    after the event): the row after is kept."""
    from fmpy import simulate_fmu

    me = simulate_fmu(str(path), fmi_type="ModelExchange", solver="CVode", relative_tolerance=rtol, stop_time=t_end,
                      output_interval=interval, output=list(out), **kw)
    t = me["time"]
    return me[np.append(t[1:] != t[:-1], True)]


def _cs(path, dt, t_end, out, interval=0.01, start_values=None, **kw):
    """fmpy's co-simulation of the plant with communication steps of 1 ms and RK4 steps of dt."""
    from fmpy import simulate_fmu

    return simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=t_end, step_size=0.001, output_interval=interval,
                        output=list(out), start_values={"dt": dt, **(start_values or {})}, **kw)


def _me_and_cs(path, rtol, t_end, out=(*STATES, "lam")):
    me = _me(path, rtol, t_end, out)
    # the co-simulation plant with 10 RK4 steps (dt = 0.1 ms) in each 1 ms step: its own error (~1e-11) is far
    # below the solver tolerances compared here
    cs = _cs(path, 1e-4, t_end, out)
    assert np.array_equal(me["time"], cs["time"])
    return me, cs


@pytest.mark.parametrize("fmi", [2, 3])
def test_model_exchange_agrees_with_co_simulation_to_the_solver_tolerance(built, fmi):
    """Before, the plant was co-simulation only.  The same held inputs (the start values: u0 of the
    consistent start, tau_d = 0) for 1 s: CVode at rtol 1e-8 against the RK4 plant differs by
    9.4e-7 rad/s in dq, 1.7e-7 rad in q and 3.0e-6 N/m in lam (measured, scales 6.8 rad/s, 3.9 rad,
    20 N/m): within 50 rtol of each signal's scale (a global error over 1000 local tolerances); and at
    rtol 1e-10 the difference shrinks with the tolerance (4.8e-8 rad/s, 1.1e-8 rad, 1.2e-7 N/m: 15-25
    times smaller), so it is the solver's, not the model's."""
    path = built[("plant", fmi)]
    diff = {}
    for rtol in (1e-8, 1e-10):
        me, cs = _me_and_cs(path, rtol, 1.0)
        diff[rtol] = {o: float(np.max(np.abs(me[o] - cs[o]))) for o in (*STATES, "lam")}
        scale = {o: max(1.0, float(np.max(np.abs(cs[o])))) for o in (*STATES, "lam")}
        if rtol == 1e-8:
            assert all(diff[rtol][o] <= 50 * rtol * scale[o] for o in diff[rtol]), diff[rtol]
    assert float(np.max(np.abs(cs["dq1"]))) > 5.0          # the arm really moved (held u: it sweeps the circle)
    assert all(diff[1e-10][o] < diff[1e-8][o] / 5 for o in diff[1e-8]), diff


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_payload_is_a_time_event_of_the_model_exchange_plant(built, fmi):
    """headline-disturbed with its payload at 0.4 s: the event update announces the change (the
    solver stops there).  ME agrees with the co-simulation plant as above, before the change and across
    it: the co-simulation plant's RK4 step that ends at 0.4 s takes its last stage on the left of the
    change (as `nfexp run` does; before, with the new a1..a7: a first-order error of 9.0e-4, 9.0e-5,
    9.0e-6 rad/s in dq1 at dt = 1, 0.1, 0.01 ms).  Measured now: 1.7e-7 rad/s before the change, 2.9e-7
    across it at dt = 0.1 ms and at 1 ms alike (CVode at rtol 1e-9: its tolerance)."""
    from fmpy import extract, read_model_description, simulate_fmu
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model

    path = built[("disturbed", fmi)]
    md = read_model_description(str(path))
    assert float({v.name: v.start for v in md.modelVariables}["change_1.t"]) == 0.4
    m = (FMU2Model if fmi == 2 else FMU3Model)(guid=md.guid, unzipDirectory=extract(str(path)),
                                               modelIdentifier="NFPlant", instanceName="ev")
    m.instantiate()
    if fmi == 2:
        m.setupExperiment(startTime=0.0)
    m.enterInitializationMode()
    m.exitInitializationMode()
    info = m.newDiscreteStates() if fmi == 2 else m.updateDiscreteStates()
    assert tuple(info[-2:]) == (True, 0.4), info
    m.terminate()
    m.freeInstance()
    me, cs = _me_and_cs(path, 1e-9, 0.8)
    before = me["time"] < 0.4
    d_before = float(np.max(np.abs(me["dq1"][before] - cs["dq1"][before])))
    d10 = float(np.max(np.abs(me["dq1"] - cs["dq1"])))
    coarse = simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=0.8, step_size=0.001, output_interval=0.01,
                          output=["dq1"], start_values={"dt": 1e-3})
    d1 = float(np.max(np.abs(me["dq1"] - coarse["dq1"])))
    print(f"ME against CS across the payload: {d_before:.2g} before, {d10:.2g} (dt = 0.1 ms), {d1:.2g} (1 ms)")
    assert d_before < 1e-6 and d10 < 1e-6 and d1 < 1e-6, (d_before, d10, d1)
    # the payload changed the motion: the same FMU with the change beyond the end departs
    no_payload = simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=0.8, step_size=0.001,
                              output_interval=0.01, output=["dq1"], start_values={"dt": 1e-4, "change_1.t": 5.0})
    assert float(np.max(np.abs(no_payload["dq1"] - cs["dq1"]))) > 1e-3


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_derivatives_are_the_python_models_kkt_solve(built, fmi):
    """der(dq1), der(dq2) at the start equal nfexp.models.plant.plant_solve under the same inputs
    (an independent transcription: Python against C), der(q) = dq; through the ME interface."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model

    from nfexp.prepare import pack
    from nfexp.models.plant import plant_segment, plant_solve

    path = built[("plant", fmi)]
    md = read_model_description(str(path))
    assert md.modelExchange is not None and md.coSimulation is not None   # both in one archive
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = {v.name: v.start for v in md.modelVariables}
    cls = FMU2Model if fmi == 2 else FMU3Model
    m = cls(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName="me")
    m.instantiate()
    if fmi == 2:
        m.setupExperiment(startTime=0.0)
    m.enterInitializationMode()
    m.exitInitializationMode()
    get = m.getReal if fmi == 2 else m.getFloat64
    der = get([vr[f"der({x})"] for x in STATES])
    x = get([vr[x] for x in STATES])
    m.terminate()
    m.freeInstance()
    pk = pack(experiment("headline", ["simulation.controller=sampled"]))
    a = np.zeros(7)
    plant_segment(0.0, pk.plant.SEG, a)
    u = [float(start[n]) for n in ("u1", "u2", "tau_d1", "tau_d2")]
    ddq1, ddq2 = plant_solve(a, pk.plant.P, *pk.plant.xp0, *u, 0.0, 0.0)[:2]
    assert np.allclose(x, pk.plant.xp0, rtol=0, atol=0)
    assert der[0] == x[2] and der[1] == x[3]
    assert abs(der[2] - ddq1) <= 1e-12 * max(1, abs(ddq1)) and abs(der[3] - ddq2) <= 1e-12 * max(1, abs(ddq2))


#: issue 18's contact models, as plant parameters set by the importer: (name, {parameter: value})
ME_CONTACTS = {
    "linear+friction": {"contact": 1.0, "stiffness": 2e5, "damping": 150.0, "mu": 0.3, "viscous": 2.0},
    "hunt_crossley": {"contact": 1.0, "contact_law": 1.0, "stiffness": 3e6, "dissipation": 0.4, "exponent": 1.5},
    "rigid+friction": {"mu": 0.2, "viscous": 1.0, "v_stick": 0.01},
}


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", sorted(ME_CONTACTS))
def test_the_contact_derivatives_are_the_python_models(built, fmi, name):
    """Issue 18 §4: the model-exchange plant with a compliant contact or friction (parameters set in
    initialisation mode, the tip 1 mm inside the circle and sliding): der(dq1), der(dq2) and lam equal
    nfexp.models.plant.plant_solve bit for bit at the same state and inputs."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model

    from nfexp.prepare import pack
    from nfexp.layout import PP
    from nfexp.models.plant import plant_segment, plant_solve

    path = built[("plant", fmi)]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = {v.name: v.start for v in md.modelVariables}
    pk = pack(experiment("headline", ["simulation.controller=sampled"]))
    P = pk.plant.P.copy()
    pars = dict(ME_CONTACTS[name])
    for k, v in pars.items():
        P[PP[k]] = v
    xp = pk.plant.xp0 + np.array([0.004, -0.002, 0.3, 0.5])      # into the surface (r < R) and sliding
    pars.update({f"{x}_0": float(v) for x, v in zip(STATES, xp)})
    m = (FMU2Model if fmi == 2 else FMU3Model)(guid=md.guid, unzipDirectory=extract(str(path)),
                                               modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
    m.instantiate()
    if fmi == 2:
        m.setupExperiment(startTime=0.0)
    m.enterInitializationMode()
    (m.setReal if fmi == 2 else m.setFloat64)([vr[k] for k in pars], list(pars.values()))
    m.exitInitializationMode()
    get = m.getReal if fmi == 2 else m.getFloat64
    der = get([vr[f"der({x})"] for x in STATES])
    lam = get([vr["lam"]])[0]
    m.terminate()
    m.freeInstance()
    a = np.zeros(7)
    plant_segment(0.0, pk.plant.SEG, a)
    u = [float(start[n]) for n in ("u1", "u2", "tau_d1", "tau_d2")]
    ddq1, ddq2, lam_py, _ = plant_solve(a, P, *xp, *u, 0.0, 0.0)
    assert (der[2], der[3], lam) == (ddq1, ddq2, lam_py)
    assert der[0] == xp[2] and der[1] == xp[3]
    if P[PP.contact]:
        assert lam_py > 0.0       # in contact: the surface pushes


# ----------------------------------------------------------------------------- the force sensor, a state

#: the force sensor's bandwidths compared (Hz; the FMU's sensor_bandwidth parameter, exported with 50)
BANDWIDTHS = (50.0, 300.0)


@pytest.mark.parametrize("fmi,fb", [(2, 50.0), (3, 300.0)])
def test_the_model_exchange_sensor_agrees_with_co_simulation(built, fmi, fb):
    """Issue 18 §4: the model-exchange plant carries the force sensor as a fifth state, der(lam_sensor) =
    2 pi f_b (lam - lam_sensor) (before, a sensor was refused).  The headline arm sweeping the circle under
    the held start inputs for 0.3 s (the sensor lags lam by up to 0.19 N/m at 50 Hz, 0.032 at 300 Hz): the
    co-simulation plant's sensor takes lam at each RK4 step's start, held over the step (exact for that),
    so it lags by about dt / 2 more: a first-order error, measured 3.0e-4 N/m at dt = 10 us and 3.0e-5 at
    1 us at both bandwidths (CVode at rtol 1e-9).  Its Richardson extrapolation (10 cs(1 us) - cs(10 us)) / 9
    agrees with CVode to the solver's tolerance, as lam does: measured 3.1e-6 / 3.6e-6 N/m at rtol 1e-7 and
    5.4e-8 / 1.4e-7 at 1e-9 (50 Hz, FMI 2 / 300 Hz, FMI 3)."""
    out = ("lam", "lam_sensor")
    path, cs_path = built[("sensor", fmi)], built[("sensor", 2)]
    sv = {"sensor_bandwidth": fb}
    me = {rtol: _me(path, rtol, 0.3, out, start_values=sv) for rtol in (1e-7, 1e-9)}
    cs = {dt: _cs(cs_path, dt, 0.3, out, start_values=sv) for dt in (1e-5, 1e-6)}
    assert all(np.array_equal(me[1e-9]["time"], c["time"]) for c in cs.values())
    d = {dt: float(np.max(np.abs(me[1e-9]["lam_sensor"] - c["lam_sensor"]))) for dt, c in cs.items()}
    ext = (10.0 * cs[1e-6]["lam_sensor"] - cs[1e-5]["lam_sensor"]) / 9.0
    e = {rtol: float(np.max(np.abs(m["lam_sensor"] - ext))) for rtol, m in me.items()}
    lag = float(np.max(np.abs(cs[1e-6]["lam"] - cs[1e-6]["lam_sensor"])))
    scale = float(np.max(np.abs(cs[1e-6]["lam"])))
    print(f"{fb:g} Hz: CS - ME {d}, extrapolated {e}, lag {lag:.3g} N/m")
    assert 8.0 < d[1e-5] / d[1e-6] < 12.0, d                          # first order in dt
    assert e[1e-9] <= 50 * 1e-9 * scale and e[1e-9] < e[1e-7] / 5, e   # then the solver's, shrinking with rtol
    assert lag > 0.02 and d[1e-6] < 0.01 * lag, (lag, d)                # the sensor really filters


def _holding_inputs(exp, q1, q2, lams):
    """u = G(q) - J(q)^T lam for each lam (N/m), from the tests' own arm model (_arm.py) and J = dh/dq of
    h = |tip|^2 - R^2: at rest on the circle the rigid plant M q'' = u - G + J^T lam, J q'' = 0 then has
    q'' = 0 and lam itself as its contact force, so the arm stays at rest."""
    import math

    from _arm import dynamics, phys_of

    ph = phys_of(exp)
    _, _, _, G = dynamics(ph, np.array([q1]), np.array([q2]), np.zeros(1), np.zeros(1))
    l1, l2 = ph["l1"], ph["l2"]
    x, y = l1 * math.cos(q1) + l2 * math.cos(q2), l1 * math.sin(q1) + l2 * math.sin(q2)
    J = 2.0 * np.array([-x * l1 * math.sin(q1) + y * l1 * math.cos(q1), -x * l2 * math.sin(q2) + y * l2 * math.cos(q2)])
    return [G[0] - J * lam for lam in lams]


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_sensor_follows_a_force_step_as_a_first_order_low_pass(built, fmi):
    """Independent physics: the arm held at rest on the circle (_holding_inputs) with its contact force
    stepping from 10 to 15 N/m at t1 = 20 ms: the sensor starts settled on 10 N/m (as the co-simulation plant
    does) and then follows 15 - 5 exp(-2 pi f_b (t - t1)).  Model exchange (CVode) to its tolerance:
    measured 1.2e-4, 1.2e-6 N/m at rtol 1e-6, 1e-8 (50 and 300 Hz alike); co-simulation to round-off
    (its step is exact for lam held, as lam is here: 1e-14)."""
    path, cs_path = built[("sensor", fmi)], built[("sensor", 2)]
    la, lb, t1, t_end = 10.0, 15.0, 0.02, 0.1
    inp = _force_step(path, t1, t_end, (la, lb))
    out = ("lam", "lam_sensor", "dq1", "dq2")
    for fb in BANDWIDTHS:
        sv = {"sensor_bandwidth": fb, "dq1_0": 0.0, "dq2_0": 0.0}
        cs = _cs(cs_path, 1e-3, t_end, out, 0.001, sv, input=inp)
        t = cs["time"]
        want = np.where(t < t1, la, lb + (la - lb) * np.exp(-2.0 * np.pi * fb * np.clip(t - t1, 0.0, None)))
        assert float(np.max(np.abs(cs["lam_sensor"] - want))) < 1e-12
        err = {}
        for rtol in (1e-6, 1e-8):
            me = _me(path, rtol, t_end, out, 0.001, start_values=sv, input=inp)
            assert np.array_equal(me["time"], t)
            assert float(np.max(np.abs(np.r_[me["dq1"], me["dq2"]]))) < 1e-12        # at rest
            assert np.allclose(me["lam"], np.where(t < t1, la, lb), rtol=0, atol=1e-9)
            err[rtol] = float(np.max(np.abs(me["lam_sensor"] - want)))
        print(f"{fb:g} Hz: ME against the analytic response {err}")
        assert err[1e-6] <= 50 * 1e-6 * lb and err[1e-8] < err[1e-6] / 20, err


def _force_step(path, t1=0.02, t_end=0.1, lams=(10.0, 15.0)):
    """The input table that holds the arm of the FMU at ``path`` at rest at its start with lam = lams[0],
    then lams[1] from t1 on (fmpy's input: a step is a repeated time)."""
    from fmpy import read_model_description

    start = {v.name: v.start for v in read_model_description(str(path)).modelVariables}
    ua, ub = _holding_inputs(experiment("headline", ["simulation.controller=sampled"]), float(start["q1_0"]),
                             float(start["q2_0"]), lams)
    return np.array([(0.0, *ua, 0.0, 0.0), (t1, *ua, 0.0, 0.0), (t1, *ub, 0.0, 0.0), (t_end, *ub, 0.0, 0.0)],
                    dtype=[("time", float), ("u1", float), ("u2", float), ("tau_d1", float), ("tau_d2", float)])


@pytest.mark.parametrize("fmi,fb", [(2, 50.0), (3, 300.0)])
def test_the_compliant_model_exchange_plant_with_friction_and_a_sensor(built, fmi, fb):
    """The model-exchange plant carries the compliant contact, friction and the sensor together, with the
    parameters of the co-simulation plant (k = 1e5 N/m, c = 200 N s/m, mu = 0.2, viscous 1 N s/m): the
    force step of the test above on the compliant surface (the tip starts on it unloaded, lam ~ 0, sinks,
    overshoots to 16.7 N/m).  CVode against the co-simulation plant at dt = 10 us: lam within 8.6e-5 /
    6.0e-5 N/m at rtol 1e-7, 7.7e-7 / 8.4e-7 at 1e-9 (50 / 300 Hz: the solver's, shrinking with it);
    lam_sensor within 0.0098 / 0.020 N/m at dt = 10 us and 0.099 / 0.21 at 0.1 ms, the co-simulation
    sensor's first-order error (lam moves fast here)."""
    path, cs_path = built[("sensor", fmi)], built[("sensor", 2)]
    inp = _force_step(path)
    sv = {"contact": 1.0, "stiffness": 1e5, "damping": 200.0, "mu": 0.2, "viscous": 1.0, "sensor_bandwidth": fb,
          "dq1_0": 0.0, "dq2_0": 0.0}
    out = ("lam", "lam_sensor", "dq1")
    me = {rtol: _me(path, rtol, 0.1, out, 0.001, start_values=sv, input=inp) for rtol in (1e-7, 1e-9)}
    cs = {dt: _cs(cs_path, dt, 0.1, out, 0.001, sv, input=inp) for dt in (1e-4, 1e-5)}
    d_lam = {rtol: float(np.max(np.abs(m["lam"] - cs[1e-5]["lam"]))) for rtol, m in me.items()}
    d_s = {dt: float(np.max(np.abs(me[1e-9]["lam_sensor"] - c["lam_sensor"]))) for dt, c in cs.items()}
    lam = cs[1e-5]["lam"]
    print(f"{fb:g} Hz: lam {d_lam}, lam_sensor {d_s}")
    assert lam[0] < 1e-9 and float(np.min(lam)) >= 0.0 and float(np.max(lam)) > 15.5   # compliant, in contact
    assert d_lam[1e-9] < 1e-6 * float(np.max(lam)) and d_lam[1e-9] < d_lam[1e-7] / 5, d_lam
    assert 8.0 < d_s[1e-4] / d_s[1e-5] < 12.0, d_s


@pytest.mark.parametrize("key,fb", [("plant", 50.0), ("sensor", 0.0)])
def test_the_model_exchange_states_are_those_of_the_export(built, key, fb):
    """The continuous states are fixed at export: the plant exported with an ideal sensor (4 states) given a
    bandwidth, or the one with a sensor (5) given 0, refuses its derivatives with the reason logged."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    path = built[(key, 2)]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    msgs = []
    m = FMU2Model(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="NFPlant", instanceName="n")
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, n, st, cat, msg: msgs.append(msg.decode()))
    m.instantiate(callbacks=cb)
    m.setupExperiment(startTime=0.0)
    m.enterInitializationMode()
    m.setReal([vr["sensor_bandwidth"]], [fb])
    m.exitInitializationMode()
    with pytest.raises(Exception):
        m.getReal([vr["der(dq1)"]])
    m.freeInstance()
    assert any(f"sensor_bandwidth = {fb:g} Hz: this model-exchange plant was exported "
               f"{'with' if key == 'sensor' else 'without'} a force-sensor state" in x for x in msgs), msgs


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("key", ["plant", "sensor"])
def test_fmpy_validates_the_model_exchange_plant(built, fmi, key):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(built[(key, fmi)])) == []


def test_the_export_chooses_the_interface(built, tmp_path):
    """--kind: the plant cs (no ModelExchange element, no der() variables), me only (the fixture's, with a
    force sensor: before, refused), or both (the default); the controller refuses model exchange with
    exit 2 and nothing written."""
    from fmpy import read_model_description

    from nfexp.fmu.export import export_fmu

    exp = experiment("headline", ["simulation.controller=sampled"])
    cs = export_fmu(exp, "plant", tmp_path / "cs.fmu", 2, platforms=("host",), kind="cs").path
    md = read_model_description(str(cs))
    assert md.modelExchange is None and md.coSimulation is not None
    assert not any(v.name.startswith("der(") for v in md.modelVariables)
    md = read_model_description(str(built[("sensor", 3)]))
    assert md.modelExchange is not None and md.coSimulation is None
    assert [d.variable.name for d in md.derivatives] == [f"der({x})" for x in (*STATES, "lam_sensor")]
    assert float({v.name: v.start for v in md.modelVariables}["sensor_bandwidth"]) == 50.0
    md = read_model_description(str(built[("sensor", 2)]))
    assert md.modelExchange is not None and md.coSimulation is not None
    from typer.testing import CliRunner

    from nfexp.cli import app

    out = tmp_path / "c.fmu"     # the command line in-process (the refusals come before anything is built)
    res = CliRunner().invoke(app, ["fmu", "export", "controller", str(EXPERIMENTS / "headline.yaml"), "-o", str(out),
                                   "--kind", "me"])
    assert res.exit_code == 2 and "--kind me: the controller is a sampled controller" in res.output, res.output
    assert "Traceback" not in res.output and not out.exists()
    res = CliRunner().invoke(app, ["fmu", "export", "plant", str(EXPERIMENTS / "headline.yaml"), "-o", str(out),
                                   "--kind", "cosim"])
    assert res.exit_code == 2 and "--kind cosim: use one of cs, me, both" in res.output, res.output


# ----------------------------------------------------------------------------- the description

#: Modelica's unit symbols used here, in SI base units (kg, m, s, rad), written out independently of
#: nfexp.fmu.units
SYMBOLS = {"kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "rad": {"rad": 1}, "N": {"kg": 1, "m": 1, "s": -2},
           "Hz": {"s": -1}, "deg": {"rad": 1}}


def _modelica_exponents(unit: str) -> dict:
    """Base exponents of a Modelica unit string ("N.m.s/rad", "kg.m2", "rad/s2", "1/(m.s)")."""
    def product(text, sign, acc):
        text = text.strip("()")
        if text == "1":
            return
        for factor in text.split("."):
            m = re.fullmatch(r"([A-Za-z]+)(-?\d*)", factor)
            assert m, (unit, factor)
            for b, e in SYMBOLS[m.group(1)].items():
                acc[b] = acc.get(b, 0) + sign * e * int(m.group(2) or 1)
    acc: dict = {}
    num, _, den = unit.partition("/")
    product(num, 1, acc)
    if den:
        product(den, -1, acc)
    return {b: e for b, e in acc.items() if e}


@pytest.mark.parametrize("key", KEYS)
def test_units_are_written_as_modelica_tools_expect_them(built, key):
    """Before: "N m", "kg m^2", "rad/s^2", "N m s/rad" (not Modelica syntax).  Every unit of the
    description, read back through fmpy, is a Modelica unit string whose base exponents (parsed
    here) are the UnitDefinition's; angles display in degrees."""
    from fmpy import read_model_description

    md = read_model_description(str(built[key]))
    defs = {u.name: u for u in md.unitDefinitions}
    used = {v.unit for v in md.modelVariables if v.unit}
    assert used <= set(defs)
    for name, u in defs.items():
        assert " " not in name and "^" not in name, name
        bu = u.baseUnit
        got = {b: getattr(bu, b) for b in ("kg", "m", "s", "A", "K", "mol", "cd", "rad") if getattr(bu, b)}
        assert got == _modelica_exponents(name), name
    want = {"rad", "rad/s", "N.m", "N/m"} | ({"rad/s2", "m2"} if key[0] == "plant" else {"N.m.s/rad", "kg.m2"})
    assert want <= used, used - want
    v = {x.name: x for x in md.modelVariables}
    assert v["q1"].unit == "rad" and v["q1"].displayUnit == "deg"
    deg = {d.name: d for d in defs["rad"].displayUnits}["deg"]
    assert abs(float(deg.factor) - 180 / np.pi) < 1e-12 and float(deg.offset or 0) == 0.0


@pytest.mark.parametrize("key", KEYS)
def test_codes_are_integers_with_their_range(built, key):
    """Before, the codes were Reals (compensator = 2.5 could be set).  Now Integer (FMI 3 Int32) with
    min/max, their values named; the FMU reads them back as set."""
    from fmpy import read_model_description

    md = read_model_description(str(built[key]))
    v = {x.name: x for x in md.modelVariables}
    codes = ["constraint", "elbow"] + (["compensator", "path_profile", "path_motion", "force_profile"]
                                       if key[0] == "controller" else [])
    want = "Integer" if key[1] == 2 else "Int32"
    for c in codes:
        assert v[c].type == want and v[c].min is not None and v[c].max is not None, c
        assert v[c].unit is None
    assert (int(v["elbow"].min), int(v["elbow"].max)) == (-1, 1)
    if key[0] == "controller":
        from nfexp.layout import COMPENSATORS
        assert all(f"{i} {n}" in v["compensator"].description for i, n in enumerate(COMPENSATORS.names))


def _unknowns(path):
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    ms = root.find("ModelStructure")
    return [(u.get("index") or u.get("valueReference"), u.get("dependencies")) for u in ms.iter()
            if u.get("dependencies") is not None]


@pytest.mark.parametrize("key", KEYS)
def test_dependencies_are_listed_in_ascending_order(built, key):
    """Before: <Unknown index="9" dependencies="3 4 1 2">."""
    deps = _unknowns(built[key])
    assert deps
    for who, d in deps:
        idx = [int(x) for x in d.split()]
        assert idx == sorted(idx) and len(set(idx)) == len(idx), (who, d)


def test_the_model_exchange_dependencies_name_the_states(built):
    """With model exchange the knowns include the states: lam depends on q, dq and the inputs,
    der(q1) on dq1 only (FMI 2 indices)."""
    from fmpy import read_model_description

    md = read_model_description(str(built[("plant", 2)]))
    names = [v.name for v in md.modelVariables]
    by = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs + md.derivatives}
    assert by["lam"] == sorted(STATES + ["u1", "u2", "tau_d1", "tau_d2"])
    assert by["der(q1)"] == ["dq1"] and by["x"] == ["q1", "q2"] and by["q1"] == ["q1"]
    assert [d.variable.name for d in md.derivatives] == [f"der({x})" for x in STATES]
    assert names[-4:] == [f"der({x})" for x in STATES]   # appended: the other value references are CS's
    assert by["lam_sensor"] == sorted(STATES + ["u1", "u2", "tau_d1", "tau_d2"])   # lam itself (ideal sensor)
    # with a force sensor: its state lam_sensor is the output (no input reaches it directly), and its
    # derivative 2 pi f_b (lam - lam_sensor) reads lam (the arm's states and the inputs) and the state itself
    md = read_model_description(str(built[("sensor", 2)]))
    by = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs + md.derivatives}
    assert by["lam_sensor"] == ["lam_sensor"]
    assert by["der(lam_sensor)"] == sorted(STATES + ["lam_sensor", "u1", "u2", "tau_d1", "tau_d2"])
    assert [d.variable.name for d in md.derivatives] == [f"der({x})" for x in (*STATES, "lam_sensor")]
    assert [v.name for v in md.modelVariables][:len(names) - 4] == names[:-4]   # the CS references unchanged


@pytest.mark.parametrize("key", KEYS)
def test_the_description_names_its_version_author_license_and_tool(built, key):
    from fmpy import read_model_description

    from nfexp.version import __version__

    md = read_model_description(str(built[key]))
    assert md.version == __version__ and md.generationTool == f"nfexp {__version__}"
    assert md.author and md.license == "MIT" and md.copyright
    assert {c.name for c in md.logCategories} == {"logAll", "logStatusError"}


def _logged(path, fmi, setup):
    """Messages of an instance after ``setup(slave)`` and a failing exitInitializationMode
    (R out of reach): (messages, status of exit)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    msgs = []
    if fmi == 2:
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="NFPlant", instanceName="l")
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, n, st, cat, msg: msgs.append((cat.decode(), msg.decode())))
        s.instantiate(callbacks=cb)
    else:
        s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="NFPlant", instanceName="l")
        s.instantiate(logMessage=lambda env, st, cat, msg: msgs.append((cat.decode(), msg.decode())))
    st = setup(s)
    if fmi == 2:
        s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    (s.setReal if fmi == 2 else s.setFloat64)([vr["R"]], [0.8])
    ex = s._functions[f"fmi{fmi}ExitInitializationMode"](s.component)
    s.freeInstance()
    return st, msgs, ex


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_log_categories_a_master_enables_are_honoured(built, fmi):
    """Before, fmi2SetDebugLogging ignored its categories.  logAll: information; logStatusError:
    errors (on by default); an unknown category is an error naming the ones there are."""
    import ctypes

    path = built[("plant", fmi)]
    fn = f"fmi{fmi}SetDebugLogging"

    def cats(on, names):
        arr = (ctypes.c_char_p * max(len(names), 1))(*[n.encode() for n in names])
        return lambda s: s._functions[fn](s.component, on, len(names), arr)

    st, msgs, ex = _logged(path, fmi, lambda s: 0)                      # default: errors only
    assert ex == 3 and [c for c, _ in msgs] == ["logStatusError"] and "out of reach" in msgs[0][1]
    st, msgs, ex = _logged(path, fmi, cats(True, ["logAll"]))
    assert st == 0 and ex == 3 and {c for c, _ in msgs} == {"logAll", "logStatusError"}
    st, msgs, ex = _logged(path, fmi, cats(False, ["logStatusError"]))
    assert st == 0 and ex == 3 and msgs == []
    st, msgs, ex = _logged(path, fmi, cats(True, ["logEverything"]))
    assert st == 3 and any('unknown log category "logEverything"' in m for _, m in msgs)


def test_the_ssp_defines_every_connector_unit(tmp_path):
    """Before, the SSD's connectors referenced units it never defined.  Now ssd:Units defines each,
    with the base exponents of its Modelica string (parsed here), and the SSD validates against the
    SSP 1.0 schema (fmpy's copy)."""
    from fmpy.ssp.ssd import validate_tree

    from nfexp.prepare import pack
    from nfexp.fmu.interface import controller_spec, plant_spec
    from nfexp.fmu.ssp import NS, system_structure

    exp = experiment("headline", ["simulation.controller=sampled"])
    cspec = controller_spec(exp, pack(exp))
    pspec = plant_spec(exp, pack(exp))
    text = system_structure("loop", cspec, pspec)
    root = ET.fromstring(text)
    from lxml import etree
    validate_tree(etree.fromstring(text.encode()), "SystemStructureDescription.xsd")
    units = {u.get("name"): u for u in root.iter(f"{{{NS['ssc']}}}Unit")}
    used = {r.get("unit") for r in root.iter(f"{{{NS['ssc']}}}Real") if r.get("unit")}
    assert used and used <= set(units), used - set(units)
    for name, u in units.items():
        bu = u.find(f"{{{NS['ssc']}}}BaseUnit")
        assert {k: int(v) for k, v in bu.attrib.items()} == _modelica_exponents(name), name


# ----------------------------------------------------------------------------- documentation/index.html

def _doc(path) -> str:
    with zipfile.ZipFile(path) as zf:
        return zf.read("documentation/index.html").decode()


@pytest.mark.parametrize("key", KEYS)
def test_the_documentation_lists_every_variable_with_unit_and_meaning(built, key):
    from fmpy import read_model_description

    text = _doc(built[key])
    md = read_model_description(str(built[key]))
    rows = {m.group(1): m.group(0) for m in re.finditer(r"<tr><td><code>([^<]+)</code></td>.*?</tr>", text)}
    for v in md.modelVariables:
        row = rows.get(html.escape(v.name))
        assert row is not None, v.name
        if v.unit:
            assert f"<td>{html.escape(v.unit)}" in row, (v.name, v.unit)
        if v.description:
            assert html.escape(v.description) in row, v.name
    for words in ("Absolute joint angles", "u1 = tau1 - tau2", "in N/m", "F = 2 R lam"):
        assert words in text, words
    if key[0] == "controller":
        assert "<b>delay 0</b>" in text and "T = 0.001 s" in text and "integer multiple" in text
    else:
        assert "Model exchange" in text and "der(dq1)" in text


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_documentations_wiring_example_runs_the_loop(built, fmi, tmp_path, monkeypatch):
    """The example in the controller's documentation, run as written on the two FMUs: it closes the
    loop, and the force reaches the experiment's target (10 N/m) as nfexp run's sampled loop does."""
    import shutil

    text = _doc(built[("controller", fmi)])
    code = html.unescape(re.search(r"<pre>(.*?)</pre>", text, re.S).group(1))
    shutil.copyfile(built[("controller", fmi)], tmp_path / "NFController.fmu")
    shutil.copyfile(built[("plant", fmi)], tmp_path / "NFPlant.fmu")
    monkeypatch.chdir(tmp_path)
    env: dict = {}
    exec(compile(code, "index.html", "exec"), env)
    lam = (env["p"].getReal if fmi == 2 else env["p"].getFloat64)([env["vp"]["lam"]])[0]
    assert abs(lam - 10.0) < 0.1, lam


def test_an_export_with_its_documentation_is_byte_reproducible(tmp_path):
    from nfexp.fmu.export import export_fmu

    exp = experiment("headline", ["simulation.controller=sampled"])
    a = export_fmu(exp, "plant", tmp_path / "a.fmu", 3, platforms=("host",))
    b = export_fmu(exp, "plant", tmp_path / "b.fmu", 3, platforms=("host",))
    assert a.sha256 == b.sha256
    with zipfile.ZipFile(a.path) as zf:
        assert "documentation/index.html" in zf.namelist()
