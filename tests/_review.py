"""Fixtures of the review tests: short real runs, and a sweep and a study folder around such runs.

The sweep and study folders follow the format nfexp.review reads (docs/review.md): a sweep folder
holds sweep.json and summary.parquet (one row per run: one column per swept parameter, every
metric, status, message, wall_s, run_dir), a study folder study.json and study.parquet
(scenario, controller, the metrics, status, run_dir); the run folders sit inside.  They are
written here, not by nfexp.studies, so these tests do not depend on it.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd
import pytest

from conftest import EXPERIMENTS

SHORT = ["simulation.t_end=0.6", "reference.path.duration=1.0", "reference.force.rise_time=0.2",
         "metrics.force_from=0.1", "metrics.last_window=0.2"]


@pytest.fixture(autouse=True, scope="session")
def _rerun_home(tmp_path_factory):
    """The rerun viewer writes analytics settings under XDG_CONFIG_HOME / XDG_DATA_HOME: keep them in a
    temp folder.  XDG_CACHE_HOME stays: zig keeps its compiled MinGW and macOS C runtimes there (a
    fresh cache costs minutes on the first Windows build of every FMU export a test makes)."""
    home = tmp_path_factory.mktemp("xdg")
    old = {k: os.environ.get(k) for k in ("XDG_CONFIG_HOME", "XDG_DATA_HOME")}
    for k in old:
        os.environ[k] = str(home / k.lower())
    yield
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def make_run(base: Path, name: str = "headline", sets=()):
    from nfexp import run_to_folder
    from nfexp.config import load_experiment

    exp = load_experiment(EXPERIMENTS / f"{name}.yaml", sets=SHORT + list(sets))
    run = run_to_folder(exp, base)
    assert run.status == "ok", run.message
    return run


@pytest.fixture(scope="session")
def runs(tmp_path_factory):
    """Three short runs: headline, the PD baseline and the paper's gains (run folders)."""
    base = tmp_path_factory.mktemp("runs")
    return [make_run(base, n).folder for n in ("headline", "baseline-pd", "paper")]


@pytest.fixture(scope="session")
def sweep(tmp_path_factory):
    """A 2 x 2 sweep of K_F and Lambda; the last run is marked failed with no metrics."""
    base = tmp_path_factory.mktemp("sweep")
    rows = []
    for kf in (0.5, 1.0):
        for lam in (2.0, 5.0):
            r = make_run(base / "runs", "headline", [f"controller.gains.K_F={kf}", f"controller.gains.Lambda={lam}"])
            rows.append({"controller.gains.K_F": kf, "controller.gains.Lambda": lam, **r.metrics,
                         "status": "ok", "message": r.message, "run_dir": str(r.folder.relative_to(base))})
    rows[-1].update({k: float("nan") for k in ("e_rms", "e_rms_last", "force_err_rms_pct")},
                    status="failed", message="marked failed by the test")
    pd.DataFrame(rows).to_parquet(base / "summary.parquet", index=False)
    (base / "sweep.json").write_text(json.dumps({"name": "kf-lambda", "axes": [
        {"path": "controller.gains.K_F", "values": [0.5, 1.0]},
        {"path": "controller.gains.Lambda", "values": [2.0, 5.0]}]}))
    return base


@pytest.fixture(scope="session")
def study(tmp_path_factory):
    """Two scenarios (nominal, a torque step) x two controllers (headline, PD baseline)."""
    base = tmp_path_factory.mktemp("study")
    rows = []
    scen = {"nominal": [], "torque-step": ["disturbances=[{type: torque_step, joint: 1, amplitude: 0.5, t_start: 0.2}]"]}
    for s, sets in scen.items():
        for c in ("headline", "baseline-pd"):
            r = make_run(base / "runs", c, sets)
            rows.append({"scenario": s, "controller": c, **r.metrics, "status": "ok",
                         "run_dir": str(r.folder.relative_to(base))})
    pd.DataFrame(rows).to_parquet(base / "study.parquet", index=False)
    (base / "study.json").write_text(json.dumps({"name": "robustness", "scenarios": list(scen),
                                                 "controllers": ["headline", "baseline-pd"], "baseline": "baseline-pd"}))
    return base


# ----------------------------------------------------------------------------- tables alone (no runs)
# What a reader sees of large sweeps and studies: tables shaped like nfexp.studies writes them, with
# made-up metric values (the figures' layout is tested on them; their data on the real folders above).

def write_log_sweep(base: Path) -> Path:
    """A 10-value log-spaced F_W x 3 force gains sweep with long paths, one run failed."""
    import numpy as np

    base.mkdir(parents=True, exist_ok=True)
    fw = np.logspace(0, 2, 10)
    rows = []
    for f in fw:
        for g in (0.0, 10.0, 30.0):
            rows.append({"controller.adaptation.F_W": f, "controller.adaptation.force_gain": g,
                         "e_rms": 2e-3 / f ** 0.3, "e_rms_last": 1e-3 / f ** 0.5, "e_max": 7e-3, "tip_err_rms_last": 1e-3 / f ** 0.5,
                         "force_err_rms_pct": 40.0 / (1 + g) / f ** 0.2, "force_err_max_pct": 50.0 / (1 + g),
                         "effort_rms": 3.0 + 0.01 * g, "h_max": 1e-15, "status": "ok", "message": "", "run_dir": ""})
    rows[-1].update(status="failed", force_err_rms_pct=float("nan"), tip_err_rms_last=float("nan"))
    pd.DataFrame(rows).to_parquet(base / "summary.parquet", index=False)
    (base / "sweep.json").write_text(json.dumps({"name": "adaptation-rates-and-force-gain", "axes": [
        {"name": "controller.adaptation.F_W", "paths": ["controller.adaptation.F_W"], "type": "grid", "values": list(fw)},
        {"name": "controller.adaptation.force_gain", "paths": ["controller.adaptation.force_gain"], "type": "grid",
         "values": [0.0, 10.0, 30.0]}]}))
    return base


