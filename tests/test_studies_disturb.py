"""Disturbance studies: the default battery gives every scenario x controller row
(:func:`check_default_battery`, on the README's command as tests/test_docs.py runs it); a user's
battery (YAML fragments) reaches the runs as the disturbances and controllers it names (checked
against their definitions in the runs' tables); the ratios to the PD baseline are the metrics'
quotients; resume and bad input as for sweeps."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from nfexp.cli import app
from nfexp.studies.disturb import DEFAULT_BATTERY, fragment_sets

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = ROOT / "experiments" / "headline.yaml"
SHORT = ["--set", "simulation.t_end=0.3", "--set", "metrics.force_from=0.1", "--set", "metrics.last_window=0.1",
         "--set", "reference.force.rise_time=0.2", "--set", "output.rulebase_every=50"]
runner = CliRunner()
FAST_YAML = getattr(yaml, "CSafeLoader", yaml.SafeLoader)   # libyaml's safe loader: the same documents, 130 of them


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def check_default_battery(out: Path, tmp_path: Path) -> None:
    """The study of the default battery in ``out`` has every scenario and controller.

    Called by tests/test_docs.py on the study of the README's ``nfexp disturb
    experiments/headline.yaml``, run there as written (130 runs of 10 s): the one run of the whole
    battery in the suite, not a second one with shorter runs here."""
    battery = yaml.safe_load(DEFAULT_BATTERY.read_text())
    t = pd.read_parquet(out / "study.parquet")
    assert len(t) == len(battery["scenarios"]) * len(battery["controllers"]) == 130
    assert set(zip(t.scenario, t.controller)) == {(s, c) for s in battery["scenarios"] for c in battery["controllers"]}
    # a controller may diverge under a scenario (at the tuned gains, the regressor law with the paper's
    # signal does on the compliant surface: docs/studies.md): then a located message, not a failure
    assert set(t.status) <= {"ok", "diverged"} and t.run_id.is_unique
    assert all("diverged at t = " in m for m in t.message[t.status == "diverged"])
    n_ok = int((t.status == "ok").sum())
    assert n_ok >= len(t) - len(battery["scenarios"])
    info = json.loads((out / "study.json").read_text())
    assert info["kind"] == "study" and info["baseline"] == "pd" and info["state"] == "complete"
    md = (out / "study.md").read_text()
    assert md.count("## ") == 4 and all(f"| {s} |" in md for s in battery["scenarios"])
    for _, row in t.iterrows():
        cfg = yaml.load((out / row.run_dir / "config.resolved.yaml").read_text(), Loader=FAST_YAML)
        assert cfg["name"] == f"{row.controller}.{row.scenario}"
        want = {"pd": "none", "exact": "exact", "regressor-force": "regressor", "rbf-force": "rbf"}.get(
            row.controller, row.controller if row.controller in ("regressor", "rbf") else "neuro_fuzzy")
        assert cfg["controller"]["compensator"]["type"] == want
    r = invoke("plot", out, "-o", tmp_path / "fig")
    assert r.exit_code == 0 and (tmp_path / "fig" / "study_bars.png").exists()
    r = invoke("report", out, "-o", tmp_path / "r.html")
    assert r.exit_code == 0 and f"130 runs, {n_ok} ok" in (tmp_path / "r.html").read_text()


BATTERY = {
    "baseline": "pd",
    "scenarios": {
        "none": {},
        "step": {"disturbances": [{"type": "torque_step", "joint": 2, "t_start": 0.1, "amplitude": 0.7}]},
        "calib": ["controller.model.l1=0.42"],
    },
    "controllers": {
        "pd": {"controller": {"compensator": {"type": "none"}, "robust": {"K_z": 0.0}}},
        "nf": {"controller": {"adaptation": {"force_gain": 30.0}}},
    },
}


@pytest.fixture(scope="module")
def own(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("own")
    f = tmp / "battery.yaml"
    f.write_text(yaml.safe_dump(BATTERY, sort_keys=False))
    out = tmp / "study"
    r = invoke("disturb", HEADLINE, "--scenarios", f, *SHORT, "--out", out, "--jobs", 2)
    assert r.exit_code == 0, (r.output, r.exception)
    return f, out, r


def test_fragments_reach_the_runs(own):
    _, out, _ = own
    t = pd.read_parquet(out / "study.parquet").set_index(["scenario", "controller"])
    assert len(t) == 6
    for c in ("pd", "nf"):
        sig = pd.read_parquet(out / t.loc[("step", c), "run_dir"] / "timeseries.parquet")
        on = sig.t >= 0.1 - 1e-12
        assert np.all(sig.tau_d2[on] == 0.7) and np.all(sig.tau_d2[~on] == 0.0) and np.all(sig.tau_d1 == 0.0)
        quiet = pd.read_parquet(out / t.loc[("none", c), "run_dir"] / "timeseries.parquet")
        assert np.all(quiet.tau_d2 == 0.0)
        cfg = yaml.safe_load((out / t.loc[("calib", c), "run_dir"] / "config.resolved.yaml").read_text())
        assert cfg["controller"]["model"]["l1"] == 0.42 and cfg["plant"]["l1"] == 0.4
    # the believed l1 moves the controller's theta_d by the change of the inverse kinematics (eq. 2.7):
    # theta_d = phi_d + atan2(l2 sin delta, l1 + l2 cos delta), cos delta = (R^2 - l1^2 - l2^2) / (2 l1 l2)
    def offset(l1, l2=0.3, R=0.5):
        d = math.acos((R * R - l1 * l1 - l2 * l2) / (2 * l1 * l2))
        return math.atan2(l2 * math.sin(d), l1 + l2 * math.cos(d))

    for c in ("pd", "nf"):
        a = pd.read_parquet(out / t.loc[("calib", c), "run_dir"] / "timeseries.parquet")
        b = pd.read_parquet(out / t.loc[("none", c), "run_dir"] / "timeseries.parquet")
        assert np.allclose(a.theta_d - b.theta_d, offset(0.42) - offset(0.4), atol=1e-12)


def test_the_table_gives_each_metric_and_its_ratio_to_pd(own):
    _, out, r = own
    t = pd.read_parquet(out / "study.parquet").set_index(["scenario", "controller"])
    md = (out / "study.md").read_text()
    block = md.split("## force error RMS [%]")[1].split("##")[0]
    row = next(ln for ln in block.splitlines() if ln.startswith("| step |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    pd_v, nf_v = t.loc[("step", "pd"), "force_err_rms_pct"], t.loc[("step", "nf"), "force_err_rms_pct"]
    assert cells[1] == f"{pd_v:.3g}"
    assert cells[2] == f"{nf_v:.3g} ({nf_v / pd_v:.2g}x)"
    assert "(ratio to pd)" in r.stdout


def test_selecting_controllers_and_scenarios_by_name(tmp_path):
    out = tmp_path / "s"
    r = invoke("disturb", HEADLINE, "--scenarios", "none,torque-step-q1", "--controllers", "pd,nf-force", *SHORT,
               "--out", out, "--jobs", 1)
    assert r.exit_code == 0, r.output
    t = pd.read_parquet(out / "study.parquet")
    assert sorted(zip(t.scenario, t.controller)) == [("none", "nf-force"), ("none", "pd"),
                                                     ("torque-step-q1", "nf-force"), ("torque-step-q1", "pd")]
    r2 = invoke("disturb", HEADLINE, "--scenarios", "none,torque-step-q1", "--controllers", "pd,nf-force", *SHORT,
                "--out", out, "--jobs", 1)
    assert r2.exit_code == 0 and "4 found finished" in r2.stdout


def test_fragment_sets_flatten_sections_and_keep_lists():
    assert fragment_sets({"controller": {"gains": {"K_F": 0.5}, "model": {"scale": {"a1": 1.2}}},
                          "disturbances": [{"type": "payload", "t": 1.0, "mass": 0.1}]}) == [
        "controller.gains.K_F=0.5", "controller.model.scale.a1=1.2",
        'disturbances=[{"type": "payload", "t": 1.0, "mass": 0.1}]']
    assert fragment_sets(["a.b=1"]) == ["a.b=1"] and fragment_sets(None) == []


def test_bad_batteries_exit_2_located(tmp_path):
    f = tmp_path / "b.yaml"
    f.write_text("scenarios:\n  ok: {}\n  bad:\n    disturbances: [{type: torque_step, joint: 3, amplitude: 1}]\n")
    r = invoke("disturb", HEADLINE, "--scenarios", f, "--out", tmp_path / "o")
    assert r.exit_code == 2, r.output
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {f}:3: ") and "(scenarios.bad)" in lines[0]
    assert not (tmp_path / "o").exists()
    r = invoke("disturb", HEADLINE, "--controllers", "pd,nobody", "--out", tmp_path / "o")
    assert r.exit_code == 2 and "error: --controllers nobody: no such controller" in r.stderr
    f.write_text("scenarios: {}\n")
    r = invoke("disturb", HEADLINE, "--scenarios", f, "--out", tmp_path / "o")
    assert r.exit_code == 2 and "give at least one" in r.stderr
    assert not (tmp_path / "o").exists()


def test_show_battery_prints_the_default():
    """The file itself, comments kept (the user copies and edits it), with the scenarios and the
    controllers of the manual's disturbance table (docs/studies.md: rows and columns) and the baseline first."""
    r = invoke("disturb", "--show-battery")
    assert r.exit_code == 0 and r.stdout == DEFAULT_BATTERY.read_text()
    b = yaml.safe_load(r.stdout)
    readme = (Path(__file__).resolve().parents[1] / "docs" / "studies.md").read_text()
    table = readme.split("<!-- disturb-table:start -->")[1].split("<!-- disturb-table:end -->")[0]
    rows = [ln.split("|")[1:-1] for ln in table.splitlines() if ln.startswith("| ") and "---" not in ln]
    head = [c.strip() for c in rows[0]]
    assert head[0] == "scenario" and head[1:] == list(b["controllers"]) and head[1] == b["baseline"]
    assert [c[0].strip() for c in rows[1:] if c[0].strip() != "scenario"][:len(b["scenarios"])] == list(b["scenarios"])


