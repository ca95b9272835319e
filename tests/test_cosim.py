"""Co-simulation: nfexp cosim against nfexp run (sampled, both delays), the pair in other FMI
engines (Ecos via ecospy, libcosim via libcosimpy), third-party names through the cosim: section,
and the command line.

The engines are test requirements (pyproject's test extra, .ci/run): in CI a missing engine fails
the test; elsewhere it is skipped with what to install.
"""
from __future__ import annotations

import json
import time
import zipfile

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import _forkcli
from conftest import EXPERIMENTS, experiment

runner = CliRunner()
SAMPLED = ["simulation.controller=sampled"]
#: the FMUs these tests build carry this machine's binary only (what every master here loads)
HOST = ("host",)


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """Our FMUs (FMI 2 and 3) built from headline-cosim.yaml: the controller as exported with its
    delay 1 (outputs held over a step), "feedthrough" the controller exported with delay 0.  This
    machine's binary only: every engine here loads that one (the other platforms' binaries are
    tested in test_fmu_portable.py)."""
    from nfexp.fmu.export import export_fmu

    d = tmp_path_factory.mktemp("pair")
    exp = experiment("headline-cosim")
    out = {(m, v): export_fmu(exp, m, d / f"{m}{v}.fmu", v, platforms=HOST).path for m in ("controller", "plant")
           for v in (2, 3)}
    ft = experiment("headline-cosim", ["simulation.delay=0"])
    for v in (2, 3):
        out[("feedthrough", v)] = export_fmu(ft, "controller", d / f"ft{v}.fmu", v, platforms=HOST).path
    return out


def _reference(name, delay, extra=()):
    from nfexp.sim import simulate

    r = simulate(experiment(name, SAMPLED + [f"simulation.delay={delay}", *extra]))
    assert r.status == "ok"
    return r


# ----------------------------------------------------------------------------- nfexp cosim = nfexp run


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("name", ["headline", "headline-cosim"])
def test_cosim_equals_sampled_run_for_every_pairing(pair, tmp_path, name, delay):
    """Both FMUs, FMU controller + Python plant, Python controller + plant FMU: 10 s at 1 kHz.

    The FMUs were built from headline-cosim.yaml; the master sets every parameter from the
    experiment at hand, so the same binaries co-simulate the headline experiment too.  Delay 0
    needs the feedthrough controller (Gauss-Seidel); delay 1 runs with the held one (Jacobi) and
    with the feedthrough one (Gauss-Seidel, the master applying u one step later).
    """
    from nfexp.fmu.cosim import cosimulate

    ref = _reference(name, delay)
    res = experiment(name, SAMPLED + [f"simulation.delay={delay}"])
    p = str(pair[("plant", 2)])
    ctls = [str(pair[("feedthrough", 2)])] + ([str(pair[("controller", 3)])] if delay else [])
    for ctl, plant in [(c, p) for c in ctls] + [(ctls[-1], "python"), ("python", p)]:
        t0 = time.perf_counter()
        got = cosimulate(res, ctl, plant, folder=tmp_path / "f", fmi_version=3 if "controller3" in ctl else 2)
        wall = time.perf_counter() - t0
        assert got.status == "ok", got.message
        a, b = got.signals, ref.signals
        assert list(a.columns) == list(b.columns) and len(a) == len(b) == 10001
        dq = max(np.max(np.abs(a[k].to_numpy() - b[k].to_numpy())) for k in ("q1", "q2"))
        dlam = np.max(np.abs(a["lam"].to_numpy() - b["lam"].to_numpy()))
        assert dq <= 1e-9 and dlam <= 1e-7, (ctl, plant, dq, dlam)
        assert np.allclose(got.rulebase.to_numpy(), ref.rulebase.to_numpy(), rtol=1e-9, atol=1e-9)
        assert wall < 20.0


