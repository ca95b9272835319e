"""The cosim: mapping against plants written elsewhere (issue 15 §5): optional outputs in any
combination, experiment events a plant cannot take refused before anything is written, metrics
of signals never recorded null with that reason, bad parameter maps and names caught by
``nfexp validate`` with cosim's own messages, and ``--set`` reaching keys with dots.

The third-party plant here is our plant FMU exported under other names (the names are all the
master sees); the plant in other conventions (relative angles, motor torques, newtons, degrees) is
in test_cosim_convention.py.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import EXPERIMENTS, experiment

runner = CliRunner()
SAMPLED = ["simulation.controller=sampled"]
RENAME = {"u1": "drive.torque[1]", "u2": "drive.torque[2]", "tau_d1": "load.torque[1]", "tau_d2": "load.torque[2]",
          "q1": "joint.q[1]", "q2": "joint.q[2]", "dq1": "joint.qd[1]", "dq2": "joint.qd[2]",
          "lam": "contact.lambda", "ddq1": "joint.qdd[1]", "ddq2": "joint.qdd[2]", "x": "tip.x", "y": "tip.y",
          "h": "constraint.residual", "phi": "tip.phi", "F_tip": "contact.force",
          **{f"a{i}": f"arm.a[{i}]" for i in range(1, 8)}}
CORE = ("u1", "u2", "tau_d1", "tau_d2", "q1", "q2", "dq1", "dq2", "lam")
PARAMS = {f"a{i}": f"arm.a[{i}]" for i in range(1, 8)}


def _invoke(*args, **kw):
    from nfexp.cli import app

    return runner.invoke(app, [str(a) for a in args], **kw)


@pytest.fixture(scope="module")
def theirs(tmp_path_factory):
    """Our plant of headline-disturbed (which has a payload: change_1.* parameters) under other names."""
    from nfexp.fmu.export import export_fmu

    d = tmp_path_factory.mktemp("theirs")
    return export_fmu(experiment("headline-disturbed"), "plant", d / "their.fmu", 2, rename=RENAME,
                      platforms=("host",)).path


def _sets(path, variables, params=PARAMS, extra=()):
    return SAMPLED + [f"cosim.plant.fmu={path}", f"cosim.plant.variables={json.dumps(variables)}",
                      f"cosim.plant.parameters={json.dumps(params)}", *extra]


@pytest.mark.parametrize("optional", [("h",), ("x", "y", "h"), ("F_tip",), ("ddq2", "phi"),
                                      ("ddq1", "ddq2", "x", "y", "h", "phi", "F_tip"), ()])
def test_any_combination_of_optional_plant_outputs_maps(theirs, tmp_path, optional):
    """h alone gave IndexError (index 9 ... size 6), x, y, h gave index 8 ... size 8: only a
    prefix of the read list worked.  Each mapped output equals our Python plant's; the others are NaN."""
    from nfexp.fmu.cosim import cosimulate

    variables = {k: RENAME[k] for k in CORE + optional}
    end = ["simulation.t_end=0.3", "disturbances=[]"]
    got = cosimulate(experiment("headline", _sets(theirs, variables, extra=end)), "python", None, folder=tmp_path / "a")
    ref = cosimulate(experiment("headline", SAMPLED + end), "python", "python", folder=tmp_path / "b")
    assert got.status == "ok", got.message
    for c in ("q1", "q2", "dq1", "lam", "u1"):
        assert np.array_equal(got.signals[c].to_numpy(), ref.signals[c].to_numpy()), c
    for c in ("x", "y", "h", "ddq1", "ddq2", "F_tip"):
        if c in optional:
            assert np.array_equal(got.signals[c].to_numpy(), ref.signals[c].to_numpy()), c
        else:
            assert got.signals[c].isna().all(), c


