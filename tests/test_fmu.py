"""The FMUs: XML validity, the C functions against the Python models, FMI behaviour, rebuilds, SSP.

The C controller and plant (fmu/) are an independent transcription of nfexp.models; they are
compared with the Python functions on the golden vectors of tests/golden and on random plant
states, and the FMUs are checked by two validators (fmpy, fmu-manipulation-toolbox).
"""
from __future__ import annotations

import ctypes
import json
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import EXPERIMENTS, experiment

GOLDEN = json.loads((Path(__file__).parent / "golden" / "controller_vectors.json").read_text())
CASES = [(key, i) for key, g in GOLDEN.items() for i in range(len(g["cases"]))]
ROUND_OFF = 1e-13


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """Our FMUs of the headline experiment (sampled): (model, fmi) -> (fmu path, unzipped build dir);
    "held": the controller of headline-cosim (exported with delay 1)."""
    from nfexp.fmu.export import export_fmu

    d = tmp_path_factory.mktemp("fmus")
    exp = experiment("headline", ["simulation.controller=sampled"])
    out = {}
    for model in ("controller", "plant"):
        for v in (2, 3):
            e = export_fmu(exp, model, d / f"{model}{v}.fmu", v, build_dir=d / f"{model}{v}")
            out[(model, v)] = (e.path, d / f"{model}{v}")
    held = experiment("headline-cosim")     # the controller exported with delay 1 (outputs held)
    for v in (2, 3):
        out[("held", v)] = (export_fmu(held, "controller", d / f"held{v}.fmu", v).path, None)
    return out


def _lib(build: Path, fmi: int, ident: str) -> ctypes.CDLL:
    """The model's C functions (nfexp_controller_*, nfexp_plant_*) from the FMU's sources/, compiled
    with the FMU's flags and -DNFEXP_EXPORT_HELPERS (the FMU itself exports only fmi2* / fmi3*)."""
    from nfexp.fmu.compile import compile_library

    out = build / "helpers" / f"{ident}-fmi{fmi}.so"
    if not out.exists():
        compile_library(build / "sources", ["controller.c" if ident == "NFController" else "plant.c"], out,
                        extra=("-DNFEXP_EXPORT_HELPERS",))
    return ctypes.CDLL(str(out))


# ----------------------------------------------------------------------------- validators


@pytest.mark.parametrize("model", ["controller", "held", "plant"])
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmpy_validate_finds_no_problem(fmus, model, fmi):
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(fmus[(model, fmi)][0]))
    assert problems == [], problems


@pytest.mark.parametrize("model", ["controller", "held", "plant"])
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmutool_check_passes(fmus, model, fmi):
    exe = shutil.which("fmutool")
    assert exe is not None, "fmutool missing: pip install fmu-manipulation-toolbox (the test extra)"
    res = subprocess.run([exe, "-input", str(fmus[(model, fmi)][0]), "-check"], capture_output=True, text=True,
                         timeout=120)
    text = res.stdout + res.stderr
    assert res.returncode == 0, text
    assert f"compliant with FMI-{fmi}.0" in text and "No semantic error" in text, text
    assert "ERROR" not in text, text


def test_fmu_contents_and_generated_header(fmus):
    """Sources travel inside (FMI 3 with buildDescription.xml); the header is generated from the layout."""
    from nfexp.layout import CONTROLLER_PARAMS, CO_N

    with zipfile.ZipFile(fmus[("controller", 3)][0]) as zf:
        names = set(zf.namelist())
        header = zf.read("sources/nfexp_layout.h").decode()
        config = zf.read("sources/config.h").decode()
    assert {"modelDescription.xml", "sources/buildDescription.xml", "sources/controller.c", "sources/fmi3.c",
            "sources/config.h", "sources/nfexp_layout.h", "binaries/x86_64-linux/NFController.so"} <= names
    for i, v in enumerate(CONTROLLER_PARAMS):
        assert f"PC_{v.name} = {i}," in header
    assert f"CO_N = {CO_N}" in header and "#define N_RULES 54" in config and "#define N_SUB 6" in config
    tracked = subprocess.run(["git", "ls-files", "fmu"], cwd=EXPERIMENTS.parent, capture_output=True, text=True).stdout
    assert "config.h" not in tracked and "nfexp_layout.h" not in tracked


def test_model_structure_declares_the_real_dependencies():
    """Each declared dependency set is what perturbing one input at a time changes in the Python models."""
    from nfexp.fmu.interface import CONTROLLER_DEPENDS, GHAT_DEPENDS, PLANT_DEPENDS
    from nfexp.layout import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, PLANT_INPUTS, PLANT_OUTPUTS, PO
    from nfexp.models.controller import controller_outputs
    from nfexp.models.plant import plant_outputs, plant_segment, plant_solve
    from nfexp.sim.loops import workspace

    pk = experiment("headline", ["controller.compensator.initial_weights=fit"])
    from nfexp.prepare import pack

    pk = pack(pk)
    ctl, pl = pk.controller, pk.plant
    rng = np.random.default_rng(3)
    _, Rw, y0, _, _, _ = workspace(ctl.n_rules, ctl.n_sub, 4 + ctl.z0.size)
    y1 = y0.copy()
    for _ in range(3):
        x = np.array([1.2, -0.3, 0.4, 0.1, 9.0]) + 0.1 * rng.standard_normal(5)
        t = float(rng.uniform(1.0, 7.0))
        controller_outputs(t, *x, ctl.z0, ctl.P, ctl.NF, Rw, y0)
        seen = {n: set() for n in list(CONTROLLER_OUTPUTS.names) + [f"ghat_{k + 1}" for k in range(ctl.n_sub)]}
        for i, inp in enumerate(CONTROLLER_INPUTS.names):
            xp = x.copy()
            xp[i] += 1e-3
            controller_outputs(t, *xp, ctl.z0, ctl.P, ctl.NF, Rw, y1)
            for j, n in enumerate(seen):
                if y1[j] != y0[j]:
                    seen[n].add(inp)
        for n, s in seen.items():
            want = GHAT_DEPENDS if n.startswith("ghat_") else CONTROLLER_DEPENDS[n]
            assert s == set(want), (n, s, want)
    a = np.zeros(7)
    plant_segment(0.0, pl.SEG, a)
    yp0, yp1 = np.zeros(len(PLANT_OUTPUTS)), np.zeros(len(PLANT_OUTPUTS))
    xs = pl.xp0 + np.array([0.0, 0.0, 0.3, 0.3])
    u = np.array([0.5, 0.2, 0.1, -0.1])
    plant_outputs(xs, pl.P, *plant_solve(a, pl.P, *xs, *u, 0.0, 0.0), yp0)
    seen = {n: set() for n in PLANT_OUTPUTS.names}
    for i, inp in enumerate(PLANT_INPUTS.names):
        up = u.copy()
        up[i] += 1e-3
        plant_outputs(xs, pl.P, *plant_solve(a, pl.P, *xs, *up, 0.0, 0.0), yp1)
        for j, n in enumerate(seen):
            if yp1[j] != yp0[j]:
                seen[n].add(inp)
    assert seen == {n: set(v) for n, v in PLANT_DEPENDS.items()}
    assert PO.lam >= 0