@pytest.mark.parametrize("name", ["regressor", "rbf"])
def test_the_competitor_laws_cosimulate_as_the_sampled_run(pair, tmp_path, name):
    """Issue 19: the same controller FMU binary (its compensator code a parameter) runs the regressor
    law and the RBF network; 3 s at 1 kHz equal the Python sampled run, a_hat / weights included.
    The regressor law at Gamma = 100 I: its shipped Gamma = 872 I, tuned in continuous time, makes
    the loop sampled at 1 kHz diverge in 24 ms (docs/studies.md), in Python and in the FMU alike."""
    from nfexp.fmu.cosim import cosimulate

    extra = ["simulation.t_end=3.0"] + (["controller.regressor.Gamma=100"] if name == "regressor" else [])
    ref = _reference(name, 0, extra)
    res = experiment(name, SAMPLED + ["simulation.delay=0", *extra])
    got = cosimulate(res, str(pair[("feedthrough", 2)]), str(pair[("plant", 2)]), folder=tmp_path / "f", fmi_version=2)
    assert got.status == "ok", got.message
    a, b = got.signals, ref.signals
    assert list(a.columns) == list(b.columns) and len(a) == len(b)
    dq = max(np.max(np.abs(a[k].to_numpy() - b[k].to_numpy())) for k in ("q1", "q2"))
    assert dq <= 1e-9 and np.max(np.abs(a["lam"].to_numpy() - b["lam"].to_numpy())) <= 1e-7
    assert np.allclose(got.rulebase.to_numpy(), ref.rulebase.to_numpy(), rtol=1e-9, atol=1e-9)
    W = ref.rulebase[[c for c in ref.rulebase.columns if c.startswith("W_")]].to_numpy()
    assert np.ptp(W[:, :7], axis=0).max() > 0                # the law adapts


def test_the_ramp_from_a_preload_cosimulates_as_the_sampled_run(pair, tmp_path):
    """reference.force.start_value is in the C controller too: its lam_d equals the Python one to the
    bit and the run the sampled run (2 s, the ramp from 2 N/m over 1 s)."""
    from nfexp.fmu.cosim import cosimulate

    extra = ["simulation.t_end=2.0", "reference.force.start_value=2"]
    ref = _reference("headline", 0, extra)
    res = experiment("headline", SAMPLED + ["simulation.delay=0", *extra])
    got = cosimulate(res, str(pair[("feedthrough", 2)]), "python", folder=tmp_path / "f", fmi_version=2)
    assert got.status == "ok", got.message
    a, b = got.signals, ref.signals
    assert b.lam_d.iloc[0] == 2.0 and np.array_equal(a.lam_d.to_numpy(), b.lam_d.to_numpy())
    dq = max(np.max(np.abs(a[k].to_numpy() - b[k].to_numpy())) for k in ("q1", "q2"))
    assert dq <= 1e-9 and np.max(np.abs(a["lam"].to_numpy() - b["lam"].to_numpy())) <= 1e-7


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("delay", [0, 1])
def test_the_approach_cosimulates_as_the_sampled_run_bit_for_bit(pair, tmp_path, delay, fmi):
    """Issue 18 §2 in the FMUs: contact-approach.yaml (the compliant surface, the arm at rest 5 mm off it)
    for 0.4 s, through the approach, the contact detected from the measured force and the bumpless
    transfer: every signal (the phase column too) and the rule base equal nfexp run sampled to the bit.
    The plant FMU starts off the surface: |tip| = R + gap at rest, no force (the tip from the link
    kinematics, not the plant's outputs).  The pair was built from headline-cosim; the master sets
    every parameter of this experiment (the approach's and the contact's)."""
    import _arm
    from nfexp.fmu.cosim import cosimulate

    sets = SAMPLED + [f"simulation.delay={delay}", "simulation.t_end=0.4"]
    ref = _reference("contact-approach", delay, ["simulation.t_end=0.4"])
    res = experiment("contact-approach", sets)
    ctl = pair[("feedthrough" if delay == 0 else "controller", fmi)]
    got = cosimulate(res, str(ctl), str(pair[("plant", fmi)]), folder=tmp_path / "f", fmi_version=fmi)
    assert got.status == "ok", got.message
    a, b = got.signals, ref.signals
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == 401
    for k in a.columns:
        assert np.array_equal(a[k].to_numpy(), b[k].to_numpy(), equal_nan=True), k
    assert np.array_equal(got.rulebase.to_numpy(), ref.rulebase.to_numpy())
    ph = a.phase.to_numpy()
    assert ph[0] == 0 and ph[-1] == 1 and 0.1 < a.t[np.argmax(ph == 1)] < 0.4     # the transfer is inside
    p = _arm.phys_of(res)
    x, y = _arm.tip(p, a.q1.to_numpy()[0], a.q2.to_numpy()[0])
    assert np.hypot(x, y) == pytest.approx(p["R"] + res.simulation.initial.gap, abs=1e-12)
    assert a.dq1[0] == 0 and a.dq2[0] == 0 and a.lam[0] == 0 and a.contact[0] == 0