def _controller_of(path, sets=()):
    from nfexp.prepare import resolve
    from nfexp.config import dump_yaml, load_experiment

    return yaml.safe_load(dump_yaml(resolve(load_experiment(path, sets=list(sets)))))["controller"]


def _changed(a, b, prefix=""):
    """The dotted paths at which two nested dicts differ (lists compared whole)."""
    out = set()
    for k in set(a) | set(b):
        p = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(a.get(k), dict) and isinstance(b.get(k), dict):
            out |= _changed(a[k], b[k], p)
        elif a.get(k) != b.get(k):
            out.add(p)
    return out


def test_the_batterys_tuned_controllers_are_the_shipped_experiments_and_studies():
    """Issue 19's head to head at tuned gains: the battery's regressor-force and rbf-force on the
    headline base resolve to exactly experiments/regressor.yaml's and rbf.yaml's controller (the
    gains their tuning studies found); the plain variants differ only in force_gain = 0 (the paper's
    signal); nf-force-tuned changes the headline's controller only where tune-neuro-fuzzy.yaml searches."""
    battery = yaml.safe_load(DEFAULT_BATTERY.read_text())["controllers"]
    exps = ROOT / "experiments"
    # the regressor law does not read F_W (its rate is Gamma: nfexp.models.controller.regressor_derivative),
    # which the headline sets and regressor.yaml leaves at its default
    unread = {"regressor": {"adaptation.F_W"}, "rbf": set()}
    for law in ("regressor", "rbf"):
        shipped = _controller_of(exps / f"{law}.yaml")
        force = _controller_of(HEADLINE, fragment_sets(battery[f"{law}-force"]))
        assert _changed(force, shipped) == unread[law], law
        plain = _controller_of(HEADLINE, fragment_sets(battery[law]))
        assert _changed(plain, force) == {"adaptation.force_gain"} and plain["adaptation"]["force_gain"] == 0.0
    tune = yaml.safe_load((exps / "sweeps" / "tune-neuro-fuzzy.yaml").read_text())
    searched = set()
    for p in tune["params"]:
        for path in (p["path"] if isinstance(p["path"], list) else [p["path"]]):
            searched.add(path.removeprefix("controller.").split("[")[0])
    tuned = _controller_of(HEADLINE, fragment_sets(battery["nf-force-tuned"]))
    moved = _changed(tuned, _controller_of(HEADLINE))
    assert moved and moved <= searched, moved - searched
    for p in tune["params"]:                     # each tuned value inside the study's range
        for path in (p["path"] if isinstance(p["path"], list) else [p["path"]]):
            v = yaml.safe_load(yaml.safe_dump(tuned))
            for tok in path.removeprefix("controller.").replace("[", ".").replace("]", "").split("."):
                v = v[int(tok)] if tok.isdigit() else v[tok]
            assert p["low"] <= v <= p["high"], (path, v)