# ----------------------------------------------------------------------------- C against Python


def _c_arrays(lib):
    dp = ctypes.POINTER(ctypes.c_double)
    lp = ctypes.POINTER(ctypes.c_int64)
    lib.nfexp_controller_outputs.argtypes = [ctypes.c_double] * 6 + [dp, dp, lp, ctypes.c_int, dp, ctypes.c_int, dp]
    lib.nfexp_controller_derivative.argtypes = [dp, dp, lp, ctypes.c_int, dp, ctypes.c_int, dp, dp]
    return dp, lp


def _p(a, t=ctypes.c_double):
    return a.ctypes.data_as(ctypes.POINTER(t))


@pytest.mark.parametrize("key,i", CASES, ids=[f"{k}-{i}" for k, i in CASES])
def test_c_controller_equals_python_on_golden_vectors(fmus, key, i):
    from nfexp.prepare import pack
    from nfexp.config import load_experiment
    from nfexp.layout import CO_N
    from nfexp.models.controller import controller_derivative, controller_outputs
    from nfexp.sim.loops import workspace

    lib = _lib(fmus[("controller", 2)][1], 2, "NFController")
    _c_arrays(lib)
    g = GOLDEN[key]
    c = g["cases"][i]
    ctl = pack(load_experiment(text=yaml.safe_dump(g["config"]))).controller
    W, C, R = np.array(c["W"]), np.array(c["C"]), np.array(c["R"])
    z = np.concatenate([W, C[:, 0], C[:, 1], R[:, 0], R[:, 1]])
    NR, n_sub = len(W), ctl.n_sub
    _, Rw, y, _, _, _ = workspace(NR, n_sub, 4 + z.size)
    Rw_c, y_c = Rw.copy(), y.copy()
    args = (c["t"], *c["q"], *c["dq"], c["lam_meas"])
    controller_outputs(*args, z, ctl.P, ctl.NF, Rw, y)
    dz = np.zeros_like(z)
    controller_derivative(z, ctl.P, ctl.NF, Rw, y, dz)
    NF = np.ascontiguousarray(ctl.NF, dtype=np.int64)
    lib.nfexp_controller_outputs(*args, _p(z), _p(ctl.P), _p(NF, ctypes.c_int64), n_sub, _p(Rw_c), Rw.shape[1], _p(y_c))
    dz_c = np.zeros_like(z)
    lib.nfexp_controller_derivative(_p(z), _p(ctl.P), _p(NF, ctypes.c_int64), n_sub, _p(Rw_c), Rw.shape[1], _p(y_c),
                                    _p(dz_c))
    n = CO_N + n_sub
    for a, b in ((y_c[:n], y[:n]), (dz_c, dz), (Rw_c, Rw)):
        scale = max(np.abs(b).max(), 1e-300)
        assert np.max(np.abs(a - b)) <= ROUND_OFF * scale, np.max(np.abs(a - b)) / scale
    assert np.abs(y[:n]).max() > 0


def test_regressor_model_structure_covers_the_real_dependencies():
    """The regressor law reads q2 and dq2 as well (f_hat = Y a_hat, issue 19): what perturbing one input
    at a time changes is declared (equal for f_hat and u, a superset for each ghat_k)."""
    from nfexp.prepare import pack
    from nfexp.fmu.interface import controller_depends
    from nfexp.layout import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS
    from nfexp.models.controller import controller_outputs
    from nfexp.sim.loops import workspace

    ctl = pack(experiment("regressor", ["controller.regressor.initial=nominal"])).controller
    deps, ghat = controller_depends("regressor")
    _, Rw, y0, _, _, _ = workspace(ctl.n_rules, ctl.n_sub, 4 + ctl.z0.size)
    y1 = y0.copy()
    x = np.array([1.2, -0.3, 0.4, 0.1, 9.0])
    controller_outputs(3.0, *x, ctl.z0, ctl.P, ctl.NF, Rw, y0)
    seen = {n: set() for n in list(CONTROLLER_OUTPUTS.names) + [f"ghat_{k + 1}" for k in range(ctl.n_sub)]}
    for i, inp in enumerate(CONTROLLER_INPUTS.names):
        xp = x.copy()
        xp[i] += 1e-3
        controller_outputs(3.0, *xp, ctl.z0, ctl.P, ctl.NF, Rw, y1)
        for j, n in enumerate(seen):
            if y1[j] != y0[j]:
                seen[n].add(inp)
    for n, s in seen.items():
        if n.startswith("ghat_"):
            assert s <= ghat and s, (n, s)
        else:
            assert s == deps[n], (n, s, deps[n])
    assert seen["uc1"] == {"q1", "q2", "dq1", "dq2"}