def test_the_two_delays_differ_and_the_delayed_loop_needs_its_own_gains():
    """Jacobi exchange (delay 1) is not Gauss-Seidel (delay 0); headline-cosim.yaml meets the targets."""
    from nfexp.runs.metrics import compute_metrics

    d0, d1 = _reference("headline", 0), _reference("headline", 1)
    assert np.max(np.abs(d0.signals["q1"] - d1.signals["q1"])) > 1e-5
    on_limit = compute_metrics(d1.signals)          # K_F = 1 with one period of delay: |z| = 1
    m = compute_metrics(_reference("headline-cosim", 1).signals)
    assert m["force_err_rms_pct"] <= 0.5 and m["e_rms_last"] <= 2e-3
    assert on_limit["force_err_rms_pct"] > 4 * m["force_err_rms_pct"]
    assert on_limit["force_err_max_pct"] > 5 * m["force_err_max_pct"]
    # the ringing is near a quarter of the sampling rate (z^2 = -K_F: period 4 samples; the
    # Baumgarte terms and the arm move it a little), far from both DC and Nyquist
    lam = d1.signals.loc[d1.signals.t >= 8.0, "lam"].to_numpy()
    spec = np.abs(np.fft.rfft(lam - lam.mean()))
    assert abs(np.argmax(spec) / len(lam) - 0.25) < 0.03


def test_disturbances_feed_tau_d_and_payload_switches_inside_the_plant_fmu(tmp_path):
    """headline-disturbed co-simulates: the torque step reaches tau_d, the payload switches a1..a7."""
    from nfexp.fmu.cosim import cosimulate

    res = experiment("headline-disturbed", SAMPLED + ["simulation.t_end=6.0"])
    got = cosimulate(res, "python", "fmu", folder=tmp_path)
    py = cosimulate(res, "python", "python", folder=tmp_path)
    assert got.status == "ok"
    assert np.array_equal(got.signals.to_numpy(), py.signals.to_numpy(), equal_nan=True)
    s = got.signals
    assert s.loc[s.t >= 4.0, "tau_d1"].eq(0.5).all() and s.loc[s.t < 4.0, "tau_d1"].eq(0.0).all()
    # the true g_k follow the payload at 5 s (the plant FMU's parameter segments)
    g = s["g_3"].to_numpy()
    k5 = int(np.searchsorted(s.t.to_numpy(), 5.0))
    assert abs(g[k5] - g[k5 - 1]) > 0.1


# ----------------------------------------------------------------------------- other engines


def _engine(name):
    from nfexp.fmu import engines

    from conftest import need

    need(lambda: engines.available(name), engines.NEEDS[name], name=f"the {name} engine")


def _engine_metrics(ref, q1, lam):
    """Force error RMS [%] from t = 2 s and last-2-s motion error RMS [rad] of an engine's series."""
    t = ref["t"].to_numpy()
    f = t >= 2.0 - 1e-12
    lam_d = ref["lam_d"].to_numpy()
    force = 100 * np.sqrt(np.mean((lam_d[f] - lam[f]) ** 2)) / np.sqrt(np.mean(lam_d[f] ** 2))
    last = t >= t[-1] - 2.0 - 1e-12
    e = ref["theta_d"].to_numpy() - q1
    return force, float(np.sqrt(np.mean(e[last] ** 2)))


