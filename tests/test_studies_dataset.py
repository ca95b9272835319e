"""Studies that keep one dataset (``keep: summary | decimated``, issue 17): checked against the same
runs made in full (run folders, written by the other path), against the decimation rule, after a
``kill -9`` mid-study (every run in the dataset exactly once), with failed, diverged and
environmental failures, through fsspec's ``memory://``, and through the review commands.

Short runs keep this file fast.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

import _forkcli
from nfexp.cli import app
from nfexp.studies import plan as plan_mod
from nfexp.studies.dataset import Dataset, decimation, read_series, read_summary

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = ROOT / "experiments" / "headline.yaml"
SHORT = ["simulation.t_end=0.4", "reference.path.duration=1.0", "reference.force.rise_time=0.2",
         "metrics.force_from=0.1", "metrics.last_window=0.2"]
runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def sweep_file(tmp: Path, name: str = "s.yaml", **extra) -> Path:
    body = {"base": str(HEADLINE), "set": SHORT,
            "axes": [{"path": "controller.gains.K_F", "values": [0.5, 1.0, 1.5]},
                     {"path": "controller.gains.Lambda", "values": [2, 5]}], **extra}
    f = tmp / name
    f.write_text(yaml.safe_dump(body, sort_keys=False))
    return f


def files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file() and p.name != ".lock")


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """The same 6-run sweep kept decimated (at 200 Hz) and in full."""
    tmp = tmp_path_factory.mktemp("pair")
    dec, full = tmp / "dec", tmp / "full"
    r = invoke("sweep", sweep_file(tmp, keep="decimated", decimate_hz=200), "--out", dec, "--jobs", 2, "-q")
    assert r.exit_code == 0, r.output
    r = invoke("sweep", sweep_file(tmp, "f.yaml", keep="full"), "--out", full, "--jobs", 1, "-q")
    assert r.exit_code == 0, r.output
    return dec, full


def test_the_summary_is_one_read_and_matches_the_runs_made_in_full(pair):
    dec, full = pair
    t = pd.read_parquet(dec / "summary").set_index("run_id")
    f = pd.read_parquet(full / "summary.parquet").set_index("run_id")
    assert len(t) == 6 and t.index.is_unique and set(t.index) == set(f.index)   # the same run ids
    assert list(t.columns[:2]) == ["controller.gains.K_F", "controller.gains.Lambda"]
    assert t["controller.gains.Lambda"].dtype == np.int64 and t["controller.gains.K_F"].dtype == np.float64
    f = f.loc[t.index]
    assert (t["status"] == f["status"]).all() and set(t["status"]) == {"ok"}
    for m in ("e_rms", "e_max", "force_err_rms_pct", "h_max", "effort_rms", "tip_err_rms_last", "lam_peak"):
        # the same kernel rows; sums over chunks cut where each run's timing put them
        np.testing.assert_allclose(t[m].to_numpy(), f[m].to_numpy(), rtol=1e-9, err_msg=m)
    assert (t["samples"] == f["samples"]).all() and (t["run_dir"] == "").all()
    assert (t["kernel_wall_s"] > 0).all() and (t["wall_s"] >= t["kernel_wall_s"]).all()


def test_the_time_series_are_every_kth_row_of_the_full_runs(pair):
    dec, full = pair
    f = pd.read_parquet(full / "summary.parquet").set_index("run_id")
    k = decimation(200, 0.001, 1)
    assert k == 5
    ts = pd.read_parquet(dec / "timeseries")
    assert set(ts["run_id"]) == set(f.index)
    for rid in f.index:
        mine = pd.read_parquet(dec / "timeseries", filters=[("run_id", "==", rid)]).drop(columns=["run_id"])
        theirs = pd.read_parquet(full / f.loc[rid, "run_dir"] / "timeseries.parquet")
        want = theirs.iloc[::k].reset_index(drop=True)
        assert list(mine.columns) == list(theirs.columns)
        np.testing.assert_array_equal(mine.to_numpy(), want.to_numpy())       # bit for bit
        assert np.allclose(np.diff(mine["t"]), 1 / 200)
        assert read_series(dec, rid).equals(mine)


def test_files_grow_with_batches_not_runs(pair):
    dec, full = pair
    got = [p.relative_to(dec).as_posix() for p in files(dec)]
    assert sorted(got) == ["configs/part-000001.parquet", "plan.json", "summary/part-000001.parquet", "sweep.json",
                           "timeseries/part-000001.parquet"]
    assert len(files(full)) > 6 * 5                    # a folder of five files per run
    info = json.loads((dec / "sweep.json").read_text())
    assert info["keep"] == "decimated" and info["dataset"]["batches"] == 1 and info["state"] == "complete"


def test_decimation_rule():
    assert decimation(100, 0.001, 1) == 10
    assert decimation(100, 0.001, 5) == 2
    assert decimation(5000, 0.001, 1) == 1             # above the log's rate: every row
    assert decimation(30, 0.001, 1) == 33


def test_keep_summary_stores_no_series_and_a_resume_recomputes_nothing(tmp_path):
    f = sweep_file(tmp_path, keep="summary", batch_runs=4)
    out = tmp_path / "o"
    r = invoke("sweep", f, "--out", out, "--jobs", 1, "-q")
    assert r.exit_code == 0, r.output
    assert not (out / "timeseries").exists() and len(list((out / "summary").iterdir())) == 2    # 4 + 2 runs
    before = {p: p.stat().st_mtime_ns for p in files(out / "summary")}
    r = invoke("sweep", f, "--out", out, "--jobs", 1)
    assert r.exit_code == 0 and "6 found finished" in r.stdout, r.output
    assert {p: p.stat().st_mtime_ns for p in files(out / "summary")} == before
    r = invoke("sweep", sweep_file(tmp_path, "g.yaml", keep="decimated", batch_runs=4), "--out", out, "--jobs", 1)
    assert r.exit_code == 2 and "definition differs" in r.output            # another keep is another study


def test_a_killed_batch_is_dropped_and_its_runs_run_again_once(tmp_path):
    """The parts of a batch without its summary part (killed between them) and temporary files are
    removed on resume; the committed rows are kept as they are."""
    d = Dataset(tmp_path, ["x"], {"x": "float"}, keep="decimated", batch_runs=2)
    assert d.recover() == {}
    cols = ["t", "e"]
    for i in range(2):
        d.add({"x": float(i), "run_id": f"r{i}", "status": "ok"}, (cols, np.full((3, 2), float(i))), "{}")
    d.commit()
    d.add({"x": 9.0, "run_id": "r9", "status": "ok"}, (cols, np.zeros((3, 2))), "{}")
    d._put("timeseries", 2, lambda f: f.write(b"half a batch"))               # killed before its summary part
    (tmp_path / "summary" / ".part-000002-dead.parquet.partial").write_bytes(b"torn")
    e = Dataset(tmp_path, ["x"], {"x": "float"}, keep="decimated")
    rows = e.recover()
    assert sorted(rows) == ["r0", "r1"] and e.next_batch == 2
    assert sorted(p.name for p in files(tmp_path)) == ["part-000001.parquet"] * 3
    assert read_series(tmp_path, "r1")["e"].tolist() == [1.0, 1.0, 1.0]


def test_sigkill_then_resume_every_run_exactly_once(tmp_path):
    n = 16
    f = tmp_path / "k.yaml"
    f.write_text(yaml.safe_dump({"base": str(HEADLINE), "set": ["simulation.t_end=6.0"], "keep": "decimated",
                                 "batch_runs": 2,
                                 "axes": [{"path": "controller.gains.K_F", "values": f"linspace(0.5,1.5,{n})"}]}))
    out = tmp_path / "s"
    p = _forkcli.Popen([sys.executable, "-m", "nfexp.cli", "sweep", str(f), "--out", str(out), "--jobs", "1", "-q"],
                       cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    t0 = time.monotonic()
    while len(list((out / "summary").glob("part-*.parquet")) if (out / "summary").exists() else []) < 2:
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < 180, "the sweep did not get going"
        time.sleep(0.02)
    os.killpg(p.pid, signal.SIGKILL)                   # the sweep and its worker, mid-study
    p.communicate(timeout=30)
    done = read_summary(out)
    assert 4 <= len(done) < n and done["run_id"].is_unique
    kept = {q: q.stat().st_mtime_ns for q in files(out / "summary")}
    r = invoke("sweep", f, "--out", out, "--jobs", 1)
    assert r.exit_code == 0, r.output
    t = pd.read_parquet(out / "summary")
    assert len(t) == n and t["run_id"].is_unique and set(t["status"]) == {"ok"}
    assert all(q.stat().st_mtime_ns == m for q, m in kept.items())      # committed batches untouched
    ts = pd.read_parquet(out / "timeseries", columns=["run_id", "t"])
    assert set(ts["run_id"]) == set(t["run_id"])
    assert (ts.groupby("run_id").size() == 601).all()                  # 6 s at 100 Hz, each run once


def test_failed_and_diverged_runs_are_recorded_with_their_reason(tmp_path, monkeypatch):
    from nfexp.layout import PC
    from nfexp.sim.engine import Simulation

    real = Simulation.advance

    def advance(self, n):                   # (a lean run reads its gains from the plan's packed block)
        K_F, Lambda = self.pk.controller.P[PC.K_F], self.pk.controller.P[PC.Lambda]
        if K_F == 1.5:
            raise RuntimeError("boom at K_F 1.5")
        if K_F == 1.0 and Lambda == 5:
            raise MemoryError("no memory for K_F 1 Lambda 5")
        return real(self, n)

    monkeypatch.setattr(Simulation, "advance", advance)             # the pool's workers are forks: patched too
    f = sweep_file(tmp_path, keep="decimated", set=SHORT + ["simulation.limits.force=5"])
    out = tmp_path / "o"
    r = invoke("sweep", f, "--out", out, "--jobs", 1, "-q")
    assert r.exit_code == 1, r.output                                # a run failed
    t = pd.read_parquet(out / "summary").set_index(["controller.gains.K_F", "controller.gains.Lambda"])
    assert len(t) == 5                                             # the environmental failure is not committed
    assert set(t.loc[1.5, "status"]) == {"failed"} and all("boom at K_F 1.5" in m for m in t.loc[1.5, "message"])
    diverged = t[t["status"] == "diverged"]
    assert len(diverged) and all("diverged at t" in m for m in diverged["message"])
    info = json.loads((out / "sweep.json").read_text())
    assert [x["message"] for x in info["retry"]] == ["MemoryError: no memory for K_F 1 Lambda 5"]
    monkeypatch.setattr(Simulation, "advance", real)
    r = invoke("sweep", f, "--out", out, "--jobs", 1, "-q")          # the resume retries it (and only it)
    t = pd.read_parquet(out / "summary")
    assert len(t) == 6 and t["run_id"].is_unique
    assert json.loads((out / "sweep.json").read_text())["retry"] == []


def test_the_dataset_through_fsspec_memory():
    """Nothing assumes a POSIX path: the same batches on fsspec's in-memory filesystem."""
    import fsspec

    root = "memory://nfexp-test-dataset"
    fs = fsspec.filesystem("memory")
    if fs.exists("/nfexp-test-dataset"):
        fs.rm("/nfexp-test-dataset", recursive=True)
    d = Dataset(root, ["k"], {"k": "int"}, keep="decimated", batch_runs=2)
    assert d.recover() == {}
    for i in range(3):
        d.add({"k": i, "run_id": f"id{i}", "status": "ok", "e_rms": 0.1 * i}, (["t"], np.arange(4.0)[:, None] + i), '{"a": 1}')
        if d.due():
            d.commit()
    d.commit()
    t = read_summary(root)
    assert t["run_id"].tolist() == ["id0", "id1", "id2"] and t["batch"].tolist() == [1, 1, 2]
    assert read_series(root, "id2")["t"].tolist() == [2.0, 3.0, 4.0, 5.0]
    assert sorted(fs.ls("/nfexp-test-dataset/summary", detail=False)) == [
        "/nfexp-test-dataset/summary/part-000001.parquet", "/nfexp-test-dataset/summary/part-000002.parquet"]
    again = Dataset(root, ["k"], {"k": "int"})
    assert sorted(again.recover()) == ["id0", "id1", "id2"] and again.next_batch == 3
    fs.rm("/nfexp-test-dataset", recursive=True)