def write_big_grid(base: Path) -> Path:
    """A 10 x 8 grid (a heat map of 80 cells per metric), long paths."""
    import numpy as np

    base.mkdir(parents=True, exist_ok=True)
    kd, lam = np.linspace(5, 50, 10), np.geomspace(0.5, 20, 8)
    rows = [{"controller.gains.K_D[0]": a, "controller.gains.Lambda": b, "e_rms_last": 1e-2 / (a * b),
             "tip_err_rms_last": 1.3e-2 / (a * b), "force_err_rms_pct": 100.0 / (a + b), "effort_rms": 2 + a / 50 + b / 20,
             "status": "ok", "run_dir": ""} for a in kd for b in lam]
    pd.DataFrame(rows).to_parquet(base / "summary.parquet", index=False)
    (base / "sweep.json").write_text(json.dumps({"name": "gains", "axes": [
        {"name": "controller.gains.K_D[0]", "type": "grid"}, {"name": "controller.gains.Lambda", "type": "grid"}]}))
    return base


BATTERY_SCENARIOS = ["none", "torque-step-q1", "torque-step-q2", "torque-sine", "torque-noise", "force-noise",
                     "payload-30pct", "model-plus20", "model-minus20", "link-calibration"]


def write_battery_study(base: Path) -> Path:
    """The default battery's shape: 10 scenarios x 5 controllers, the exact model at round-off
    where its model is right (ratios near 1e-12 to PD)."""
    base.mkdir(parents=True, exist_ok=True)
    ctrl = {"pd": 1.0, "exact": 0.1, "nf-paper": 0.03, "nf-pretrained": 0.01, "nf-force": 0.02}
    rows = []
    for i, s in enumerate(BATTERY_SCENARIOS):
        for c, r in ctrl.items():
            k = 1e-12 if (c == "exact" and s in ("none", "force-noise")) else r * (1 + 0.1 * i)
            rows.append({"scenario": s, "controller": c, "e_rms_last": 0.02 * k, "tip_err_rms_last": 0.021 * k,
                         "force_err_rms_pct": 45.0 * k, "force_err_max_pct": 54.0 * k, "effort_rms": 3.0,
                         "status": "ok", "run_dir": ""})
    pd.DataFrame(rows).to_parquet(base / "study.parquet", index=False)
    (base / "study.json").write_text(json.dumps({"name": "headline-disturb", "scenarios": BATTERY_SCENARIOS,
                                                 "controllers": list(ctrl), "baseline": "pd"}))
    return base


def write_tuning(base: Path, n: int = 30) -> Path:
    """A tuning folder as nfexp tune writes it (summary with trial, objective, feasible; sweep.json
    of kind tune with the searched ranges; optuna.db holding the same trials), made-up objectives."""
    import numpy as np
    import optuna

    base.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(3)
    kf, fw = np.exp(rng.uniform(np.log(0.05), np.log(1.0), n)), rng.uniform(1, 50, n)
    obj = 0.5 + 30 * kf ** 2 + 0.01 * fw
    feas = obj < 10
    rows = [{"controller.gains.K_F": a, "controller.adaptation.F_W": b, "trial": i, "objective": o, "feasible": bool(f),
             "force_err_rms_pct": o, "tip_err_rms_last": 1e-3 * (1 + a), "effort_rms": 3 + b / 100, "status": "ok",
             "run_dir": ""} for i, (a, b, o, f) in enumerate(zip(kf, fw, obj, feas))]
    pd.DataFrame(rows).to_parquet(base / "summary.parquet", index=False)
    axes = [{"name": "controller.gains.K_F", "type": "tune", "low": 0.05, "high": 1.0, "scale": "log"},
            {"name": "controller.adaptation.F_W", "type": "tune", "low": 1.0, "high": 50.0, "scale": "linear"}]
    (base / "sweep.json").write_text(json.dumps({"kind": "tune", "name": "tune-kf", "axes": axes,
                                                 "objective": {"force_err_rms_pct": 1.0}}))
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(storage=f"sqlite:///{base / 'optuna.db'}", study_name="tune-kf")
    dist = {"controller.gains.K_F": optuna.distributions.FloatDistribution(0.05, 1.0, log=True),
            "controller.adaptation.F_W": optuna.distributions.FloatDistribution(1.0, 50.0)}
    for a, b, o in zip(kf, fw, obj):
        study.add_trial(optuna.trial.create_trial(params={"controller.gains.K_F": a, "controller.adaptation.F_W": b},
                                                  distributions=dist, value=o))
    return base