@pytest.mark.parametrize("engine,fmi", [("ecospy", 2), ("ecospy", 3), ("libcosimpy", 2)])
def test_engine_gives_the_delay_1_result(pair, engine, fmi):
    """Wired by name, nothing but the step size: the delay-1 run within 1e-6, the targets met."""
    from nfexp.fmu import engines

    _engine(engine)
    ref = _reference("headline-cosim", 1).signals
    ref0 = _reference("headline-cosim", 0).signals
    run = engines.run_ecos if engine == "ecospy" else engines.run_libcosim
    t0 = time.perf_counter()
    out = run(pair[("controller", fmi)], pair[("plant", fmi)], 1e-3, 10000)
    assert time.perf_counter() - t0 < 60
    col = {v: out[:, i] for i, (_, v) in enumerate(engines.RECORD)}
    k = slice(1, None)
    for v in ("q1", "q2", "dq1", "dq2"):
        assert np.max(np.abs(col[v][k] - ref[v].to_numpy()[k])) <= 1e-6, v
    # Jacobi, not Gauss-Seidel: far from the delay-0 run
    assert np.max(np.abs(col["q1"][k] - ref0["q1"].to_numpy()[k])) > 1e-5
    if engine == "ecospy":   # reads the plant after the new u is set: the logged lam
        lam = col["lam"]
        assert np.max(np.abs(lam[k] - ref["lam"].to_numpy()[k])) <= 1e-6
    else:                    # the observer keeps lam as read after the step: the measured lam
        lam = np.append(ref["lam"].to_numpy()[:1], col["lam"][1:])
        assert np.max(np.abs(col["lam"][1:-1] - ref["lam_meas"].to_numpy()[2:])) <= 1e-6
    force, e_last = _engine_metrics(ref, col["q1"], lam)
    assert force <= 0.5 and e_last <= 2e-3, (force, e_last)


@pytest.mark.parametrize("engine", ["ecospy", "libcosimpy"])
def test_engine_is_jacobi(pair, engine, tmp_path):
    """With the feedthrough controller (exported with delay 0) an engine gives what nfexp's master
    gives in Jacobi order, not the Gauss-Seidel (delay 0) run: the engine reads every output, then
    sets every input."""
    from nfexp.fmu import engines
    from nfexp.fmu.cosim import cosimulate

    _engine(engine)
    res = experiment("headline-cosim", ["simulation.delay=0", "simulation.t_end=2.0"])
    c, p = pair[("feedthrough", 2)], pair[("plant", 2)]
    jac = cosimulate(res, str(c), str(p), folder=tmp_path, order="jacobi").signals
    gs = cosimulate(res, str(c), str(p), folder=tmp_path).signals
    out = (engines.run_ecos if engine == "ecospy" else engines.run_libcosim)(c, p, 1e-3, 2000)
    q = out[1:, 0]
    assert np.max(np.abs(q - jac["q1"].to_numpy()[1:])) <= 1e-9
    assert np.max(np.abs(q - gs["q1"].to_numpy()[1:])) > 1e-6


def test_a_held_controller_cannot_give_delay_0(pair, tmp_path):
    r = _invoke("cosim", EXPERIMENTS / "headline-cosim.yaml", "--set", "simulation.delay=0", "--controller",
                pair[("controller", 2)], "--out", tmp_path / "res")
    assert r.exit_code == 2 and "cannot give delay 0" in r.stderr
    assert not (tmp_path / "res").exists() or not any((tmp_path / "res").rglob("*.parquet"))


def test_ecospy_runs_the_ssp_archive(tmp_path):
    """The SSP archive alone (components, connections, parameter values) runs in Ecos."""
    _engine("ecospy")
    from ecospy import EcosSimulation

    from nfexp.fmu.ssp import export_system

    path = export_system(experiment("headline-cosim"), tmp_path / "loop.ssp", 2)
    ref = _reference("headline-cosim", 1).signals
    with EcosSimulation(step_size=1e-3, ssp_path=str(path)) as sim:
        sim.init()
        sim.step(1000)
        q1 = sim.get_real("plant::q1")
        sim.terminate()
    assert abs(q1 - ref["q1"].to_numpy()[1000]) <= 1e-6


# ----------------------------------------------------------------------------- third-party names

RENAME = {"u1": "drive.torque[1]", "u2": "drive.torque[2]", "tau_d1": "load.torque[1]", "tau_d2": "load.torque[2]",
          "q1": "joint.q[1]", "q2": "joint.q[2]", "dq1": "joint.qd[1]", "dq2": "joint.qd[2]",
          "lam": "contact.lambda", **{f"a{i}": f"arm.a[{i}]" for i in range(1, 8)}}