def test_full_run_plot_and_report_of_a_dataset_run(pair, tmp_path):
    dec, _ = pair
    t = pd.read_parquet(dec / "summary")
    rid = t["run_id"].iloc[0]
    r = invoke("sweep", "--full-run", rid[:6], dec, "-q")
    assert r.exit_code == 0, r.output
    folder = Path(r.stdout.strip())
    assert folder == dec / "runs" / "headline" / rid
    full = pd.read_parquet(folder / "timeseries.parquet")
    mine = read_series(dec, rid)
    np.testing.assert_array_equal(mine.to_numpy(), full.iloc[::5].to_numpy())   # the same run, in full
    assert (folder / "rulebase.parquet").exists() and json.loads((folder / "run.json").read_text())["status"] == "ok"
    r = invoke("sweep", "--full-run", "nosuchid", dec)
    assert r.exit_code == 2 and "no finished run 'nosuchid'" in r.output
    r = invoke("report", dec, "--run", rid[:8], "-o", tmp_path / "r.html")
    assert r.exit_code == 0, r.output
    page = (tmp_path / "r.html").read_text()
    assert rid in page and "<img" in page and "K_F" in page
    r = invoke("plot", dec, "--run", rid, "-o", tmp_path / "figs")
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["arm_path.png", "fig4_reference.png",
                                                                      "fig5_control.png", "fig6_adaptation.png"]
    r = invoke("plot", dec, "--run", "zz")
    assert r.exit_code == 2 and "no run 'zz'" in r.output
    r = invoke("report", dec, "-o", tmp_path / "s.html")             # the sweep's own report reads the dataset
    assert r.exit_code == 0 and "controller.gains.K_F" in (tmp_path / "s.html").read_text()