def test_an_event_the_plant_cannot_take_is_refused_with_nothing_written(theirs, tmp_path):
    """headline-disturbed's payload at 5 s was silently dropped (exit 0, 1.43 N/m off from 5 s)."""
    variables = {k: RENAME[k] for k in CORE}
    f = tmp_path / "exp.yaml"
    f.write_text((EXPERIMENTS / "headline-disturbed.yaml").read_text())
    out = tmp_path / "res"
    args = ["--set", f"cosim.plant.variables={json.dumps(variables)}", "--set", f"cosim.plant.parameters={json.dumps(PARAMS)}",
            "--set", "simulation.controller=sampled"]
    r = _invoke("cosim", f, "--controller", "python", "--plant", theirs, "--out", out, *args)
    assert r.exit_code == 2, r.output
    lines = [x for x in r.stderr.splitlines() if x.startswith("error")]
    assert len(lines) == 1 and "disturbances[1] (payload at t = 5 s)" in lines[0] and "change_1.t" in lines[0], r.stderr
    assert not out.exists()
    # validate says the same, before any run
    r = _invoke("validate", f, "--set", f"cosim.plant.fmu={theirs}", *args)
    assert r.exit_code == 2 and "disturbances[1] (payload at t = 5 s)" in r.stderr
    # a plant that has the segment parameters takes the event: mapped, the run is our plant's
    seg = {f"change_1.{c}": f"change_1.{c}" for c in ["t"] + [f"a{i}" for i in range(1, 8)]}
    # and the torque step as the plant's own event, evaluated at its stage times (else it comes in
    # through tau_d, held over a step, and differs from the Python plant at its edge)
    from nfexp.fmu.interface import TORQUE_COLUMNS

    seg.update({f"torque_1.{c}": f"torque_1.{c}" for c in TORQUE_COLUMNS})
    sets = _sets(theirs, variables, {**PARAMS, **seg}, ["simulation.t_end=5.1"])
    from nfexp.fmu.cosim import cosimulate

    got = cosimulate(experiment("headline-disturbed", sets), "python", None, folder=tmp_path / "a")
    ref = cosimulate(experiment("headline-disturbed", SAMPLED + ["simulation.t_end=5.1"]), "python", "python",
                     folder=tmp_path / "b")
    assert got.status == "ok"
    assert np.array_equal(got.signals["lam"].to_numpy(), ref.signals["lam"].to_numpy())


def test_metrics_of_an_unmapped_signal_are_null_with_that_reason(theirs, tmp_path):
    """h unmapped gave h_max: 0.0 and tip errors null as "non-finite (the run diverged)"."""
    variables = {k: RENAME[k] for k in CORE}
    out = tmp_path / "res"
    r = _invoke("cosim", EXPERIMENTS / "headline.yaml", "--controller", "python", "--out", out, "-q",
                *[x for s in _sets(theirs, variables, extra=["simulation.t_end=0.5"]) for x in ("--set", s)])
    assert r.exit_code == 0, r.output
    m = json.loads(next(out.glob("headline/*/metrics.json")).read_text())
    assert m["h_max"] is None and "h not recorded" in m["nulls"]["h_max"]
    for k in ("tip_err_rms_last", "tip_err_max_last"):
        assert m[k] is None and "not recorded" in m["nulls"][k] and "diverged" not in m["nulls"][k]
    assert m["e_rms"] > 0 and m["effort_rms"] > 0 and "e_rms" not in m["nulls"]   # what was recorded is measured


def test_a_parameter_map_our_plant_cannot_use_is_exit_2_with_nothing_written(theirs, tmp_path):
    """parameters: {m1: ...} exited 1 after writing a run folder."""
    variables = {k: RENAME[k] for k in CORE}
    out = tmp_path / "res"
    for cmd in ("cosim", "validate"):
        extra = ["--controller", "python", "--out", out] if cmd == "cosim" else []
        r = _invoke(cmd, EXPERIMENTS / "headline.yaml", *extra,
                    *[x for s in _sets(theirs, variables, {"m1": "arm.a[1]"}) for x in ("--set", s)])
        assert r.exit_code == 2, (cmd, r.output)
        lines = [x for x in r.stderr.splitlines() if x.startswith("error")]
        assert len(lines) == 1 and lines[0].startswith("error: cosim.plant.parameters.m1:") and "a1" in lines[0]
    assert not out.exists()