def test_approach_model_structure_covers_the_real_dependencies():
    """With a gap the approach phase is on top (issue 18 §2): what perturbing one input changes at a tick
    (the outputs, the contact detection, the law again when it changed), over the approach and the contact
    phase, is what controller_depends(approach=True) declares: u and its force part read dq2 too (the
    radial rate), the phase output the measured force (the detection, here with its debounce elapsed)."""
    from nfexp.prepare import pack
    from nfexp.fmu.interface import controller_depends
    from nfexp.layout import CO, CONTROLLER_INPUTS, PC
    from nfexp.models.controller import controller_outputs
    from nfexp.sim.loops import approach_detect, approach_law, approach_start, workspace

    ctl = pack(experiment("contact-approach")).controller
    deps, _ = controller_depends("neuro_fuzzy", approach=True)
    _, Rw, y, _, _, _ = workspace(ctl.n_rules, ctl.n_sub, 4 + ctl.z0.size)
    P0 = ctl.P.copy()
    x = np.array([1.2, -0.3, 0.4, 0.1, P0[PC.contact_threshold] - 5e-4])   # just below the threshold
    approach_start(x[:4], P0)
    names = ("u1", "u2", "uf1", "uf2", "phase")

    def tick(x, phase):
        P = P0.copy()
        P[PC.ap_phase], P[PC.ap_timer], P[PC.ap_ell], P[PC.ap_t_contact] = phase, 1.0, 0.3, 0.1
        controller_outputs(0.2, *x, ctl.z0, P, ctl.NF, Rw, y)
        approach_law(0.2, *x[:4], P, y)
        if approach_detect(0.2, 1e-3, x[:4], P, y):
            controller_outputs(0.2, *x, ctl.z0, P, ctl.NF, Rw, y)
            approach_law(0.2, *x[:4], P, y)
        return np.array([y[CO[n]] for n in names])

    seen = {n: set() for n in names}
    for phase in (0.0, 1.0):
        y0 = tick(x, phase)
        for i, inp in enumerate(CONTROLLER_INPUTS.names):
            xp = x.copy()
            xp[i] += 1e-3
            for n, a, b in zip(names, tick(xp, phase), y0):
                if a != b:
                    seen[n].add(inp)
    assert seen == {n: deps[n] for n in names}


def test_c_plant_equals_python_on_random_states(fmus):
    from nfexp.prepare import pack
    from nfexp.layout import PLANT_OUTPUTS
    from nfexp.models.plant import plant_outputs, plant_rk4_step, plant_segment, plant_solve

    lib = _lib(fmus[("plant", 3)][1], 3, "NFPlant")
    dp = ctypes.POINTER(ctypes.c_double)
    lib.nfexp_plant_solve.argtypes = [dp, dp] + [ctypes.c_double] * 10 + [dp]
    lib.nfexp_plant_outputs.argtypes = [dp, dp] + [ctypes.c_double] * 4 + [dp]
    lib.nfexp_plant_rk4_step.argtypes = [ctypes.c_double, ctypes.c_double, dp, ctypes.c_double, ctypes.c_double, dp,
                                         dp, dp, ctypes.c_int, dp]
    lib.nfexp_plant_segment.argtypes = [ctypes.c_double, dp, ctypes.c_int, dp]
    pl = pack(experiment("headline-disturbed")).plant
    SEG = np.ascontiguousarray(pl.SEG)
    rng = np.random.default_rng(7)
    for _ in range(20):
        t = float(rng.uniform(0, 10))
        xp = pl.xp0 + rng.normal(0, 0.3, 4)
        u = rng.normal(0, 2.0, 2)
        td = rng.normal(0, 0.5, (3, 2))
        a, a_c = np.zeros(7), np.zeros(7)
        plant_segment(t, SEG, a)
        lib.nfexp_plant_segment(t, _p(SEG), SEG.shape[0], _p(a_c))
        assert np.array_equal(a, a_c)
        s = plant_solve(a, pl.P, *xp, *u, *td[0], 0.0, 0.0)
        s_c = np.zeros(4)
        lib.nfexp_plant_solve(_p(a), _p(pl.P), *xp, *u, *td[0], 0.0, 0.0, _p(s_c))
        np.testing.assert_allclose(s_c, s, rtol=ROUND_OFF, atol=ROUND_OFF * np.abs(s).max())
        yp, yp_c = np.zeros(len(PLANT_OUTPUTS)), np.zeros(len(PLANT_OUTPUTS))
        plant_outputs(xp, pl.P, *s, yp)
        lib.nfexp_plant_outputs(_p(xp), _p(pl.P), *s, _p(yp_c))
        np.testing.assert_allclose(yp_c, yp, rtol=ROUND_OFF, atol=ROUND_OFF * np.abs(yp).max())
        x1, x1_c = xp.copy(), xp.copy()
        plant_rk4_step(t, 1e-3, x1, *u, td, pl.P, SEG, a, np.zeros((5, 4)))
        td_c = np.ascontiguousarray(td)
        lib.nfexp_plant_rk4_step(t, 1e-3, _p(x1_c), *u, _p(td_c), _p(pl.P), _p(SEG), SEG.shape[0], _p(a_c))
        np.testing.assert_allclose(x1_c, x1, rtol=ROUND_OFF, atol=ROUND_OFF)
        assert np.max(np.abs(x1 - xp)) > 0


CONTACTS = {   # (name, --set overrides): issue 18's contact models the C plant mirrors
    "linear": ["constraint.contact=compliant", "constraint.compliant.damping=150"],
    "linear+friction": ["constraint.contact=compliant", "constraint.compliant.damping=150",
                        "constraint.friction.mu=0.3", "constraint.friction.viscous=2.0"],
    "hunt_crossley": ["constraint.contact=compliant", "constraint.compliant.law=hunt_crossley",
                      "constraint.compliant.stiffness=3e6", "constraint.compliant.dissipation=0.4",
                      "constraint.compliant.exponent=1.5"],
    "hunt_crossley+friction": ["constraint.contact=compliant", "constraint.compliant.law=hunt_crossley",
                               "constraint.compliant.stiffness=3e6", "constraint.compliant.dissipation=0.4",
                               "constraint.friction.mu=0.2", "constraint.friction.v_stick=0.01"],
    "rigid+friction": ["constraint.friction.mu=0.2", "constraint.friction.viscous=1.0"],
}


