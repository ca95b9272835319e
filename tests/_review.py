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
    """The rerun viewer writes analytics settings under XDG_* / HOME: keep them in a temp folder."""
    home = tmp_path_factory.mktemp("xdg")
    old = {k: os.environ.get(k) for k in ("XDG_CONFIG_HOME", "XDG_DATA_HOME", "XDG_CACHE_HOME")}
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
                                                 "controllers": ["headline", "baseline-pd"]}))
    return base
