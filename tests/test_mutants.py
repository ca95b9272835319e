"""Tests that kill the one-line mutants the rest of the suite let through (issue 13 §5).

Each test names the mutant it is aimed at; benchmarks/mutants.py applies every listed mutant to
a copy of the tree and runs the tests that target it.  Each checks against something independent
of the code under test: RK4's order of convergence, numpy's linear interpolation, the filter's
stationary variance, sin(0) = 0, a hand-written force metric, the documented run-id format,
the schema's documented bounds.
"""
from __future__ import annotations

import ctypes
import math
import os
import time
from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from conftest import experiment, packed

SAMPLED = ["simulation.controller=sampled"]


# ----------------------------------------------------------------------------- models


def test_rk4_is_fourth_order_under_time_varying_disturbance_torques():
    """models/plant.py RK4 stage 3 must see tau_d at t + dt/2 (mutant: td[2] there).

    The plant alone under a fast sine torque: halving dt must divide the error at T by about 16
    (RK4); a stage evaluated at the wrong time leaves a first- or second-order error."""
    from nfexp.models.plant import plant_rk4_step

    pl = packed("headline").plant
    u = (0.3, -0.1)
    w = 2.0 * math.pi * 5.0

    def torque(t):
        return np.array([2.0 * math.sin(w * t), -1.5 * math.cos(w * t)])

    def run(dt, T=0.2):
        xp = pl.xp0.copy()
        a, work, td = np.zeros(7), np.zeros((5, 4)), np.zeros((3, 2))
        for n in range(int(round(T / dt))):
            t = n * dt
            for k in range(3):
                td[k] = torque(t + 0.5 * k * dt)
            plant_rk4_step(t, dt, xp, *u, td, pl.P, pl.SEG, a, work)
        return xp

    ref = run(1.25e-4)
    e1 = np.max(np.abs(run(4e-3) - ref))
    e2 = np.max(np.abs(run(2e-3) - ref))
    assert e1 > 1e-12 and 10.0 < e1 / e2 < 24.0, (e1, e2, e1 / e2)


def test_noise_between_grid_points_is_linearly_interpolated():
    """models/disturbances.py: between grid points the noise is interpolated (mutant: the sample)."""
    from nfexp.layout import DISTURBANCE_KINDS, DISTURBANCE_TABLE, DISTURBANCE_TARGETS, DT
    from nfexp.models.disturbances import disturbance

    rng = np.random.default_rng(1)
    NOISE = rng.standard_normal((1, 40))
    DIST = np.zeros((1, len(DISTURBANCE_TABLE)))
    DIST[0, DT.kind] = DISTURBANCE_KINDS["torque_noise"]
    DIST[0, DT.target] = DISTURBANCE_TARGETS["joint2"]
    DIST[0, DT.t_end] = np.inf
    DIST[0, DT.amplitude] = 0.7
    noise_dt = 1e-3
    grid = np.arange(40) * noise_dt
    for t in rng.uniform(0.0, 0.038, 12):
        td1, td2, nl = disturbance(float(t), DIST, NOISE, noise_dt, 0.0)
        assert td1 == 0.0 and nl == 0.0
        assert td2 == pytest.approx(0.7 * np.interp(t, grid, NOISE[0]), rel=1e-12, abs=1e-15)


def test_band_limited_noise_is_stationary_from_its_first_sample():
    """models/disturbances.py: the filter starts in its stationary state (mutant: a 1-sample burn-in).

    Over many seeds the first sample's variance is the stationary one, 1; a filter started from
    rest gives a first sample near 0 for a narrow band."""
    from nfexp.models.disturbances import NoiseStream

    first = np.array([NoiseStream([s, 7], 2.0, 5e-4).take(1)[0] for s in range(300)])
    assert 0.8 < np.var(first) < 1.25, np.var(first)


def test_sine_force_phase_origin_is_force_t_start():
    """models/reference.py: lam_d = value + amplitude sin(2 pi f (t - t_start)) (mutant: sin(2 pi f t))."""
    from nfexp.layout import PC
    from nfexp.models.reference import force_ref

    P = packed("headline", ["reference.force.profile=sine", "reference.force.amplitude=3.0",
                            "reference.force.frequency=1.5", "reference.force.t_start=0.3"]).controller.P
    for t in (0.3, 0.4, 1.1, 2.0):
        want = P[PC.lam_d_value] + 3.0 * math.sin(2.0 * math.pi * 1.5 * (t - 0.3))
        assert force_ref(t, P) == pytest.approx(want, rel=1e-13, abs=1e-13)