@pytest.mark.parametrize("name", sorted(CONTACTS))
def test_c_plant_contact_and_friction_equal_python_bit_for_bit(fmus, name):
    """Issue 18 §4: tangent_jacobian, normal_force, the compliant and the frictional solve (with a lam
    feedthrough D) and the plant step with contact sub-steps, C against Python on random states around
    the surface (in and out of contact, sliding both ways); bit for bit, as the same operation order gives."""
    from nfexp.prepare import pack
    from nfexp.fmu.interface import plant_torque_rows
    from nfexp.layout import PP
    from nfexp.models.disturbances import disturbance
    from nfexp.models.plant import normal_force, plant_segment, plant_solve, plant_step, tangent_jacobian

    lib = _lib(fmus[("plant", 3)][1], 3, "NFPlant")
    dp = ctypes.POINTER(ctypes.c_double)
    lib.nfexp_plant_solve.argtypes = [dp, dp] + [ctypes.c_double] * 10 + [dp]
    lib.nfexp_plant_normal_force.argtypes = [dp, ctypes.c_double, ctypes.c_double]
    lib.nfexp_plant_normal_force.restype = ctypes.c_double
    lib.nfexp_plant_tangent_jacobian.argtypes = [ctypes.c_double] * 4 + [dp] * 3
    lib.nfexp_plant_step.argtypes = [ctypes.c_double, ctypes.c_double, dp, ctypes.c_double, ctypes.c_double, dp, dp,
                                     ctypes.c_int, dp, dp, ctypes.c_int, dp]
    pk = pack(experiment("headline-disturbed", CONTACTS[name] + ["constraint.compliant.substeps=3"]))
    pl = pk.plant
    P = pl.P
    SEG = np.ascontiguousarray(pl.SEG)
    D = np.ascontiguousarray(pk.disturbances.DIST[plant_torque_rows(pk.disturbances.DIST)])
    rng = np.random.default_rng(18)
    seen = {"in": 0, "out": 0, "slide+": 0, "slide-": 0}
    for _ in range(40):
        t = float(rng.uniform(3.5, 5.5))                    # around the torque step (4 s) and the payload (5 s)
        xp = pl.xp0 + rng.normal(0, 0.004, 4) * np.array([1.0, 1.0, 200.0, 200.0])
        u = rng.normal(0, 2.0, 2)
        Dl = rng.normal(0, 0.3, 2) * rng.integers(0, 2)
        T = np.zeros(3)
        lib.nfexp_plant_tangent_jacobian(*xp[:2], P[PP.l1], P[PP.l2], _p(T[0:]), _p(T[1:]), _p(T[2:]))
        assert np.array_equal(T, tangent_jacobian(xp[0], xp[1], P[PP.l1], P[PP.l2]))
        pen, dpen = P[PP.R] - T[2], float(rng.normal(0, 0.05))
        assert lib.nfexp_plant_normal_force(_p(P), pen, dpen) == normal_force(P, pen, dpen)
        seen["in" if pen > 0 else "out"] += 1
        vt = T[0] * xp[2] + T[1] * xp[3]
        seen["slide+" if vt > 0 else "slide-"] += 1
        a = np.zeros(7)
        plant_segment(t, SEG, a)
        td = rng.normal(0, 0.5, 2)
        s = np.array(plant_solve(a, P, *xp, *u, *td, *Dl))
        s_c = np.zeros(4)
        lib.nfexp_plant_solve(_p(a), _p(P), *xp, *u, *td, *Dl, _p(s_c))
        assert np.array_equal(s_c, s), (s_c, s)
        x1, x1_c = xp.copy(), xp.copy()
        tdh = np.ascontiguousarray(rng.normal(0, 0.2, 2))
        tds = np.array([[e + h for e, h in zip(disturbance(t + 0.5 * k * 1e-3, D, np.zeros((0, 1)), 1.0, 0.0)[:2],
                                                tdh)] for k in range(3)])
        plant_step(t, 1e-3, x1, *u, tds, P, SEG, a, np.zeros((5, 4)), D, np.zeros((0, 1)), 1.0, 0.0, *tdh)
        lib.nfexp_plant_step(t, 1e-3, _p(x1_c), *u, _p(P), _p(SEG), SEG.shape[0], _p(np.zeros(7)), _p(D),
                             D.shape[0], _p(tdh))
        assert np.array_equal(x1_c, x1), (x1_c, x1)
        assert np.max(np.abs(x1 - xp)) > 0
    assert min(seen.values()) > 0, seen


# ----------------------------------------------------------------------------- FMI behaviour


_UNZIPPED: dict = {}