def test_a_plant_with_other_names_plugs_in_through_the_cosim_section(tmp_path):
    """Our plant rebuilt with other names and another arm's start values; the cosim: maps fix both."""
    from nfexp.fmu.export import export_fmu
    from nfexp.fmu.cosim import cosimulate

    other = export_fmu(experiment("headline", ["plant.m2=1.3"]), "plant", tmp_path / "their.fmu", 2,
                       rename=RENAME, platforms=HOST).path
    variables = {k: v for k, v in RENAME.items() if not k.startswith("a")}
    params = {k: v for k, v in RENAME.items() if k.startswith("a")}
    sets = SAMPLED + [f"cosim.plant.fmu={other}", f"cosim.plant.variables={json.dumps(variables)}",
                      f"cosim.plant.parameters={json.dumps(params)}", "cosim.plant.values={'max_speed': 50.0}"]
    res = experiment("headline", sets + ["simulation.t_end=3.0"])
    theirs = cosimulate(res, "python", None, folder=tmp_path / "a")
    ours = cosimulate(experiment("headline", SAMPLED + ["simulation.t_end=3.0"]), "python", "python",
                      folder=tmp_path / "b")
    assert theirs.status == "ok", theirs.message
    for c in ("q1", "q2", "dq1", "dq2", "lam", "u1", "e"):
        assert np.array_equal(theirs.signals[c].to_numpy(), ours.signals[c].to_numpy()), c
    assert theirs.signals["x"].isna().all()   # not mapped: not invented
    # without the parameter map the other arm's own masses act: a different run
    res2 = experiment("headline", SAMPLED + ["simulation.t_end=3.0", f"cosim.plant.fmu={other}",
                                            f"cosim.plant.variables={json.dumps(variables)}"])
    diff = cosimulate(res2, "python", None, folder=tmp_path / "c")
    assert np.max(np.abs(diff.signals["q1"] - ours.signals["q1"])) > 1e-6


def test_a_controller_with_other_names_plugs_in_too(tmp_path):
    from nfexp.fmu.export import export_fmu
    from nfexp.fmu.cosim import cosimulate

    ren = {"q1": "meas.q[1]", "q2": "meas.q[2]", "dq1": "meas.qd[1]", "dq2": "meas.qd[2]", "lam": "meas.f",
           "u1": "cmd.u[1]", "u2": "cmd.u[2]", "K_F": "gain.force"}
    path = export_fmu(experiment("headline", SAMPLED + ["controller.gains.K_F=0.2"]), "controller",
                      tmp_path / "c.fmu", 3, rename=ren, platforms=HOST).path
    variables = {k: v for k, v in ren.items() if k != "K_F"}
    sets = SAMPLED + ["simulation.t_end=2.0", f"cosim.controller.variables={json.dumps(variables)}",
                      "cosim.controller.parameters={K_F: gain.force}", "controller.gains.K_F=0.7"]
    got = cosimulate(experiment("headline", sets), str(path), "python", folder=tmp_path / "a")
    ref = cosimulate(experiment("headline", SAMPLED + ["simulation.t_end=2.0", "controller.gains.K_F=0.7"]),
                     "python", "python", folder=tmp_path / "b")
    assert got.status == "ok"
    for c in ("q1", "lam", "u1", "u2"):
        assert np.array_equal(got.signals[c].to_numpy(), ref.signals[c].to_numpy()), c


# ----------------------------------------------------------------------------- command line


def _invoke(*args, **kw):
    from nfexp.cli import app

    return runner.invoke(app, [str(a) for a in args], **kw)


def test_cli_cosim_writes_a_run_folder_like_nfexp_run(tmp_path):
    from nfexp.fmu.compile import sha256

    out = tmp_path / "res"
    r = _invoke("cosim", EXPERIMENTS / "headline-cosim.yaml", "--out", out, "--fmi", "3", "--set",
                "simulation.t_end=1.0", "-q")
    assert r.exit_code == 0, r.output
    folder = next(out.glob("headline-cosim/*"))
    r2 = _invoke("run", EXPERIMENTS / "headline-cosim.yaml", "--out", tmp_path / "run", "--set",
                 "simulation.t_end=1.0", "-q")
    assert r2.exit_code == 0
    ref = next((tmp_path / "run").glob("headline-cosim/*"))
    assert sorted(p.name for p in ref.iterdir()) == sorted(p.name for p in folder.iterdir() if p.name != "fmu")
    a, b = pd.read_parquet(folder / "timeseries.parquet"), pd.read_parquet(ref / "timeseries.parquet")
    assert list(a.columns) == list(b.columns)
    assert np.max(np.abs(a["q1"] - b["q1"])) <= 1e-9
    rec = json.loads((folder / "run.json").read_text())
    assert rec["status"] == "ok" and rec["cosim"]["master"]["scheme"] == "Jacobi"
    assert rec["cosim"]["controller"]["feedthrough"] is False   # exported with delay 1: outputs held
    for side in ("controller", "plant"):
        s = rec["cosim"][side]
        assert s["kind"] == "fmu" and s["fmi_version"] == 3 and s["sha256"] == sha256(s["path"])


