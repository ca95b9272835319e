"""The steps after a simulation (the Rerun recording, any ``after`` hook) never leave a lie behind:
whatever one raises, the run keeps the status the simulation earned, its metrics and rows, and
run.json records the step as failed with the exception's type and message; a sweep's row keeps
its metrics.  The recording is made to raise an exception type nothing expects."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from nfexp.cli import app

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = ROOT / "experiments" / "headline.yaml"
SHORT = ["--set", "simulation.t_end=0.3", "--set", "metrics.force_from=0.1", "--set", "metrics.last_window=0.1"]


class Unexpected(Exception):
    """No code of nfexp knows this type."""


def _explode(*a, **k):
    raise Unexpected("the recording broke in a way nobody planned for")


def _record(folder: Path) -> dict:
    return json.loads((folder / "run.json").read_text())


def test_a_recording_that_raises_leaves_ok_and_recording_failed(tmp_path, monkeypatch):
    import nfexp.review.rerun as rerun

    monkeypatch.setattr(rerun, "write_recording", _explode)
    r = CliRunner().invoke(app, ["run", str(HEADLINE), "--rerun", "--out", str(tmp_path), "-q", *SHORT])
    assert r.exit_code == 0, (r.output, r.exception)
    folder = Path(r.stdout.strip().splitlines()[-1])
    rec = _record(folder)
    assert rec["status"] == "ok" and rec["t_stop"] > 0.29
    assert rec["recording"]["status"] == "failed"
    assert rec["recording"]["error"] == "Unexpected"
    assert "nobody planned for" in rec["recording"]["message"]
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["sim_s"] > 0.29
    assert len(pd.read_parquet(folder / "timeseries.parquet")) == rec["rows"] > 0
    assert not (folder / "run.rrd").exists()


def test_any_after_hook_that_raises_is_recorded_and_the_others_still_run(tmp_path):
    from nfexp.prepare import resolve
    from nfexp.config import load_experiment
    from nfexp.runs import run_to_folder

    exp = resolve(load_experiment(HEADLINE, sets=[s for s in SHORT if s != "--set"]))
    ran = []
    run = run_to_folder(exp, tmp_path, after={"first": lambda f, e: 1 / 0,
                                              "second": lambda f, e: ran.append(f) or {"status": "ok"}})
    assert run.status == "ok" and run.metrics["sim_s"] > 0.29
    rec = _record(run.folder)
    assert rec["first"]["status"] == "failed" and rec["first"]["error"] == "ZeroDivisionError"
    assert rec["second"] == {"status": "ok"} and ran == [run.folder]


def test_the_rerun_setting_without_a_recording_step_says_skipped(tmp_path):
    from nfexp.prepare import resolve
    from nfexp.config import load_experiment
    from nfexp.runs import run_to_folder

    exp = resolve(load_experiment(HEADLINE, sets=["output.rerun=true", "simulation.t_end=0.1"]))
    run = run_to_folder(exp, tmp_path)
    assert run.status == "ok"
    assert _record(run.folder)["recording"]["status"] == "skipped"
    assert not (run.folder / "run.rrd").exists()


def test_a_sweep_keeps_its_rows_metrics_when_every_recording_raises(tmp_path, monkeypatch):
    """The local pool forks its workers from this process, so they inherit the broken recording."""
    import nfexp.review.rerun as rerun

    monkeypatch.setattr(rerun, "write_recording", _explode)
    out = tmp_path / "sweep"
    r = CliRunner().invoke(app, ["sweep", str(HEADLINE), "-p", "controller.gains.K_F=0.5,1", *SHORT,
                                 "--set", "output.rerun=true", "--out", str(out), "--jobs", "2", "--keep", "full"])
    assert r.exit_code == 0, (r.output, r.exception)
    t = pd.read_parquet(out / "summary.parquet")
    assert len(t) == 2 and set(t["status"]) == {"ok"}
    assert t["force_err_rms_pct"].notna().all() and (t["force_err_rms_pct"] > 0).all()
    recs = [json.loads(p.read_text()) for p in out.glob("runs/*/*/run.json")]
    assert len(recs) == 2
    for rec in recs:
        assert rec["status"] == "ok" and rec["recording"]["error"] == "Unexpected"


@pytest.mark.parametrize("keep", ["decimated", "summary"])
def test_a_sweep_that_keeps_no_run_folders_refuses_a_recording(tmp_path, keep):
    """A recording is written into a run folder: a sweep keeping only the dataset (the default,
    decimated) cannot make it, so output.rerun: true is refused (exit 2, one located line, nothing
    written) instead of being dropped without a word."""
    out = tmp_path / "sweep"
    r = CliRunner().invoke(app, ["sweep", str(HEADLINE), "-p", "controller.gains.K_F=0.5,1", *SHORT,
                                 "--set", "output.rerun=true", "--out", str(out), "--jobs", "1", "--keep", keep])
    assert r.exit_code == 2, (r.output, r.exception)
    assert "output.rerun: true (in 2 of 2 runs)" in r.output and "--keep full" in r.output
    assert "Traceback" not in r.output
    assert not out.exists() or not any(p.name in ("summary", "timeseries", "runs") for p in out.iterdir())