def test_full_run_of_a_sweep_kept_in_full_reads_its_run_folder(pair):
    _, full = pair
    t = pd.read_parquet(full / "summary.parquet")
    rid, rd = t["run_id"].iloc[-1], t["run_dir"].iloc[-1]
    r = invoke("sweep", "--full-run", rid, full, "-q")
    assert r.exit_code == 0, r.output
    again = Path(r.stdout.strip())
    assert again == full / "runs" / "headline" / f"{rid}-2"          # the next attempt: nothing overwritten
    pd.testing.assert_frame_equal(pd.read_parquet(again / "timeseries.parquet"),
                                  pd.read_parquet(full / rd / "timeseries.parquet"))
    r = invoke("sweep", "--full-run", rid, full)                     # as nfexp run: its summary, its record
    third = full / "runs" / "headline" / f"{rid}-3"
    assert r.exit_code == 0 and "headline: ok" in r.stdout and "e_rms" in r.stdout and "run folder:" in r.stdout, r.output
    rec = json.loads((third / "run.json").read_text())
    assert rec["status"] == "ok"


def test_bad_keep_options_are_refused(tmp_path):
    r = invoke("sweep", HEADLINE, "-p", "controller.gains.K_F=1,2", "--keep", "folders")
    assert r.exit_code == 2 and "--keep 'folders': Input should be 'summary', 'decimated' or 'full'" in r.output
    r = invoke("sweep", HEADLINE, "-p", "controller.gains.K_F=1,2", "--keep", "decimated", "--decimate-hz", "0")
    assert r.exit_code == 2 and "--decimate-hz 0: Input should be greater than 0" in r.output
    r = invoke("sweep", sweep_file(tmp_path, keep="everything"), "--dry-run")
    assert r.exit_code == 2 and "keep" in r.output
    assert not any(tmp_path.glob("results*"))