def test_cli_cosim_bad_fmu_is_bad_input(tmp_path):
    out = tmp_path / "res"
    bad = tmp_path / "x.fmu"
    bad.write_text("not a zip")
    for args in (["--plant", tmp_path / "none.fmu"], ["--controller", bad]):
        r = _invoke("cosim", EXPERIMENTS / "headline-cosim.yaml", "--out", out, *args)
        assert r.exit_code == 2
        lines = [x for x in r.stderr.splitlines() if x]
        assert len(lines) == 1 and lines[0].startswith("error: --"), r.stderr
    assert not out.exists() or not any(out.rglob("*.parquet"))


def test_without_gcc_zig_builds_the_fmu_and_without_either_the_cli_says_what_to_install(tmp_path, monkeypatch):
    from nfexp.fmu import compile as build

    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("NFEXP_FMU_CACHE", "off")          # zig compiles here, not the build cache
    out = tmp_path / "c.fmu"
    if build.zig() is not None:      # a machine without cc: zig (the ziglang dependency) builds every binary
        r = _invoke("fmu", "export", "plant", EXPERIMENTS / "headline.yaml", "-o", out)
        assert r.exit_code == 0, r.stderr
        with zipfile.ZipFile(out) as zf:
            assert "binaries/linux64/NFPlant.so" in zf.namelist() and "binaries/win64/NFPlant.dll" in zf.namelist()
        out.unlink()
    monkeypatch.setattr(build, "zig", lambda: None)
    r = _invoke("fmu", "export", "controller", EXPERIMENTS / "headline.yaml", "-o", out)
    assert r.exit_code == 2
    assert r.stderr.strip().splitlines() == ["error: no C compiler found: install gcc (Debian/Ubuntu: "
                                             "apt-get install gcc) or the ziglang package (pip install ziglang), "
                                             "or set CC"]
    assert not out.exists()
    r = _invoke("cosim", EXPERIMENTS / "headline.yaml", "--out", tmp_path / "res")
    assert r.exit_code == 2 and "no C compiler" in r.stderr and not (tmp_path / "res").exists()


def test_cli_export_checks_its_arguments(tmp_path):
    r = _invoke("fmu", "export", "arm", EXPERIMENTS / "headline.yaml", "-o", tmp_path / "a.fmu")
    assert r.exit_code == 2 and "MODEL 'arm'" in r.stderr
    r = _invoke("fmu", "export", "plant", EXPERIMENTS / "headline.yaml", "-o", tmp_path / "a.fmu", "--fmi", "4")
    assert r.exit_code == 2 and "--fmi 4" in r.stderr
    r = _invoke("fmu", "export", "plant", EXPERIMENTS / "headline.yaml", "-o", tmp_path / "p.fmu", "--fmi", "3")
    assert r.exit_code == 0 and (tmp_path / "p.fmu").is_file() and "FMI 3.0" in r.stdout


def test_marginal_force_gain_is_warned_about(tmp_path):
    r = _invoke("run", EXPERIMENTS / "headline.yaml", "--out", tmp_path, "-q", "--set", "simulation.t_end=0.2",
                "--set", "simulation.controller=sampled")
    assert r.exit_code == 0 and "warning: controller.gains.K_F = 1" in r.stderr
    r = _invoke("run", EXPERIMENTS / "headline-cosim.yaml", "--out", tmp_path, "-q", "--set", "simulation.t_end=0.2")
    assert r.exit_code == 0 and "warning" not in r.stderr
    r = _invoke("run", EXPERIMENTS / "headline.yaml", "--out", tmp_path, "-q", "--set", "simulation.t_end=0.2")
    assert "warning" not in r.stderr   # continuous: the loop is solved exactly


def test_delay_and_cosim_names_are_validated(tmp_path):
    r = _invoke("validate", EXPERIMENTS / "headline.yaml", "--set", "simulation.delay=1")
    assert r.exit_code == 2 and "simulation.delay" in r.stderr and "only used with controller: sampled" in r.stderr
    r = _invoke("validate", EXPERIMENTS / "headline-cosim.yaml", "--set", "simulation.delay=2")
    assert r.exit_code == 2 and "simulation.delay" in r.stderr
    r = _invoke("validate", EXPERIMENTS / "headline-cosim.yaml", "--set", "cosim.plant.variables={torque: x}")
    assert r.exit_code == 2 and "cosim.plant.variables.torque" in r.stderr