def _drive_controller(fmu_path, params=None, slave=None, name="c"):
    """A controller FMU initialised with ``params``: (slave, input value references, u1's, []).

    Every instance of one FMU file comes from one unzipped copy, so they share one loaded binary
    (global state in it would show)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    if slave is None:
        unzip = _UNZIPPED.setdefault(str(fmu_path), extract(str(fmu_path)))
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    if params:
        slave.setReal([vr[k] for k in params], list(params.values()))
    slave.exitInitializationMode()
    ins = [vr[n] for n in ("q1", "q2", "dq1", "dq2", "lam")]
    return slave, ins, vr["u1"], []


def _run_open_loop(slaves, inputs, h):
    """Interleave the slaves step by step on the same inputs: u1 of each at each step."""
    res = [[] for _ in slaves]
    for k, x in enumerate(inputs):
        for j, (s, ins, vu, _) in enumerate(slaves):
            s.setReal(ins, list(x))
            res[j].append(s.getReal([vu])[0])
            s.doStep(k * h, h)
    return [np.array(r) for r in res]


@pytest.fixture(scope="module")
def recorded_inputs():
    """Measured inputs q, dq, lam_meas of a short sampled headline run (1 s)."""
    from conftest import run

    r = run("headline", ["simulation.controller=sampled", "simulation.t_end=1.0"])
    return r.signals[["q1", "q2", "dq1", "dq2", "lam_meas"]].to_numpy()


def test_two_instances_are_independent_and_reset_reproduces(fmus, recorded_inputs):
    fmu = fmus[("controller", 2)][0]
    h = 1e-3
    a = _drive_controller(fmu, {"K_F": 0.5}, name="a")
    b = _drive_controller(fmu, {"K_F": 0.9, "K_D1": 10.0}, name="b")
    ua, ub = _run_open_loop([a, b], recorded_inputs, h)
    a_alone = _drive_controller(fmu, {"K_F": 0.5}, name="a2")
    (ua2,) = _run_open_loop([a_alone], recorded_inputs, h)
    b_alone = _drive_controller(fmu, {"K_F": 0.9, "K_D1": 10.0}, name="b2")
    (ub2,) = _run_open_loop([b_alone], recorded_inputs, h)
    assert np.array_equal(ua, ua2) and np.array_equal(ub, ub2)
    assert np.max(np.abs(ua - ub)) > 1e-3
    # reset, initialise again with the same parameters: the same run
    s = a_alone[0]
    s.reset()
    again = _drive_controller(fmu, {"K_F": 0.5}, slave=s)
    (ua3,) = _run_open_loop([again], recorded_inputs, h)
    assert np.array_equal(ua3, ua2)
    # and the Python controller with those gains gives the same u (open loop, same semantics)
    from nfexp.prepare import pack
    from nfexp.fmu.sides import PyController

    pc = PyController(pack(experiment("headline", ["simulation.controller=sampled", "controller.gains.K_F=0.5"])))
    u_py = []
    for k, x in enumerate(recorded_inputs):
        pc.alias_inputs(x)
        pc.put()
        pc.get()
        u_py.append(pc.out[0])
        pc.step(k * h, h, (k + 1) * h)
    np.testing.assert_array_equal(np.array(u_py), ua)
    for sl in (a, b, a_alone, b_alone):
        sl[0].terminate()
        sl[0].freeInstance()


@pytest.mark.parametrize("fmi", [2, 3])
def test_nan_input_gives_an_error_status_and_a_message(fmus, fmi):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    path = fmus[("controller", fmi)][0]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    msgs = []
    if fmi == 2:
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, st, cat, msg: msgs.append((st, msg.decode())))
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="NFController", instanceName="n")
        s.instantiate(callbacks=cb)
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        st = s._functions["fmi2SetReal"](s.component, (ctypes.c_uint32 * 1)(vr["lam"]), 1, (ctypes.c_double * 1)(np.nan))
    else:
        s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="NFController", instanceName="n")
        s.instantiate(logMessage=lambda env, st, cat, msg: msgs.append((st, msg.decode())))
        s.enterInitializationMode()
        s.exitInitializationMode()
        st = s._functions["fmi3SetFloat64"](s.component, (ctypes.c_uint32 * 1)(vr["lam"]), 1,
                                             (ctypes.c_double * 1)(np.nan), 1)
    assert st == 3  # Error
    assert any("lam" in m and "not finite" in m for _, m in msgs), msgs
    with pytest.raises(Exception):
        s.doStep(0.0, 1e-3)
    s.freeInstance()


def test_a_diverging_plant_returns_an_error_with_its_reason(fmus):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    path = fmus[("plant", 2)][0]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    msgs = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, st, cat, msg: msgs.append(msg.decode()))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="NFPlant", instanceName="p")
    s.instantiate(callbacks=cb)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["max_speed"]], [5.0])
    s.exitInitializationMode()
    s.setReal([vr["u1"], vr["u2"]], [400.0, -300.0])
    failed_at = None
    for k in range(2000):
        st = s._functions["fmi2DoStep"](s.component, k * 1e-3, 1e-3, 1)
        if st != 0:
            failed_at = k
            break
    assert failed_at is not None and st == 3
    assert any("max_speed" in m for m in msgs), msgs
    # an FMU in error state stays there
    assert s._functions["fmi2DoStep"](s.component, failed_at * 1e-3, 1e-3, 1) == 3
    s.freeInstance()


# ----------------------------------------------------------------------------- rebuild from sources/


@pytest.mark.parametrize("model,fmi", [("controller", 3), ("plant", 2)])
def test_fmpy_compile_rebuilds_from_sources_with_identical_results(fmus, model, fmi, tmp_path):
    """The FMU without its binary, rebuilt by ``fmpy compile`` (CMake, from sources/), co-simulates the same."""
    from conftest import need

    need("make", "Debian: apt-get install -y make (fmpy compile drives CMake's Makefiles)")
    from nfexp.fmu.cosim import cosimulate

    path = fmus[(model, fmi)][0]
    rebuilt = tmp_path / f"rebuilt-{model}.fmu"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(rebuilt, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    exe = shutil.which("fmpy")
    assert exe is not None
    out = subprocess.run([exe, "compile", str(rebuilt)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    with zipfile.ZipFile(rebuilt) as zf:
        assert any(n.startswith("binaries/") and n.endswith(".so") for n in zf.namelist())
    res = experiment("headline", ["simulation.controller=sampled", "simulation.t_end=2.0"])
    kw = {"controller": "python", "plant": "python", model: str(rebuilt)}
    a = cosimulate(res, folder=tmp_path / "a", fmi_version=fmi, **kw).signals
    kw[model] = str(path)
    b = cosimulate(res, folder=tmp_path / "b", fmi_version=fmi, **kw).signals
    assert len(a) == 2001
    assert np.array_equal(a.to_numpy(), b.to_numpy(), equal_nan=True)


# ----------------------------------------------------------------------------- SSP


def test_ssp_loads_in_fmpy_with_both_components_and_every_connection(tmp_path):
    from fmpy.ssp.ssd import read_ssd

    from nfexp.fmu.ssp import export_system

    exp = experiment("headline", ["controller.gains.K_F=0.7"])
    path = export_system(exp, tmp_path / "loop.ssp", 2)
    ssd = read_ssd(str(path))  # validates against the SSP 1.0 schema
    comps = {e.name: e for e in ssd.system.elements}
    assert set(comps) == {"controller", "plant"}
    conns = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    want = {("plant", n, "controller", n) for n in ("q1", "q2", "dq1", "dq2", "lam")} | \
        {("controller", n, "plant", n) for n in ("u1", "u2")}
    assert conns == want
    params = {p.name: p.value for p in comps["controller"].parameterBindings[0].parameterValues[0].parameters}
    assert float(params["K_F"]) == 0.7 and float(params["K_D1"]) == 20.0
    with zipfile.ZipFile(path) as zf:
        assert {"resources/NFController.fmu", "resources/NFPlant.fmu"} <= set(zf.namelist())


def test_the_controller_declares_its_timing(fmus):
    """Exported with delay 0, u depends directly on q1, q2, dq1 and lam; with delay 1 no output
    depends directly on an input (outputs held over a step), and reading after new inputs shows it.
    The module's FMUs: the headline's controller (delay 0) and headline-cosim's (delay 1)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    assert experiment("headline", ["simulation.controller=sampled"]).simulation.delay == 0
    assert experiment("headline-cosim").simulation.delay == 1
    deps = {}
    for d in (0, 1):
        path = fmus[("controller" if d == 0 else "held", 2)][0]
        md = read_model_description(str(path))
        deps[d] = {u.variable.name: sorted(v.name for v in u.dependencies) for u in md.outputs}
        vr = {v.name: v.valueReference for v in md.modelVariables}
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="NFController",
                      instanceName=f"c{d}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        u_before = s.getReal([vr["u1"]])[0]
        s.setReal([vr["lam"]], [25.0])
        u_after = s.getReal([vr["u1"]])[0]
        s.doStep(0.0, 1e-3)
        u_next = s.getReal([vr["u1"]])[0]
        s.terminate()
        s.freeInstance()
        if d == 0:
            assert u_after != u_before      # feedthrough
        else:
            assert u_after == u_before and u_next != u_before   # held, then the step's result
    assert deps[0]["u1"] == ["dq1", "lam", "q1", "q2"] and deps[0]["theta_d"] == []
    assert all(v == [] for v in deps[1].values())


