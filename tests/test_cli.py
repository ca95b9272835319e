"""The ``nfexp`` command line: exit codes, one line per problem, nothing written on bad input,
run folders (never overwritten, diverged runs kept), ``validate`` and ``schema``."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

import _forkcli
from nfexp.cli import app
from nfexp.prepare import resolve
from nfexp.config import Experiment, dump_yaml, load_experiment

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = ROOT / "experiments" / "headline.yaml"
SHORT = ["--set", "simulation.t_end=0.5"]

runner = CliRunner()

RUN_KEYS = {"status", "nfexp_version", "git_commit", "packages", "seed", "started_utc", "wall_s"}
METRIC_KEYS = {"e_rms", "e_max", "e_rms_last", "e_max_last", "force_err_rms_pct", "force_err_max_pct",
               "h_max", "effort_rms", "wall_s", "sim_s", "realtime_factor"}


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def run_folders(out: Path) -> list[Path]:
    return sorted(p.parent for p in out.glob("*/*/run.json") if not p.parent.is_symlink())    # not the latest link


def assert_bad_input(result, out: Path | None = None, n: int = 1) -> list[str]:
    """Exit 2, ``n`` lines ``error: ...`` on stderr, nothing on stdout, no traceback, nothing written."""
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert isinstance(result.exception, SystemExit), result.exception  # not an uncaught error
    assert "Traceback" not in result.output
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == n, lines
    assert all(ln.startswith("error: ") for ln in lines), lines
    if out is not None:
        assert not out.exists() or not any(out.iterdir()), list(out.rglob("*"))
    return lines


# ----------------------------------------------------------------------------- bad input

BAD_FILES = [
    # (id, yaml text, path, value as shown, line)
    ("yaml-syntax", "name: x\nplant:\n  m1: 1\n   m2: 2\n", "YAML syntax error", None, 4),
    ("unknown-key", "name: x\ncontroller:\n  gains:\n    K_X: 3\n", "controller.gains.K_X", "= 3", 4),
    ("wrong-type", "name: x\ncontroller:\n  gains:\n    K_F: fast\n", "controller.gains.K_F", "= 'fast'", 4),
    ("wrong-type-in-list", "controller:\n  gains:\n    K_D: [1, abc]\n", "controller.gains.K_D[1]", "= 'abc'", 3),
    ("out-of-range", "name: x\ncontroller:\n  gains:\n    K_F: -1\n", "controller.gains.K_F", "= -1", 4),
    ("unreachable-radius", "name: x\nconstraint:\n  radius: 0.9\n", "constraint.radius", "= 0.9", 3),
    ("mass-not-pd", "name: x\nplant: {a1: 1.0, a2: 2.0, a3: 1.0, a4: 0.1, a5: 0.1, a6: 5.0, a7: 1.0}\n",
     "plant", "a2=2.0", 2),
    ("disturbance-unknown-type", "name: x\ndisturbances:\n  - type: kick\n    t: 1\n",
     "disturbances[0].type", "= 'kick'", 3),
    ("empty", "", "empty", None, None),
    ("top-level-list", "- a\n- b\n", "mapping", "[a, b]", 1),
]


@pytest.mark.parametrize("text,path,value,line", [b[1:] for b in BAD_FILES], ids=[b[0] for b in BAD_FILES])
def test_run_bad_file(tmp_path, text, path, value, line):
    f = tmp_path / "exp.yaml"
    f.write_text(text)
    out = tmp_path / "out"
    (msg,) = assert_bad_input(invoke("run", f, "--out", out, *SHORT), out)
    assert msg.startswith(f"error: {f}:{line}: " if line else f"error: {f}: "), msg
    assert path in msg, msg
    if value:
        assert value in msg, msg


def test_validate_bad_file(tmp_path):
    f = tmp_path / "exp.yaml"
    f.write_text("controller:\n  gains:\n    K_F: -1\n")
    (msg,) = assert_bad_input(invoke("validate", f))
    assert msg == f"error: {f}:3: controller.gains.K_F = -1: Input should be greater than or equal to 0"


def test_run_missing_file(tmp_path):
    out = tmp_path / "out"
    (msg,) = assert_bad_input(invoke("run", tmp_path / "nope.yaml", "--out", out), out)
    assert "nope.yaml" in msg and "cannot read" in msg


def test_run_several_problems(tmp_path):
    f = tmp_path / "exp.yaml"
    f.write_text("name: x\nplant:\n  m1: -1\n  mm: 2\ncontroller:\n  gains:\n    K_F: x\n")
    out = tmp_path / "out"
    lines = assert_bad_input(invoke("run", f, "--out", out), out, n=3)
    assert any(ln.startswith(f"error: {f}:3: plant.m1 = -1: ") for ln in lines), lines
    assert any(ln.startswith(f"error: {f}:4: plant.mm = 2: unknown key") for ln in lines), lines
    assert any(ln.startswith(f"error: {f}:7: controller.gains.K_F = 'x': ") for ln in lines), lines


@pytest.mark.parametrize("item,expect", [
    ("controller.gains.K_X=1", "controller.gains.K_X"),
    ("controller.gainz.K_F=1", "controller.gainz.K_F"),
    ("nosuch=1", "nosuch"),
    ("controller.gains.K_F=-2", "controller.gains.K_F = -2"),
    ("controller.gains.K_D=[5]", "controller.gains.K_D"),
    ("controller.gains.K_D[0]=abc", "controller.gains.K_D[0] = 'abc'"),
    ("controller.gains.K_D[2]=3", "out of range"),
    ("constraint.radius=0.05", "constraint.radius = 0.05"),
    ("simulation.t_end", "expected path.to.key=value"),
])
def test_run_bad_set(tmp_path, item, expect):
    out = tmp_path / "out"
    (msg,) = assert_bad_input(invoke("run", HEADLINE, "--out", out, "--set", item), out)
    assert msg.startswith("error: --set"), msg
    assert expect in msg, msg


def test_run_several_bad_sets(tmp_path):
    out = tmp_path / "out"
    res = invoke("run", HEADLINE, "--out", out, "--set", "plant.m1=0", "--set", "simulation.bogus=1")
    lines = assert_bad_input(res, out, n=2)
    assert any("plant.m1 = 0" in ln for ln in lines) and any("simulation.bogus" in ln for ln in lines)


def test_out_that_is_a_file(tmp_path):
    out = tmp_path / "afile"
    out.write_text("")
    (msg,) = assert_bad_input(invoke("run", HEADLINE, "--out", out, *SHORT))
    assert str(out) in msg
    assert out.read_text() == ""


def test_real_process_bad_input_has_no_traceback(tmp_path):
    f = tmp_path / "exp.yaml"
    f.write_text("controller:\n  gains:\n    K_F: [1, 2]\n")
    out = tmp_path / "out"
    p = _forkcli.run([sys.executable, "-m", "nfexp.cli", "run", str(f), "--out", str(out),
                      "--set", "simulation.t_end=0.5", "--set", "controller.gains.K_X=3"],
                     capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stdout == "" and "Traceback" not in p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 2, lines
    assert any(ln.startswith(f"error: {f}:3: controller.gains.K_F = [1, 2]: ") for ln in lines), lines
    assert any(ln.startswith("error: --set controller.gains.K_X") for ln in lines), lines
    assert not out.exists()


# ----------------------------------------------------------------------------- validate / schema

def test_validate_ok():
    res = invoke("validate", HEADLINE)
    assert res.exit_code == 0, res.output
    assert res.stdout.startswith("ok: ") and "headline" in res.stdout


def test_validate_resolved_loads_again():
    res = invoke("validate", HEADLINE, "--resolved", "--set", "controller.gains.K_D=[5,5]")
    assert res.exit_code == 0, res.output
    again = load_experiment(text=res.stdout)
    assert again == resolve(load_experiment(HEADLINE, sets=["controller.gains.K_D=[5,5]"]))
    assert again.controller.gains.K_D == (5.0, 5.0)
    assert again.controller.compensator.subsystems  # resolved: the rule base is written out


def test_schema_is_json_schema():
    """What `nfexp schema` prints is a JSON Schema that agrees with the loader, as an editor uses it:
    every shipped experiment (and its resolved form) validates, and files the loader refuses for a
    type, a bound, an enum or an unknown key are refused by it too."""
    import jsonschema

    res = invoke("schema")
    assert res.exit_code == 0
    s = json.loads(res.stdout)
    jsonschema.Draft202012Validator.check_schema(s)
    v = jsonschema.Draft202012Validator(s)
    for p in sorted((ROOT / "experiments").glob("*.yaml")):
        data = yaml.safe_load(p.read_text())
        assert not list(v.iter_errors(data)), p.name
        resolved = yaml.safe_load(dump_yaml(resolve(load_experiment(p))))
        assert not list(v.iter_errors(resolved)), p.name
    for bad in ("controller: {gains: {K_F: -1}}", "controller: {gains: {K_X: 1}}",
                "reference: {path: {profile: sideways}}", "simulation: {t_end: fast}",
                "disturbances: [{type: kick}]"):
        assert list(v.iter_errors(yaml.safe_load(bad))), bad


def test_schema_markdown_has_every_field():
    from test_config import schema_field_paths  # the same walk of the JSON Schema

    res = invoke("schema", "--markdown")
    assert res.exit_code == 0
    md = res.stdout
    for path, variant in schema_field_paths(Experiment.model_json_schema()):
        if variant is None:
            assert f"`{path}`" in md or f"**{path}**" in md, path
        elif not path.endswith(".type"):
            assert f"| {variant} | `{path.rsplit('.', 1)[-1]}` |" in md, (variant, path)


# ----------------------------------------------------------------------------- runs

def test_run_writes_a_complete_folder(tmp_path):
    out = tmp_path / "out"
    sets = ["simulation.t_end=0.5", "seed=7", "controller.gains.K_D=[5,5]", "controller.gains.K_F=0.5",
            "simulation.initial.theta_error=0.01"]
    res = invoke("run", HEADLINE, "--out", out, *[a for s in sets for a in ("--set", s)])
    assert res.exit_code == 0, (res.output, res.exception)
    (folder,) = run_folders(out)
    assert folder.parent.name == "headline"
    for name in ("config.resolved.yaml", "timeseries.parquet", "rulebase.parquet", "metrics.json", "run.json"):
        assert (folder / name).is_file(), name

    record = json.loads((folder / "run.json").read_text())
    assert RUN_KEYS <= set(record), RUN_KEYS - set(record)
    assert record["status"] == "ok"
    assert record["seed"] == 7
    assert isinstance(record["packages"], dict) and record["packages"]
    assert record["wall_s"] > 0
    from nfexp import __version__
    assert record["nfexp_version"] == __version__

    metrics = json.loads((folder / "metrics.json").read_text())
    assert METRIC_KEYS <= set(metrics), METRIC_KEYS - set(metrics)
    assert metrics["sim_s"] == pytest.approx(0.5)
    for k in ("e_rms", "e_max", "h_max", "effort_rms", "wall_s", "realtime_factor"):
        assert isinstance(metrics[k], float) and math.isfinite(metrics[k]), k
    assert metrics["e_max"] >= metrics["e_rms"] > 0  # started off the reference

    # the overrides reached the run, and the resolved file round-trips
    resolved = load_experiment(folder / "config.resolved.yaml")
    assert resolved == resolve(load_experiment(HEADLINE, sets=sets))
    assert dump_yaml(resolved) == (folder / "config.resolved.yaml").read_text()
    assert resolved.controller.gains.K_D == (5.0, 5.0) and resolved.controller.gains.K_F == 0.5
    assert resolved.simulation.t_end == 0.5

    ts = pd.read_parquet(folder / "timeseries.parquet")
    assert len(ts) == round(0.5 / resolved.simulation.dt) + 1
    assert ts["t"].iloc[-1] == pytest.approx(0.5)


def test_run_never_overwrites(tmp_path):
    out = tmp_path / "out"
    first = invoke("run", HEADLINE, "--out", out, "-q", *SHORT)
    assert first.exit_code == 0, first.output
    (folder1,) = run_folders(out)
    assert first.stdout.strip() == str(folder1)
    before = {p.name: p.read_bytes() for p in folder1.iterdir()}
    second = invoke("run", HEADLINE, "--out", out, "-q", *SHORT)
    assert second.exit_code == 0, second.output
    folders = run_folders(out)
    assert len(folders) == 2 and folder1 in folders
    assert second.stdout.strip() != first.stdout.strip()
    assert {p.name: p.read_bytes() for p in folder1.iterdir()} == before


def test_diverged_run_keeps_what_it_computed(tmp_path):
    out = tmp_path / "out"
    res = invoke("run", HEADLINE, "--out", out, *SHORT, "--set", "controller.gains.K_D=[1e4,1e4]")
    assert res.exit_code == 1, (res.output, res.exception)
    assert isinstance(res.exception, SystemExit)
    assert "diverged" in res.output
    (folder,) = run_folders(out)
    record = json.loads((folder / "run.json").read_text())
    assert record["status"] == "diverged"
    assert "diverged" in record["message"]
    assert RUN_KEYS <= set(record)
    ts = pd.read_parquet(folder / "timeseries.parquet")
    assert len(ts) >= 1
    t_last = ts["t"].iloc[-1]
    assert t_last < 0.5  # stopped early ...
    assert t_last == pytest.approx(record["t_stop"])  # ... and kept every row up to the stop
    assert len(ts) == round(t_last / 0.001) + 1
    metrics = json.loads((folder / "metrics.json").read_text())
    assert METRIC_KEYS <= set(metrics)
    assert metrics["sim_s"] == pytest.approx(t_last)


def test_diverged_by_speed_limit(tmp_path):
    out = tmp_path / "out"
    res = invoke("run", HEADLINE, "--out", out, "-q", *SHORT,
                 "--set", "simulation.limits.speed=1e-6", "--set", "simulation.initial.dtheta=0.5")
    assert res.exit_code == 1, (res.output, res.exception)
    (folder,) = run_folders(out)
    assert json.loads((folder / "run.json").read_text())["status"] == "diverged"
    assert (folder / "timeseries.parquet").is_file()


def test_written_resolved_config_runs_again(tmp_path):
    out = tmp_path / "out"
    assert invoke("run", HEADLINE, "--out", out, "-q", *SHORT).exit_code == 0
    (folder,) = run_folders(out)
    again = invoke("run", folder / "config.resolved.yaml", "--out", out, "-q")
    assert again.exit_code == 0, again.output
    folders = run_folders(out)
    assert len(folders) == 2
    a, b = (pd.read_parquet(f / "timeseries.parquet") for f in folders)
    pd.testing.assert_frame_equal(a, b)  # a run is a pure function of its resolved file
    ya, yb = (yaml.safe_load((f / "config.resolved.yaml").read_text()) for f in folders)
    assert ya == yb


# ----------------------------------------------------------------------------- the record of a run


def test_command_line_is_recorded_only_when_typed(tmp_path):
    """run.json holds the command the user typed (the nfexp program), and none from Python."""
    from nfexp.runs import run_to_folder

    out = tmp_path / "out"
    p = _forkcli.run([sys.executable, "-m", "nfexp.cli", "run", str(HEADLINE), "--out", str(out), "-q",
                      "--set", "simulation.t_end=0.05"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    rec = json.loads((Path(p.stdout.strip()) / "run.json").read_text())
    assert rec["command"] == f"nfexp run {HEADLINE} --out {out} -q --set simulation.t_end=0.05"
    run = run_to_folder(load_experiment(HEADLINE, sets=["simulation.t_end=0.05"]), tmp_path / "py")
    assert json.loads((run.folder / "run.json").read_text())["command"] is None


def test_provenance_is_asked_once_per_process(monkeypatch, tmp_path):
    """git is asked once in a process, however many runs it makes (a sweep's worker makes many)."""
    import nfexp.runs.provenance as prov
    from nfexp.runs import run_to_folder

    calls = []
    real = prov.subprocess.run
    monkeypatch.setattr(prov.subprocess, "run", lambda *a, **k: calls.append(a) or real(*a, **k))
    prov.git_commit.cache_clear()
    for i in range(3):
        run_to_folder(load_experiment(HEADLINE, sets=["simulation.t_end=0.02"]), tmp_path / str(i))
    assert 1 <= len(calls) <= 2            # rev-parse (and status when in a repository), once
    commit = prov.git_commit()
    head = real(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    assert commit is None or commit.split("-")[0] == head


def test_set_reaches_a_section_the_file_leaves_out(tmp_path):
    """--set controller.model.l1=0.42 on the headline file (which has no controller.model): only the
    controller's belief changes; the plant keeps l1 = 0.4."""
    out = tmp_path / "out"
    res = invoke("run", HEADLINE, "--out", out, "-q", *SHORT, "--set", "controller.model.l1=0.42")
    assert res.exit_code == 0, res.output
    (folder,) = run_folders(out)
    cfg = yaml.safe_load((folder / "config.resolved.yaml").read_text())
    assert cfg["controller"]["model"]["l1"] == 0.42 and cfg["plant"]["l1"] == 0.4
    rec = json.loads((folder / "run.json").read_text())
    assert rec["nominal_lumped"]["a1"] != rec["lumped"]["a1"]        # m2 l1^2 believed with l1 = 0.42
    assert rec["nominal_lumped"]["a4"] == rec["lumped"]["a4"]


def test_latest_link_and_last(tmp_path, monkeypatch):
    """Each experiment's results folder has a latest link to its newest run; plot and report --last use it."""
    out = tmp_path / "res"
    made = []
    for t_end in (0.3, 0.4):
        r = invoke("run", HEADLINE, "--out", out, "-q", "--set", f"simulation.t_end={t_end}")
        assert r.exit_code == 0, r.output
        made.append(Path(r.stdout.strip()))
    first, second = made
    assert sorted(run_folders(out)) == sorted(made)
    link = out / "headline" / "latest"
    assert link.is_symlink() and link.resolve() == second.resolve() and not Path(link.readlink()).is_absolute()
    r = invoke("plot", "--last", out, "-o", tmp_path / "f")
    assert r.exit_code == 0 and len(r.stdout.split()) == 4, r.output
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results").symlink_to(out)
    r = invoke("report", "--last", "-o", tmp_path / "r.html")
    assert r.exit_code == 0, r.output
    assert second.name in (tmp_path / "r.html").read_text() and first.name not in (tmp_path / "r.html").read_text()
    # a user's own file called latest is never replaced
    (out / "other").mkdir()
    (out / "other" / "latest").write_text("mine")
    from nfexp.runs.folder import new_run_folder

    new_run_folder(out, "other")
    assert (out / "other" / "latest").read_text() == "mine"
    r = invoke("plot", "--last", tmp_path / "nowhere")
    assert r.exit_code == 2 and r.stderr.startswith("error: --last: no run found"), r.output


@pytest.mark.parametrize("raised, code, said", [
    (KeyboardInterrupt, 130, "interrupted: aborted at once (a second Ctrl-C); resume to complete the sweep"),
    (OSError(28, "No space left on device"), 1, "error: cannot write the sweep under /s/[x] ("),
])
def test_a_study_aborted_or_unwritable_exits_as_a_run_does(capsys, raised, code, said):
    """A sweep, study or tuning that a second Ctrl-C aborts or that cannot be written ends as
    ``nfexp run`` does (130 / 1, one line on stderr, the folder named as it is)."""
    from typer import Exit

    from nfexp.studies.cli import _campaign

    def run(*args, **kw):
        raise raised

    with pytest.raises((SystemExit, Exit)) as ex:           # what typer ends a command with, either way
        _campaign(run, None, "/s/[x]", None, True, 1, "n", "sweep", "resume to complete the sweep")
    assert getattr(ex.value, "exit_code", getattr(ex.value, "code", None)) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and said in err