def test_the_readme_ecospy_example_runs(tmp_path):
    """The manual's "The pair in ecospy" block (docs/fmi-tools.md), as written, ends where the delay-1 run ends."""
    import os
    import re
    import subprocess
    import sys

    _engine("ecospy")
    root = EXPERIMENTS.parent
    text = (root / "docs" / "fmi-tools.md").read_text()
    sec = text[text.index("## The pair in ecospy"):]
    code = re.search(r"```python\n(.*?)```", sec, re.S).group(1)
    (tmp_path / "experiments").symlink_to(EXPERIMENTS)
    env = dict(os.environ, PYTHONPATH=str(root))
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    q1, e = map(float, out.stdout.split()[-2:])
    ref = _reference("headline-cosim", 1).signals
    assert abs(q1 - ref["q1"].iloc[-1]) <= 1e-6 and abs(e) < 2e-3


def test_a_diverging_cosim_keeps_its_samples_and_says_so(tmp_path):
    """The plant FMU stops with an error status (|dq| > max_speed): exit 1, the rows up to there kept."""
    out = tmp_path / "res"
    r = _invoke("cosim", EXPERIMENTS / "headline-cosim.yaml", "--out", out, "-q", "--set", "simulation.limits.speed=0.2",
                "--set", "simulation.t_end=6.0")
    assert r.exit_code == 1, r.output
    folder = next(out.glob("headline-cosim/*"))
    rec = json.loads((folder / "run.json").read_text())
    assert rec["status"] == "diverged" and "max_speed" in rec["message"]
    ts = pd.read_parquet(folder / "timeseries.parquet")
    assert 100 < len(ts) < 6001 and (ts["dq1"].abs() <= 0.2).all()
    # nfexp run stops at the same place (it logs the first offending sample too)
    from nfexp.sim import simulate

    ref = simulate(experiment("headline-cosim", ["simulation.limits.speed=0.2", "simulation.t_end=6.0"]))
    assert ref.status == "diverged" and len(ref.signals) == len(ts) + 1
    assert np.array_equal(ref.signals["q1"].to_numpy()[:-1], ts["q1"].to_numpy())


def test_a_mapped_plant_without_tau_d_refuses_disturbance_torques(tmp_path):
    from nfexp.fmu.export import export_fmu

    other = export_fmu(experiment("headline"), "plant", tmp_path / "their.fmu", 2, rename=RENAME,
                       platforms=HOST).path
    variables = {k: v for k, v in RENAME.items() if not k.startswith(("a", "tau"))}
    f = tmp_path / "exp.yaml"
    f.write_text((EXPERIMENTS / "headline-disturbed.yaml").read_text())
    r = _invoke("cosim", f, "--controller", "python", "--plant", other, "--out", tmp_path / "res",
                "--set", f"cosim.plant.variables={json.dumps(variables)}", "--set", "simulation.controller=sampled")
    assert r.exit_code == 2 and "tau_d1 and tau_d2 are not both mapped" in r.stderr
    assert not (tmp_path / "res").exists()


def test_sigint_stops_a_cosim_at_its_next_chunk(tmp_path):
    """Ctrl-C: the co-simulation stops between chunks, keeps its rows, says interrupted, exit 130."""
    import signal
    import subprocess
    import sys

    root = EXPERIMENTS.parent
    out = tmp_path / "res"
    p = _forkcli.Popen([sys.executable, "-m", "nfexp.cli", "cosim", str(EXPERIMENTS / "headline-cosim.yaml"),
                        "--controller", "python", "--plant", "python", "--out", str(out), "-q",
                        "--set", "simulation.t_end=600"], cwd=root, stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not list(out.glob("headline-cosim/*/timeseries.parquet*")) and time.time() < deadline:
        time.sleep(0.2)
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    folder = next(out.glob("headline-cosim/*"))
    rec = json.loads((folder / "run.json").read_text())
    assert rec["status"] == "interrupted" and rec["cosim"]["master"]["delay"] == 1
    ts = pd.read_parquet(folder / "timeseries.parquet")
    assert 100 < len(ts) < 600_001 and ts["t"].is_monotonic_increasing