# ----------------------------------------------------------------------------- a fixed-rate controller


def _slave(path, ident, name, fmi=2, msgs=None):
    """An instantiated slave of ``path`` whose log messages go to ``msgs``: (slave, name -> value reference)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    msgs = [] if msgs is None else msgs
    unzip = _UNZIPPED.setdefault(str(path), extract(str(path)))
    if fmi == 2:
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident, instanceName=name)
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, n, st, cat, msg: msgs.append(msg.decode()))
        s._keep_cb = cb
        s.instantiate(callbacks=cb)
    else:
        s = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident, instanceName=name)
        s.instantiate(logMessage=lambda env, st, cat, msg: msgs.append(msg.decode()))
    return s, vr


def _init(s, fmi=2, params=None, vr=None):
    if fmi == 2:
        s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    if params:
        (s.setReal if fmi == 2 else s.setFloat64)([vr[k] for k in params], list(params.values()))
    s.exitInitializationMode()


def _step(s, fmi, t, h):
    if fmi == 2:
        return s._functions["fmi2DoStep"](s.component, t, h, 1)
    return s._functions["fmi3DoStep"](s.component, t, h, 1, ctypes.byref(ctypes.c_bool()), ctypes.byref(ctypes.c_bool()),
                                      ctypes.byref(ctypes.c_bool()), ctypes.byref(ctypes.c_double()))


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_controller_declares_its_period_and_refuses_other_steps(fmus, fmi):
    from fmpy import read_model_description

    path = fmus[("controller", fmi)][0]
    md = read_model_description(str(path))
    assert md.coSimulation.canHandleVariableCommunicationStepSize is False
    assert float(md.defaultExperiment.stepSize) == 1e-3
    if fmi == 3:
        assert float(md.coSimulation.fixedInternalStepSize) == 1e-3
    assert read_model_description(str(fmus[("plant", fmi)][0])).coSimulation.canHandleVariableCommunicationStepSize
    msgs = []
    s, vr = _slave(path, "NFController", "c", fmi, msgs)
    _init(s, fmi)
    assert _step(s, fmi, 0.0, 1.5e-3) == 3          # not a multiple of the period: an error status
    assert any("fixed period of 0.001 s" in m and "integer multiple" in m for m in msgs), msgs
    s.freeInstance()
    s, vr = _slave(path, "NFController", "c2", fmi, msgs)
    _init(s, fmi)
    assert _step(s, fmi, 0.0, 2e-3) == 0 and _step(s, fmi, 2e-3, 1e-3) == 0 and _step(s, fmi, 3e-3, 3e-3) == 0
    s.freeInstance()


def test_a_2ms_master_against_the_1ms_controller_is_a_1khz_controller_with_a_2ms_exchange(fmus):
    """Master step 2 ms: the controller runs two 1 ms periods per step on the inputs of the step's
    start, the plant two 1 ms RK4 steps under the u read at the step's start.  Checked against the
    same schedule written here with the Python models (nfexp.models), 1 s."""
    from nfexp.prepare import pack
    from nfexp.fmu.interface import initial_exchange
    from nfexp.layout import CO
    from nfexp.models.controller import controller_derivative, controller_outputs
    from nfexp.models.plant import plant_rk4_step, plant_segment, plant_solve
    from nfexp.sim.loops import workspace

    H, T, N = 2e-3, 1e-3, 500
    c, vc = _slave(fmus[("controller", 2)][0], "NFController", "c")
    p, vp = _slave(fmus[("plant", 2)][0], "NFPlant", "p")
    _init(c)
    p.setupExperiment(startTime=0.0)
    p.enterInitializationMode()
    assert p.getReal([vp["dt"]]) == [T]         # RK4 at 1 ms inside the 2 ms step (the plant's dt), as `nfexp run`
    p.exitInitializationMode()
    io = [vp[n] for n in ("q1", "q2", "dq1", "dq2", "lam")]
    ci = [vc[n] for n in ("q1", "q2", "dq1", "dq2", "lam")]
    got = []
    for k in range(N + 1):
        x = p.getReal(io)
        c.setReal(ci, x)
        u = c.getReal([vc["u1"], vc["u2"]])
        p.setReal([vp["u1"], vp["u2"]], u)
        got.append([*u, p.getReal([vp["lam"]])[0], x[0]])
        if k == N:
            break
        c.doStep(k * H, H)
        p.doStep(k * H, H)
    got = np.array(got)
    # the same schedule with the Python models
    pk = pack(experiment("headline", ["simulation.controller=sampled"]))
    ctl, pl = pk.controller, pk.plant
    st = initial_exchange(pk)
    a, Rw, y, _, _, _ = workspace(ctl.n_rules, ctl.n_sub, 4 + ctl.z0.size)
    z, dz, xp = ctl.z0.copy(), np.zeros(ctl.z0.size), pl.xp0.copy()
    u = np.array([st["u1"], st["u2"]])
    td, work = np.zeros((3, 2)), np.zeros((5, 4))
    want = []
    for k in range(N + 1):
        t = k * H
        plant_segment(t, pl.SEG, a)
        lam = plant_solve(a, pl.P, *xp, *u, 0.0, 0.0, 0.0, 0.0)[2]
        x = (*xp, lam)
        controller_outputs(t, *x, z, ctl.P, ctl.NF, Rw, y)
        u = np.array([y[CO.u1], y[CO.u2]])
        lam_u = plant_solve(a, pl.P, *xp, *u, 0.0, 0.0, 0.0, 0.0)[2]
        want.append([*u, lam_u, xp[0]])
        if k == N:
            break
        for j in range(2):                       # two controller periods on the inputs of t
            if j:
                controller_outputs(t + j * T, *x, z, ctl.P, ctl.NF, Rw, y)
            controller_derivative(z, ctl.P, ctl.NF, Rw, y, dz)
            z += T * dz
        for j in range(2):                       # the plant: two 1 ms RK4 steps under u
            plant_rk4_step(t + j * T, T, xp, *u, td, pl.P, pl.SEG, a, work)
    want = np.array(want)
    scale = np.abs(want).max(axis=0)
    err = (np.abs(got - want).max(axis=0) / scale)
    assert err.max() <= 1e-9, err
    lam = got[N // 2:, 2]                       # 0.5 s .. 1 s
    print(f"2 ms master, 1 ms controller: lam in [{lam.min():.2f}, {lam.max():.2f}] N/m (target 10); "
          f"FMUs against the Python schedule: max relative difference {err.max():.1e}")
    assert np.all(np.isfinite(got))


# ----------------------------------------------------------------------------- the state machine (FMI 2.0.4, 3.0)


@pytest.mark.parametrize("model,fmi", [("controller", 2), ("plant", 3)])
def test_a_step_at_the_wrong_communication_point_is_an_error(fmus, model, fmi):
    """A step starts where the last one ended; before, doStep(5.0, h) right after initialisation at
    t = 0 returned OK."""
    msgs = []
    ident = "NFController" if model == "controller" else "NFPlant"
    s, vr = _slave(fmus[(model, fmi)][0], ident, "w", fmi, msgs)
    _init(s, fmi)
    assert _step(s, fmi, 5.0, 1e-3) == 3
    assert any("currentCommunicationPoint = 5" in m and "t = 0 s" in m for m in msgs), msgs
    s.freeInstance()
    s, vr = _slave(fmus[(model, fmi)][0], ident, "w2", fmi, msgs)
    _init(s, fmi)
    assert all(_step(s, fmi, k * 1e-3 + 1e-18, 1e-3) == 0 for k in range(5))   # round-off is not a jump
    s.freeInstance()


@pytest.mark.parametrize("fmi", [2, 3])
def test_outputs_read_before_initialisation_are_an_error(fmus, fmi):
    """Before, fmi2GetReal right after instantiation returned zeros with status OK."""
    msgs = []
    s, vr = _slave(fmus[("plant", fmi)][0], "NFPlant", "b", fmi, msgs)
    v = (ctypes.c_double * 1)()
    ref = (ctypes.c_uint32 * 1)(vr["lam"])
    st = (s._functions["fmi2GetReal"](s.component, ref, 1, v) if fmi == 2 else
          s._functions["fmi3GetFloat64"](s.component, ref, 1, v, 1))
    assert st == 3 and any("before fmi%dEnterInitializationMode" % fmi in m for m in msgs), msgs
    s.freeInstance()


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_fmu_state_is_read_restored_and_serialised(fmus, fmi, recorded_inputs):
    """Before, fmi2GetFMUstate was refused and left the instance in the error state (the next
    doStep failed).  Now a state taken mid-way, restored (also through its serialised bytes), gives
    the uninterrupted run bit for bit, and the run goes on after the state was taken."""
    s, vr = _slave(fmus[("controller", fmi)][0], "NFController", "s", fmi)
    _init(s, fmi)
    ins = [vr[n] for n in ("q1", "q2", "dq1", "dq2", "lam")]
    get = s.getReal if fmi == 2 else s.getFloat64
    put = s.setReal if fmi == 2 else s.setFloat64
    h = 1e-3

    def go(k0, k1):
        out = []
        for k in range(k0, k1):
            put(ins, list(recorded_inputs[k]))
            out.append(get([vr["u1"], vr["W_norm"]]))
            assert _step(s, fmi, k * h, h) == 0
        return np.array(out)

    first = go(0, 300)
    state = s.getFMUstate() if fmi == 2 else s.getFMUState()
    rest = go(300, 600)                                  # the run goes on after the state was taken
    (s.setFMUstate if fmi == 2 else s.setFMUState)(state)
    again = go(300, 600)
    assert np.array_equal(rest, again) and first.shape == (300, 2)
    ser = s.serializeFMUstate(state) if fmi == 2 else s.serializeFMUState(state)
    restored = s.deSerializeFMUstate(ser) if fmi == 2 else s.deserializeFMUState(ser)
    (s.setFMUstate if fmi == 2 else s.setFMUState)(restored)
    assert np.array_equal(go(300, 600), rest)
    s.freeInstance()


@pytest.mark.parametrize("model,fmi,param,value,words", [
    ("plant", 2, "R", 0.8, "R = 0.8 m is out of reach"),
    ("plant", 3, "l1", -0.4, "l1 = -0.4 m, l2 = 0.3 m: both must be positive"),
    ("plant", 2, "elbow", 0, "elbow = 0: the branch is +1 (down) or -1 (up)"),
    ("plant", 2, "a3", -0.01, "no positive definite inertia matrix"),
    ("controller", 2, "compensator", 7, "compensator = 7 is not one of its codes (0 .. 4)"),
    ("controller", 3, "elbow", 0, "elbow = 0"),
    ("controller", 2, "R", 0.8, "R = 0.8 m is out of reach"),
])
def test_parameters_out_of_range_are_refused_at_initialisation(fmus, model, fmi, param, value, words):
    """Before, R = 0.8 failed at 0.104 s with a misleading speed limit, l1 = -0.4 ran 10 s with
    lam = -92 N/m, compensator = 7 and elbow = 0.3 were accepted, and the controller clamped an
    unreachable R (tracking another circle).  The codes and the elbow are Integers now (set as such)."""
    msgs = []
    ident = "NFController" if model == "controller" else "NFPlant"
    s, vr = _slave(fmus[(model, fmi)][0], ident, "r", fmi, msgs)
    if fmi == 2:
        s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    if isinstance(value, int):
        (s.setInteger if fmi == 2 else s.setInt32)([vr[param]], [value])
    else:
        (s.setReal if fmi == 2 else s.setFloat64)([vr[param]], [value])
    st = s._functions[f"fmi{fmi}ExitInitializationMode"](s.component)
    assert st == 3 and any(words in m for m in msgs), msgs
    s.freeInstance()


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_description_carries_the_ranges_of_the_codes(fmus, fmi):
    from fmpy import read_model_description

    from nfexp.layout import COMPENSATORS, FORCE_PROFILES

    v = {x.name: x for x in read_model_description(str(fmus[("controller", fmi)][0])).modelVariables}
    assert (float(v["compensator"].min), float(v["compensator"].max)) == (0.0, len(COMPENSATORS.names) - 1)
    assert (float(v["force_profile"].min), float(v["force_profile"].max)) == (0.0, len(FORCE_PROFILES.names) - 1)
    assert (float(v["elbow"].min), float(v["elbow"].max)) == (-1.0, 1.0) and v["K_F"].min is None
    p = {x.name: x for x in read_model_description(str(fmus[("plant", fmi)][0])).modelVariables}
    assert (float(p["elbow"].min), float(p["elbow"].max)) == (-1.0, 1.0)


def test_the_regressor_gains_are_tunable_between_steps(recorded_inputs, tmp_path):
    """Issue 19: Gamma, sigma_a and the projection bounds are tunable (a master may change them
    between steps); with Gamma = 0 and sigma_a = 0 the estimate stops (a_hat' = Gamma [...] = 0),
    and it moved before."""
    from fmpy import read_model_description

    from nfexp.fmu.export import export_fmu

    exp = experiment("regressor", ["simulation.controller=sampled"])
    fmu = export_fmu(exp, "controller", tmp_path / "reg.fmu", 2, platforms=("host",)).path
    md = read_model_description(str(fmu))
    var = {v.name: v for v in md.modelVariables}
    tun = ["sigma_a"] + [f"Gamma{i}{j}" for i in range(1, 8) for j in range(1, 8)] + \
          [f"a_{b}{i}" for b in ("lo", "hi") for i in range(1, 8)]
    assert all(var[n].variability == "tunable" for n in tun)
    s, vr = _slave(fmu, "NFController", "reg")
    _init(s, 2, vr=vr)
    ins = [vr[n] for n in ("q1", "q2", "dq1", "dq2", "lam")]
    a_hat = [vr[f"W_1_{j}"] for j in range(1, 8)]        # a_hat1..7 in the first conclusions' slots
    h = float(md.defaultExperiment.stepSize or 1e-3)

    def steps(k0, n):
        for k in range(k0, k0 + n):
            s.setReal(ins, list(recorded_inputs[k]))
            assert _step(s, 2, k * h, h) == 0
        return np.array(s.getReal(a_hat))

    a0 = np.array(s.getReal(a_hat))
    a1 = steps(0, 200)
    assert np.max(np.abs(a1 - a0)) > 0                   # the law adapts
    gam = [vr[f"Gamma{i}{j}"] for i in range(1, 8) for j in range(1, 8)]
    s.setReal(gam + [vr["sigma_a"]], [0.0] * (len(gam) + 1))   # tunable: accepted between steps
    a2 = steps(200, 200)
    np.testing.assert_array_equal(a2, a1)
    s.terminate()
    s.freeInstance()


def test_the_fmu_limits_are_the_one_declaration(fmus):
    """Issue 13 §2: the divergence limits are nfexp.layout.LIMITS, read by nfexp run's loops and by
    the C models (slot LM_<name> of their LIM array, in the generated header); each FMU's parameters
    max_<name> are the limits it checks, and together the two check every declared limit."""
    from fmpy import read_model_description

    from nfexp.fmu.interface import LIMITS_CHECKED
    from nfexp.layout import LIMITS

    assert sorted(LIMITS_CHECKED["controller"] + LIMITS_CHECKED["plant"]) == sorted(LIMITS.names)
    for model in ("controller", "plant"):
        path, build = fmus[(model, 2)]
        md = read_model_description(str(path))
        got = {v.name: v for v in md.modelVariables if v.name.startswith("max_")}
        assert sorted(got) == sorted(f"max_{n}" for n in LIMITS_CHECKED[model])
        exp = experiment("headline", ["simulation.controller=sampled"])
        for n in LIMITS_CHECKED[model]:
            assert float(got[f"max_{n}"].start) == float(getattr(exp.simulation.limits, n))
        header = (build / "sources" / "nfexp_layout.h").read_text()
        assert all(f"LM_{n}" in header for n in LIMITS.names)
        src = (build / "sources" / f"{model}.c").read_text()
        assert all(f"m->LIM[LM_{n}]" in src for n in LIMITS_CHECKED[model])