@pytest.mark.parametrize("keep", ["full", "decimated", "summary"])
def test_keep_decides_what_a_disturbance_study_writes(tmp_path, keep):
    """--keep as a sweep's: full, a run folder each and study.parquet; decimated, the dataset with
    the series (at --decimate-hz: rows 1 / 50 s apart here); summary, the dataset's summary only.
    The table (study.md's numbers) is the same whatever is kept."""
    from nfexp.studies.dataset import read_series, read_summary

    out = tmp_path / keep
    r = invoke("disturb", HEADLINE, *SHORT, "--scenarios", "none,torque-sine", "--controllers", "pd,nf-paper",
               "--keep", keep, "--decimate-hz", 50, "--out", out, "--jobs", 1, "-q")
    assert r.exit_code == 0, (r.output, r.exception)
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    if keep == "full":
        assert {"runs", "study.parquet"} <= set(names) and "summary" not in names
        t = pd.read_parquet(out / "study.parquet")
    else:
        assert "runs" not in names and "study.parquet" not in names
        assert ("timeseries" in names) == (keep == "decimated")
        t = read_summary(out)
        assert json.loads((out / "study.json").read_text())["keep"] == keep
    assert len(t) == 4 and set(t.status) == {"ok"} and "| none |" in (out / "study.md").read_text()
    if keep == "decimated":
        ser = read_series(out, str(t["run_id"].iloc[0]))
        assert np.allclose(np.diff(ser["t"].to_numpy()), 0.02)
