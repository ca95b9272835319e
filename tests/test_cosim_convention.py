"""A plant in another tool's conventions co-simulates through the cosim: mapping alone (issue 15 §5).

ThirdPartyArm (tests/_thirdparty.py) gives the shoulder angle from the vertical and the elbow's
relative angle in degrees, takes motor torques, and reports the contact force in newtons with the
opposite sign, under its own names and with its own arm (other masses, another radius) as start
values.  experiments/third-party-plant.yaml maps all of it.  The reference is our plant FMU under
the same exchange (its torque step held over a step through tau_d, as a foreign plant takes it).
"""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from conftest import EXPERIMENTS, experiment

runner = CliRunner()
EXP = EXPERIMENTS / "third-party-plant.yaml"
IDENTITY = {k: k for k in ("q1", "q2", "dq1", "dq2", "lam", "u1", "u2", "tau_d1", "tau_d2")}


def _invoke(*args):
    from nfexp.cli import app

    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    from _thirdparty import build_third_party

    from nfexp.fmu.export import export_fmu

    d = tmp_path_factory.mktemp("third")
    theirs = build_third_party(experiment("headline", ["plant.m2=1.3", "constraint.radius=0.55"]),
                               d / "ThirdPartyArm.fmu", d / "build")
    ours = export_fmu(experiment("third-party-plant"), "plant", d / "our.fmu", 2, platforms=("host",)).path
    ctl = export_fmu(experiment("third-party-plant"), "controller", d / "ctl.fmu", 2, platforms=("host",)).path
    return theirs, ours, ctl


def _ours_held(ours, ctl, sets=(), folder=None):
    """Our plant FMU by path with our names mapped one to one: it takes the torque step through
    tau_d, held over a step (its own torque events are switched off), as the foreign plant does."""
    from nfexp.fmu.cosim import cosimulate

    res = experiment("third-party-plant", [f"cosim.plant.variables={json.dumps(IDENTITY)}", "cosim.plant.parameters={}",
                                           "cosim.plant.signals={}", "cosim.plant.angles=absolute",
                                           "cosim.plant.torques=generalised", *sets])
    rec = {}
    r = cosimulate(res, str(ctl), str(ours), folder=folder, record=rec)
    assert not rec["cosim"]["plant"]["evaluates_torques"] or not res.disturbances
    return r


def test_the_third_party_plant_cosimulates_through_the_mapping_alone(fmus, tmp_path):
    theirs, ours, ctl = fmus
    out = tmp_path / "res"
    r = _invoke("cosim", EXP, "--plant", theirs, "--controller", ctl, "--out", out, "-q")
    assert r.exit_code == 0, r.output
    folder = next(out.glob("third-party-plant/*"))
    got = pd.read_parquet(folder / "timeseries.parquet")
    rec = json.loads((folder / "run.json").read_text())
    assert rec["status"] == "ok" and rec["cosim"]["plant"]["conventions"]["angles"] == "relative"
    ref = _ours_held(ours, ctl, folder=tmp_path / "ref").signals
    assert len(got) == len(ref) == 10001
    # the same arm to round-off (degrees and back, F = 2 R lam and back) until 5.5 s; the adaptive
    # loop amplifies round-off after 6 s (as it does any 1-ulp change: measured 2.5e-8 rad, 1.1e-3 N/m at 10 s)
    early = got.t.to_numpy() <= 5.5
    for c, tol, tol_all in (("q1", 1e-11, 1e-6), ("q2", 1e-11, 1e-6), ("dq1", 1e-9, 1e-4), ("lam", 1e-9, 1e-2),
                            ("u1", 1e-9, 1e-2), ("u2", 1e-9, 1e-2)):
        d = np.abs(got[c].to_numpy() - ref[c].to_numpy())
        assert d[early].max() <= tol and d.max() <= tol_all, (c, d[early].max(), d.max())
    # the step on joint 2 reached their load inputs as motor torques: tau_d2 logged, the arm moved by it
    assert got.loc[got.t >= 4.0, "tau_d2"].eq(0.3).all()
    m = json.loads((folder / "metrics.json").read_text())
    assert m["h_max"] is None and "h not recorded" in m["nulls"]["h_max"]      # they give no h: not invented
    assert m["e_rms"] is not None and m["force_err_rms_pct"] < 10


ONE_SECOND = ["simulation.t_end=1.0", "disturbances=[]"]


@pytest.fixture(scope="module")
def with_every_convention(fmus, tmp_path_factory):
    """The 1 s runs every case below compares with (the same for each: a co-simulation is a function
    of its FMUs and its experiment): our plant held, and theirs through the whole mapping."""
    from nfexp.fmu.cosim import cosimulate

    theirs, ours, ctl = fmus
    d = tmp_path_factory.mktemp("conventions")
    ref = _ours_held(ours, ctl, ONE_SECOND, folder=d / "ref")
    return ref, cosimulate(experiment("third-party-plant", ONE_SECOND), str(ctl), str(theirs), folder=d / "y")


@pytest.mark.parametrize("drop", [
    "cosim.plant.angles=absolute", "cosim.plant.torques=generalised", "cosim.plant.signals.q1={unit: deg}",
    "cosim.plant.signals.lam={unit: N}", "cosim.plant.signals.q2={}", 'cosim.plant.parameters={l1: arm.l1, l2: arm.l2, '
    'R: arm.R, a1: arm.a1, a2: arm.a2, a3: arm.a3, a4: arm.a4, a5: arm.a5, a6: arm.a6, a7: arm.a7}'])
def test_every_convention_of_the_mapping_is_needed(fmus, with_every_convention, tmp_path, drop):
    """Without any one of them (the offset, the sign, the unit, relative angles, motor torques, the
    initial state set in their convention) the run is another one, or diverges."""
    from nfexp.fmu.cosim import cosimulate

    theirs, ours, ctl = fmus
    ref, got_all = with_every_convention
    got = cosimulate(experiment("third-party-plant", ONE_SECOND + [drop]), str(ctl), str(theirs), folder=tmp_path / "x")
    if got.status == "ok":
        n = min(len(got.signals), len(ref.signals))
        assert np.max(np.abs(got.signals.q1.to_numpy()[:n] - ref.signals.q1.to_numpy()[:n])) > 1e-4
    assert got_all.status == "ok"
    assert np.max(np.abs(got_all.signals.q1.to_numpy() - ref.signals.q1.to_numpy())) < 1e-11


def test_a_convention_on_an_unmapped_signal_or_a_wrong_unit_is_exit_2(fmus, tmp_path):
    theirs, _, _ = fmus
    for bad, says in (("cosim.plant.signals.h={scale: 2.0}", "cosim.plant.signals.h: h is not mapped"),
                      ("cosim.plant.signals.lam={unit: deg}", "cosim.plant.signals.lam.unit"),
                      ("cosim.plant.signals.q1={scale: 0}", "cosim.plant.signals.q1.scale"),
                      ("cosim.controller.angles=relative", "a convention of the plant side only"),
                      ("cosim.controller.torques=motor", "a convention of the plant side only"),
                      ("cosim.controller.signals={q1: {unit: deg}}", "a convention of the plant side only")):
        r = _invoke("validate", EXP, "--set", f"cosim.plant.fmu={theirs}", "--set", bad)
        assert r.exit_code == 2 and says in r.stderr, r.stderr