def test_the_reference_spans_memo_is_the_uncached_computation():
    """resolve's spans are memoised on the reference's own slots of P (a sweep of gains evaluates
    its reference once): a changed gain hits the memo with the same spans as computed afresh, a
    changed path misses it and gets its own."""
    import importlib

    from nfexp.prepare.pack import controller_params
    from nfexp.config.loader import load_experiment

    rmod = importlib.import_module("nfexp.prepare.resolve")      # (nfexp.prepare.resolve is also the function)
    rmod._RANGES.clear()
    spans = []
    for sets in (["controller.gains.K_F=0.5"], ["controller.gains.K_F=2"], ["reference.path.end_deg=60"]):
        exp = load_experiment(HEADLINE, sets=sets)
        got = rmod.signal_ranges(exp)
        assert got == rmod._signal_ranges(controller_params(exp), exp.reference.path, None)
        spans.append(got)
    assert spans[0] == spans[1] and len(rmod._RANGES) == 2 and spans[2]["theta"] != spans[0]["theta"]


def test_a_lean_run_of_the_plans_blocks_is_the_run_that_validates_and_packs_its_config():
    """The plan ships its packed blocks and the sections a lean run reads (pickled) to a local
    worker, which runs them instead of validating the config JSON and packing it again: with noise
    streams (whose state the pickle carries) and a swept gain, the status, metrics and kept rows are
    those of the same task from its config JSON, bit for bit; a task that checks its id (a Dask
    worker's) never reads them."""
    import pickle

    from nfexp.studies.expand import Point
    from nfexp.studies.plan import Base
    from nfexp.studies.plan import lean_view
    from nfexp.studies.worker import execute_lean

    sets = SHORT + ["disturbances=[{type: torque_noise, joint: 2, rms: 0.3, bandwidth: 40.0}, "
                    "{type: force_noise, rms: 0.5, bandwidth: 200.0}]"]
    base = Base(str(HEADLINE), HEADLINE.read_text())
    spec = plan_mod._build_one(base, sets, Point(0, {"K_F": 0.7}, ["controller.gains.K_F=0.7"], {}), {}, None)[0]
    view, pk = lean_view(spec.lean)
    assert pk.disturbances.streams and view.name == "headline" and view.simulation.t_end == 0.4
    task = {"index": 0, "run_id": spec.run_id, "config": spec.config, "mode": spec.mode, "keep": "decimated",
            "decimate_hz": 200.0}
    shipped = execute_lean({**task, "lean": spec.lean, "check_id": False})
    from_json = execute_lean({**task, "check_id": False})
    checks = execute_lean({**task, "lean": pickle.dumps(None), "check_id": True})     # (would fail if read)
    timing = ("wall_s", "realtime_factor")
    assert shipped["status"] == from_json["status"] == checks["status"] == "ok", shipped["message"]
    for other in (from_json, checks):
        assert {k: v for k, v in shipped["metrics"].items() if k not in timing} == \
            {k: v for k, v in other["metrics"].items() if k not in timing}
        assert shipped["series"][1].tobytes() == other["series"][1].tobytes() and shipped["name"] == other["name"]