@pytest.mark.parametrize("bad, says", [
    ({"q1": "joint.q[9]"}, "cosim.plant.variables.q1 = 'joint.q[9]'"),        # a mistyped name
    ({"h": "joint.qd[1x]"}, "cosim.plant.variables.h = 'joint.qd[1x]'"),      # an optional one too
    ({"q1": "drive.torque[1]", "u1": "joint.q[1]"}, "'joint.q[1]' is output in the FMU"),   # causality
    ({"h": "load.torque[1]", "tau_d1": None}, "'load.torque[1]' is input in the FMU"),
])
def test_validate_checks_the_mapped_fmu_as_cosim_does(theirs, tmp_path, bad, says):
    """validate passed a mistyped FMU variable name that cosim then rejected."""
    variables = {k: v for k, v in {**{k: RENAME[k] for k in CORE}, **bad}.items() if v is not None}
    variables = {k: v for k, v in variables.items() if not (k.startswith("tau") and "tau_d1" not in variables)}
    msgs = []
    for cmd in ("validate", "cosim"):
        extra = ["--controller", "python", "--out", tmp_path / "res"] if cmd == "cosim" else []
        r = _invoke(cmd, EXPERIMENTS / "headline.yaml", *extra,
                    *[x for s in _sets(theirs, variables) for x in ("--set", s)])
        assert r.exit_code == 2, (cmd, r.output)
        msgs.append([x for x in r.stderr.splitlines() if x.startswith("error")])
    assert msgs[0] == msgs[1] and len(msgs[0]) == 1 and says in msgs[0][0], msgs
    assert not (tmp_path / "res").exists()


def test_set_reaches_a_key_with_dots_in_double_quotes(theirs, tmp_path):
    exp = experiment("headline", ['cosim.plant.values."solver.substeps"=10', 'cosim.plant.values."arm.a[2]"=0.5',
                                  'cosim.plant.parameters."change_1.t"=change_1.t'])
    assert exp.cosim.plant.values == {"solver.substeps": 10.0, "arm.a[2]": 0.5}
    assert exp.cosim.plant.parameters == {"change_1.t": "change_1.t"}
    # without the quotes the dots are sections: values.solver is not a number (a located error)
    r = _invoke("validate", EXPERIMENTS / "headline.yaml", "--set", "cosim.plant.values.solver.substeps=10")
    assert r.exit_code == 2 and "cosim.plant.values.solver" in r.stderr
    # the value set through a quoted key reaches the FMU: a8 does not exist, arm.a[2] does
    variables = {k: RENAME[k] for k in CORE}
    from nfexp.fmu.cosim import cosimulate

    base = _sets(theirs, variables, extra=["simulation.t_end=0.2", "disturbances=[]"])
    a = cosimulate(experiment("headline", base), "python", None, folder=tmp_path / "a")
    b = cosimulate(experiment("headline", base + ['cosim.plant.values."arm.a[2]"=0.05']), "python", None,
                   folder=tmp_path / "b")
    assert a.status == b.status == "ok"
    assert not np.array_equal(a.signals["q1"].to_numpy(), b.signals["q1"].to_numpy())


def test_a_mapped_signal_must_be_a_real():
    """The type check of check_variables (our plant FMU has no Integer to map by mistake: a
    description made here)."""
    from types import SimpleNamespace as V

    from nfexp.fmu.checks import check_variables
    from nfexp.fmu.sides import CosimError

    md = V(modelVariables=[V(name="q", valueReference=0, type="Real", causality="output"),
                           V(name="mode", valueReference=1, type="Integer", causality="output"),
                           V(name="tau", valueReference=2, type="Float64", causality="input")])
    check_variables(md, "x.fmu", "plant", {"q1": "q", "u1": "tau"}, ["u1"], ["q1"])
    with pytest.raises(CosimError, match="'mode' is a Integer in the FMU but the plant exchanges h as a Real"):
        check_variables(md, "x.fmu", "plant", {"q1": "q", "u1": "tau", "h": "mode"}, ["u1"], ["q1", "h"])