# ----------------------------------------------------------------------------- divergence checks


def test_python_loop_stops_on_joint_2_speed_alone():
    """sim/loops.py: |dq2| > limits.speed is a divergence even with dq1 calm (mutant: dq2 dropped)."""
    from nfexp.layout import CO_N, DIVERGENCE, LIMITS, LM
    from nfexp.sim.loops import divergence

    LIM = np.full(len(LIMITS), 1e9)
    LIM[LM.speed] = 100.0
    yc = np.zeros(CO_N)
    assert divergence(np.array([0.1, 0.2, 0.0, 150.0]), 0.0, yc, LIM) == DIVERGENCE["speed"]
    assert divergence(np.array([0.1, 0.2, 150.0, 0.0]), 0.0, yc, LIM) == DIVERGENCE["speed"]
    assert divergence(np.array([0.1, 0.2, 99.0, -99.0]), 0.0, yc, LIM) == DIVERGENCE["none"]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    from nfexp.fmu.export import export_fmu

    d = tmp_path_factory.mktemp("mut")
    exp = experiment("headline", SAMPLED + ["controller.compensator.initial_weights=fit"])
    return {m: export_fmu(exp, m, d / f"{m}.fmu", 2, platforms=("host",)).path for m in ("controller", "plant")}


def _init(path, params):
    """Instantiate an FMU with fmpy, set ``params`` in initialisation mode; the log and the error, if any."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    log = []
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="m", fmiCallLogger=None)
    s.instantiate(loggingOn=True, callbacks=None)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr[k] for k in params], list(params.values()))
    try:
        s.exitInitializationMode()
        err = None
    except Exception as ex:   # fmpy raises on an fmi2Error status
        err = str(ex)
    finally:
        s.freeInstance()
    return err


def test_plant_fmu_stops_on_joint_2_speed_alone(fmus):
    """fmu/plant.c: |dq2| > max_speed fails the plant even with dq1 calm (mutant: dq2 dropped)."""
    assert _init(fmus["plant"], {"dq1_0": 0.0, "dq2_0": 5.0, "max_speed": 1.0}) is not None
    assert _init(fmus["plant"], {"dq1_0": 5.0, "dq2_0": 0.0, "max_speed": 1.0}) is not None
    assert _init(fmus["plant"], {"dq1_0": 0.5, "dq2_0": -0.5, "max_speed": 1.0}) is None


def test_controller_fmu_stops_on_the_weight_norm(fmus):
    """fmu/controller.c: ||W|| > max_weights fails the controller (mutant: the check disabled).

    The rule base fitted offline has ||W|| > 0.1 (computed here from the experiment's z0)."""
    from nfexp.prepare import pack

    ctl = pack(experiment("headline", SAMPLED + ["controller.compensator.initial_weights=fit"])).controller
    w = float(np.linalg.norm(ctl.z0[:ctl.n_rules]))
    assert w > 0.1
    assert _init(fmus["controller"], {"max_weights": 0.5 * w}) is not None
    assert _init(fmus["controller"], {"max_weights": 2.0 * w}) is None


# ----------------------------------------------------------------------------- loops and co-simulation


def test_multi_rate_cosim_equals_sampled_run_with_controller_dt_4_dt(tmp_path):
    """sim/loops.py: the rule base advances by T dz per tick, T = controller_dt (mutant: dt dz).

    The master's Python sides step the rule base on their own (h = T); with controller_dt = 4 dt
    the sampled loop must give the same rule base and signals at every communication point."""
    from nfexp.fmu.cosim import cosimulate
    from nfexp.sim import simulate

    res = experiment("headline-cosim", ["simulation.controller_dt=0.004", "simulation.t_end=0.4",
                                        "output.rulebase_every=4"])
    ref = simulate(res)
    got = cosimulate(res, "python", "python", folder=tmp_path)
    assert ref.status == got.status == "ok"
    rb_ref, rb = ref.rulebase.to_numpy(), got.rulebase.to_numpy()
    assert rb.shape == rb_ref.shape and np.abs(rb_ref[-1, 1:] - rb_ref[0, 1:]).max() > 1e-6   # it learnt
    assert np.array_equal(rb, rb_ref)
    assert np.array_equal(got.signals.to_numpy(), ref.signals.to_numpy()[::4], equal_nan=True)


def test_plant_fmu_substeps_see_a_payload_inside_a_communication_step(tmp_path):
    """fmu/plant.c: each RK4 sub-step is evaluated at its own time (mutant: all at the step's t).

    controller_dt = 4 dt and a payload picked up at 0.0105 s, inside a communication step: the
    plant FMU's sub-steps must switch a1..a7 where the sampled loop does."""
    from nfexp.fmu.cosim import cosimulate
    from nfexp.sim import simulate

    res = experiment("headline-disturbed", SAMPLED + ["simulation.controller_dt=0.004", "simulation.t_end=0.05",
                                                     "disturbances=[{type: payload, t: 0.0105, mass: 0.4}]"])
    ref = simulate(res)
    got = cosimulate(res, "python", "fmu", folder=tmp_path)
    assert ref.status == got.status == "ok"
    assert np.array_equal(got.signals.to_numpy(), ref.signals.to_numpy()[::4], equal_nan=True)


# ----------------------------------------------------------------------------- packing


def test_plant_segments_are_in_time_order_whatever_the_list_order():
    """build/pack.py: changes are applied in time order (mutant: sorted by list position only).

    A parameter change at 0.5 s listed before a payload at 0.2 s: the segment table switches at
    0.2 s to the payload's a1..a7, then at 0.5 s to those scaled."""
    from nfexp.prepare.pack import plant_segments
    from nfexp.models.lumped import with_payload

    exp = experiment("headline", ["disturbances=[{type: parameter_change, t: 0.5, scale: {a4: 2.0}},"
                                  " {type: payload, t: 0.2, mass: 0.3}]"])
    SEG = plant_segments(exp)
    pl = exp.plant
    a0 = list(pl.lumped())
    a1 = with_payload(a0, 0.3, pl.l1, pl.l2, pl.g)
    a2 = list(a1)
    a2[3] *= 2.0
    assert SEG[:, 0].tolist() == [-np.inf, 0.2, 0.5]
    np.testing.assert_allclose(SEG[:, 1:], np.array([a0, a1, a2]), rtol=1e-15)


def test_noise_streams_of_two_joints_differ():
    """build/pack.py: a noise stream's key holds its target (mutant: [seed, kind] only)."""
    from nfexp.prepare.pack import pack_disturbances

    exp = experiment("headline", ["disturbances=[{type: torque_noise, joint: 1, rms: 0.2},"
                                  " {type: torque_noise, joint: 2, rms: 0.2}]"])
    s1, s2 = pack_disturbances(exp).streams
    assert not np.array_equal(s1.take(50), s2.take(50))


def test_controller_every_rounds_a_period_that_is_not_exact_in_binary():
    """build/pack.py: controller_dt / dt = 3e-4 / 1e-4 = 2.9999999999999996 is 3 ticks (mutant: int())."""
    assert 3e-4 / 1e-4 < 3.0
    pk = packed("headline-cosim", ["simulation.dt=0.0001", "simulation.controller_dt=0.0003", "simulation.t_end=0.01"])
    assert pk.ctrl_every == 3


# ----------------------------------------------------------------------------- metrics


def test_force_metrics_normalise_by_rms_and_max_of_a_varying_lam_d():
    """runs/metrics.py: force_err_rms_pct = 100 rms(err)/rms(lam_d), _max_pct = 100 max|err|/max|lam_d|,
    with lam_d varying over the window (mutants: one normaliser put for the other)."""
    import pandas as pd

    from nfexp.layout import signal_names
    from nfexp.runs.metrics import compute_metrics

    t = np.linspace(0.0, 4.0, 4001)
    cols = signal_names(0)
    df = pd.DataFrame(np.zeros((t.size, len(cols))), columns=cols)
    df["t"] = t
    lam_d = 10.0 + 6.0 * np.sin(2.0 * math.pi * 0.7 * t)
    err = 0.3 * np.cos(2.0 * math.pi * 1.3 * t) + 0.05
    df["lam_d"], df["lam_err"] = lam_d, err
    df["lam"] = lam_d - err
    m = compute_metrics(df, 1.0, 2.0)
    w = t >= 2.0
    assert m["force_err_rms_pct"] == pytest.approx(
        100.0 * np.sqrt(np.mean(err[w] ** 2)) / np.sqrt(np.mean(lam_d[w] ** 2)), rel=1e-9)
    assert m["force_err_max_pct"] == pytest.approx(100.0 * np.max(np.abs(err[w])) / np.max(np.abs(lam_d[w])), rel=1e-9)


# ----------------------------------------------------------------------------- studies


def test_run_id_is_16_hex_digits():
    """studies/plan.py: the documented run id, 16 hex digits of a sha256 (mutant: another length)."""
    from nfexp.studies.plan import run_id

    rid = run_id(experiment("headline"))
    assert len(rid) == 16 and int(rid, 16) >= 0
    assert rid != run_id(experiment("headline", ["controller.gains.K_F=0.9"]))


def test_a_pid_started_after_the_run_is_another_process():
    """studies/store.py: a live pid that started after the run's start is a reused pid (mutant: ignored)."""
    from nfexp.studies.store import pid_alive

    me = os.getpid()
    long_ago = (datetime.now(timezone.utc) - timedelta(days=3)).isoformat()
    assert pid_alive(me, None)
    assert pid_alive(me, datetime.now(timezone.utc).isoformat())     # started before "now": ours
    assert not pid_alive(me, long_ago)                               # this process is younger


def test_a_run_of_another_host_is_stale_after_stale_after(tmp_path):
    """studies/store.py: a running record of another host whose folder is older than stale_after is
    stale, a fresh one live (mutant: the age test)."""
    import json

    from nfexp.studies.store import Attempt, state_of

    f = tmp_path / "run"
    f.mkdir()
    rec = {"status": "running", "host": "not-" + os.uname().nodename, "pid": 1,
           "started_utc": (datetime.now(timezone.utc) - timedelta(hours=2)).isoformat()}
    (f / "run.json").write_text(json.dumps(rec))
    old = time.time() - 7200.0
    os.utime(f / "run.json", (old, old))
    assert state_of(Attempt(f, 1, rec), stale_after=600.0) == "stale"
    assert state_of(Attempt(f, 1, rec), stale_after=3 * 3600.0) == "live"


def test_the_last_finished_attempt_is_the_one_taken(tmp_path):
    """studies/store.py: with two finished attempts, the last (mutant: the first)."""
    import json

    from nfexp.studies.store import StudyFolder

    store = StudyFolder(tmp_path, "sweep")
    parent = tmp_path / "runs" / "x"
    for name in ("abc", "abc-2", "abc-3"):
        (parent / name).mkdir(parents=True)
    for name, st in (("abc", "ok"), ("abc-2", "ok"), ("abc-3", "interrupted")):
        (parent / name / "run.json").write_text(json.dumps({"status": st}))
    att, states = store.finished("x", "abc")
    assert att is not None and att.folder.name == "abc-2" and states == ["finished", "finished", "interrupted"]


# ----------------------------------------------------------------------------- schema bounds


@pytest.mark.parametrize("setting,value,says", [
    ("reference.path.accel_fraction", "0.55", "less than or equal to 0.5"),
    ("controller.compensator.subsystems", "[{target: g1, output: 1, inputs: [{signal: e, n: 16}, {signal: de}]}]",
     "less than or equal to 15"),
    ("simulation.controller_dt", "0.0025", "whole multiple of dt"),
])
def test_schema_bounds_are_enforced(setting, value, says):
    """config/schema.py: accel_fraction <= 0.5, n <= 15, controller_dt a whole multiple of dt (mutants: dropped)."""
    from nfexp.config import load_experiment
    from nfexp.config.errors import ConfigError

    from conftest import EXPERIMENTS

    with pytest.raises(ConfigError) as ei:
        load_experiment(EXPERIMENTS / "headline.yaml", sets=[f"{setting}={value}", *SAMPLED])
    assert says in str(ei.value), str(ei.value)
    # the bound itself is allowed
    ok = {"reference.path.accel_fraction": "0.5", "simulation.controller_dt": "0.003",
          "controller.compensator.subsystems": value.replace("n: 16", "n: 15")}[setting]
    load_experiment(EXPERIMENTS / "headline.yaml", sets=[f"{setting}={ok}", *SAMPLED])


# ----------------------------------------------------------------------------- the runner's list


def test_every_listed_mutant_still_applies_and_names_existing_tests():
    """benchmarks/mutants.py's list stays true to the tree: each mutant's original text occurs exactly
    once in its file (a refactoring that moves it would otherwise drop the mutant from the kill rate
    unseen: the W_norm check's did when the limits became nfexp.layout.LIMITS), and every test it names
    is defined in the named test file."""
    import ast
    import importlib.util
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("nfexp_mutants", root / "benchmarks" / "mutants.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod                      # its dataclass looks its module up there
    spec.loader.exec_module(mod)
    assert len(mod.MUTANTS) >= 20
    defined = {}
    for m in mod.MUTANTS:
        assert (root / m.file).read_text().count(m.original) == 1, (m.id, m.file, m.original)
        assert m.original != m.mutated, m.id
        for t in m.tests:
            path, name = t.split("::")
            if path not in defined:
                tree = ast.parse((root / path).read_text())
                defined[path] = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
            assert name in defined[path], (m.id, t)