def test_a_sweep_keeps_the_decimated_dataset_by_default(tmp_path):
    """No keep in the file, none on the command line: one dataset (no run folder, no
    summary.parquet), its series at the default 100 Hz: rows 0.01 s apart (the log's rows are
    dt * every apart), and ``--keep full`` on the same file gives the run folders instead."""
    from nfexp.prepare import prepare

    f = sweep_file(tmp_path)
    out = tmp_path / "o"
    r = invoke("sweep", f, "--out", out, "--jobs", 1, "-q")
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "configs", "plan.json", "summary", "sweep.json", "timeseries"]
    assert json.loads((out / "sweep.json").read_text())["keep"] == "decimated"
    s = read_summary(out)
    assert len(s) == 6
    exp, _ = prepare(HEADLINE, sets=SHORT)
    ser = read_series(out, str(s["run_id"].iloc[0]))
    assert np.allclose(np.diff(ser["t"].to_numpy()), 0.01) and exp.simulation.dt * exp.output.every < 0.01
    full = tmp_path / "full"
    r = invoke("sweep", f, "--keep", "full", "--out", full, "--jobs", 1, "-q")
    assert r.exit_code == 0, r.output
    assert (full / "summary.parquet").exists() and len(list(full.glob("runs/*/*/timeseries.parquet"))) == 6
    assert not (full / "timeseries").exists()
