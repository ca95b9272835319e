"""Sweeps that run: the folder and its table against the run folders and the physics of the
runs, resume (nothing finished recomputed), a changed definition refused, --force, the failure
policy (diverged, raised, --fail-fast), Ctrl-C, SIGKILL and resume, --status, and the review's
``nfexp plot`` / ``nfexp report`` on a real sweep.  These are sweeps of ``keep: full`` (a run
folder each: ``--keep full``, see ``FULL``); the default, ``keep: decimated`` (one dataset), is
tested in test_studies_dataset.py.

Short runs (0.3 - 0.6 s simulated) keep this file fast.
"""
from __future__ import annotations

import json
import math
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

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = ROOT / "experiments" / "headline.yaml"
FULL = ["--keep", "full"]
SHORT = [*FULL, "--set", "simulation.t_end=0.6", "--set", "reference.path.duration=1.0", "--set",
         "reference.force.rise_time=0.2", "--set", "metrics.force_from=0.1", "--set", "metrics.last_window=0.2"]
GRID = ["-p", "controller.gains.K_F=0.5,1", "-p", "controller.gains.Lambda=2,5"]
runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def table(folder: Path) -> pd.DataFrame:
    return pd.read_parquet(folder / "summary.parquet")


def records(folder: Path) -> dict[Path, dict]:
    return {p.parent: json.loads(p.read_text()) for p in sorted(folder.glob("runs/*/*/run.json"))}


@pytest.fixture(scope="module")
def grid_sweep(tmp_path_factory):
    """A 2 x 2 sweep of K_F and Lambda on 2 workers."""
    out = tmp_path_factory.mktemp("grid") / "sweep"
    r = invoke("sweep", HEADLINE, *GRID, *SHORT, "--out", out, "--jobs", 2)
    assert r.exit_code == 0, (r.output, r.exception)
    return out, r


def test_the_summary_has_one_typed_row_per_run(grid_sweep):
    out, _ = grid_sweep
    t = table(out)
    assert len(t) == 4 and t["run_id"].is_unique
    assert list(t.columns[:2]) == ["controller.gains.K_F", "controller.gains.Lambda"]
    assert t["controller.gains.K_F"].dtype == np.float64 and t["status"].tolist() == ["ok"] * 4
    assert sorted(zip(t["controller.gains.K_F"], t["controller.gains.Lambda"])) == [(0.5, 2), (0.5, 5), (1, 2), (1, 5)]
    for _, row in t.iterrows():
        run = out / row["run_dir"]
        cfg = yaml.safe_load((run / "config.resolved.yaml").read_text())
        assert cfg["controller"]["gains"]["K_F"] == row["controller.gains.K_F"]
        assert cfg["controller"]["gains"]["Lambda"] == row["controller.gains.Lambda"]
        assert run.name == row["run_id"] and json.loads((run / "run.json").read_text())["status"] == "ok"
        # the metrics against the run's own table: force error RMS for t >= force_from, e RMS
        sig = pd.read_parquet(run / "timeseries.parquet")
        w = sig[sig.t >= 0.1 - 1e-12]
        f = 100 * math.sqrt(np.mean(w.lam_err ** 2)) / math.sqrt(np.mean(w.lam_d ** 2))
        assert row["force_err_rms_pct"] == pytest.approx(f, rel=1e-12)
        assert row["e_rms"] == pytest.approx(math.sqrt(np.mean(sig.e ** 2)), rel=1e-12)
        assert row["wall_s"] > row["kernel_wall_s"] > 0


def test_the_swept_gain_acts_on_the_physics(grid_sweep):
    """Projected on the constraint, lam - lam_d = J (M q'' + ... - f_hat) / ((1 + K_F) |J|^2): at the
    same Lambda, the force error with K_F = 1 is smaller than with K_F = 0.5 (the larger loop gain)."""
    t = table(grid_sweep[0])
    for lam in (2.0, 5.0):
        a = t[(t["controller.gains.K_F"] == 0.5) & (t["controller.gains.Lambda"] == lam)]["force_err_rms_pct"].item()
        b = t[(t["controller.gains.K_F"] == 1.0) & (t["controller.gains.Lambda"] == lam)]["force_err_rms_pct"].item()
        assert b < a


def test_sweep_json_records_definition_versions_and_progress(grid_sweep):
    out, _ = grid_sweep
    info = json.loads((out / "sweep.json").read_text())
    assert info["kind"] == "sweep" and info["state"] == "complete"
    assert [a["name"] for a in info["axes"]] == ["controller.gains.K_F", "controller.gains.Lambda"]
    assert info["progress"]["finished"] == info["progress"]["ok"] == info["progress"]["total"] == 4
    assert info["versions"]["nfexp"] and info["definition"]["base_text"] == HEADLINE.read_text()
    assert info["executor"] == {"kind": "local", "jobs": 2}
    assert not list(out.rglob("*.partial"))


def test_the_best_runs_table_ranks_by_the_metric(grid_sweep):
    out, r = grid_sweep
    t = table(out).sort_values("force_err_rms_pct")
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("│")]
    assert len(lines) == 4
    assert t["run_id"].iloc[0][:6] in lines[0]
    s = invoke("sweep", "--status", out, "--rank", "e_rms")
    assert s.exit_code == 0 and "4 of 4 runs finished; ok 4" in s.stdout
    assert table(out).sort_values("e_rms")["run_id"].iloc[0][:6] in [ln for ln in s.stdout.splitlines() if ln.startswith("│")][0]


def test_running_it_again_recomputes_nothing(grid_sweep):
    out, _ = grid_sweep
    before = {p: (p / "run.json").stat().st_mtime_ns for p in records(out)}
    t0 = table(out)
    r = invoke("sweep", HEADLINE, *GRID, *SHORT, "--out", out, "--jobs", 2)
    assert r.exit_code == 0, r.output
    assert "4 found finished" in r.stdout
    assert {p: (p / "run.json").stat().st_mtime_ns for p in records(out)} == before
    pd.testing.assert_frame_equal(table(out), t0)
    r = invoke("sweep", "--resume", out)                 # from the definition the folder holds
    assert r.exit_code == 0 and "4 found finished" in r.stdout
    pd.testing.assert_frame_equal(table(out), t0)


def test_a_changed_definition_is_refused_and_force_starts_over(grid_sweep, tmp_path):
    out, _ = grid_sweep
    snapshot = sorted(str(p) for p in out.rglob("*"))
    r = invoke("sweep", HEADLINE, "-p", "controller.gains.K_F=0.5,1,2", *SHORT, "--out", out)
    assert r.exit_code == 2 and "holds another sweep" in r.stderr and "--force" in r.stderr
    assert sorted(str(p) for p in out.rglob("*")) == snapshot
    copy = tmp_path / "copy"
    import shutil

    shutil.copytree(out, copy)
    r = invoke("sweep", HEADLINE, "-p", "controller.gains.K_F=2", *SHORT, "--out", copy, "--force", "--jobs", 1)
    assert r.exit_code == 0, r.output
    assert table(copy)["controller.gains.K_F"].tolist() == [2.0]
    assert len(records(copy)) == 1


def test_plot_and_report_read_the_sweep(grid_sweep, tmp_path):
    out, _ = grid_sweep
    r = invoke("plot", out, "-o", tmp_path / "fig")
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert names == ["heatmap.png", "sweep_controller_gains_K_F.png", "sweep_controller_gains_Lambda.png"]
    r = invoke("report", out, "-o", tmp_path / "r.html")
    assert r.exit_code == 0, r.output
    html = (tmp_path / "r.html").read_text()
    assert "4 runs, 4 ok" in html and "controller.gains.K_F" in html
    from nfexp.review.folders import TableFolder

    tf = TableFolder.read(out)
    assert tf.axes == ["controller.gains.K_F", "controller.gains.Lambda"]
    assert "seed" not in tf.metrics and "force_err_rms_pct" in tf.metrics
    assert sorted(tf.run_paths()) == sorted(out / d for d in table(out)["run_dir"])


# ----------------------------------------------------------------------------- failure policy


def test_a_diverged_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    out = tmp_path / "s"
    r = invoke("sweep", HEADLINE, "-p", "simulation.limits.force=1e6,5", *SHORT, "--out", out, "--jobs", 2)
    assert r.exit_code == 0, r.output                      # a divergence is a result
    t = table(out).set_index("simulation.limits.force")
    assert t.loc[1e6, "status"] == "ok"
    assert t.loc[5.0, "status"] == "diverged" and "diverged at t =" in t.loc[5.0, "message"]
    # it diverged where |lam| first crossed 5 N/m (the run's rows say so)
    sig = pd.read_parquet(out / t.loc[5.0, "run_dir"] / "timeseries.parquet")
    assert abs(sig.lam.iloc[-1]) > 5.0 and np.all(np.abs(sig.lam.iloc[:-1]) <= 5.0)


def test_a_run_that_raises_is_failed_and_the_sweep_goes_on(tmp_path, monkeypatch):
    """The pool's workers are forked from this process, so a patched kernel reaches them."""
    from nfexp.sim import engine

    real = engine.Simulation.advance

    def advance(self, n):
        if self.exp.controller.gains.K_F == 2.0:
            raise FloatingPointError("injected by the test")
        return real(self, n)

    monkeypatch.setattr(engine.Simulation, "advance", advance)
    out = tmp_path / "s"
    r = invoke("sweep", HEADLINE, "-p", "controller.gains.K_F=0.5,2,1", *SHORT, "--out", out, "--jobs", 2)
    assert r.exit_code == 1, r.output
    assert "failed: run" in r.stderr and "injected by the test" in r.stderr
    t = table(out).set_index("controller.gains.K_F")
    assert t["status"].to_dict() == {0.5: "ok", 2.0: "failed", 1.0: "ok"}
    assert "FloatingPointError: injected by the test" in t.loc[2.0, "message"]
    assert math.isnan(t.loc[2.0, "force_err_rms_pct"])
    rec = json.loads((out / t.loc[2.0, "run_dir"] / "run.json").read_text())
    assert rec["status"] == "failed"


def test_fail_fast_stops_at_the_first_bad_run(tmp_path):
    out = tmp_path / "s"
    # the first run diverges at once; the others are long (about 1 s each here), so that however
    # late a loaded machine lets the sweep see the first end, the others cannot all have finished
    r = invoke("sweep", HEADLINE, "-p", "simulation.limits.force=5,1e6,2e6,3e6", *SHORT,
               "--set", "simulation.t_end=200", "--out", out, "--jobs", 1, "--fail-fast")
    assert r.exit_code == 1, r.output
    assert "--fail-fast" in r.stderr
    t = table(out)
    assert t["status"].tolist()[0] == "diverged" and len(t) < 4
    assert all(rec["status"] != "running" for rec in records(out).values())
    assert json.loads((out / "sweep.json").read_text())["state"] == "stopped (fail-fast)"


# ----------------------------------------------------------------------------- interrupted, killed


def start(args, out: Path) -> subprocess.Popen:
    return _forkcli.Popen([sys.executable, "-m", "nfexp.cli", "sweep", *map(str, args), "--out", str(out), "-q"],
                          cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          start_new_session=True)


def wait_for_rows(out: Path, n: int, proc, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            if len(table(out)) >= n:
                return
        except (OSError, ValueError):
            pass
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the sweep did not get going")


N_SLOW = 16
SLOW = [*FULL, "-p", f"controller.gains.K_F=linspace(0.5,1.5,{N_SLOW})", "--set", "simulation.t_end=8.0"]


def test_ctrl_c_keeps_the_finished_runs_and_starts_no_more(tmp_path):
    out = tmp_path / "s"
    p = start([HEADLINE, *SLOW, "--jobs", 1], out)
    wait_for_rows(out, 2, p)
    os.killpg(p.pid, signal.SIGINT)                        # as a terminal does: the whole group
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted" in err
    recs = records(out)
    assert all(r["status"] in ("ok", "interrupted") for r in recs.values()), recs
    done = {p.name for p, r in recs.items() if r["status"] == "ok"}
    t = table(out)
    assert set(t["run_id"]) == done and 2 <= len(done) < N_SLOW
    assert len(recs) <= len(done) + 2                      # the rest never started
    assert json.loads((out / "sweep.json").read_text())["state"] == "interrupted"
    r = invoke("sweep", HEADLINE, *SLOW, "--out", out, "--jobs", 2)
    assert r.exit_code == 0, r.output
    t = table(out)
    assert len(t) == N_SLOW and t["run_id"].is_unique and set(t["status"]) == {"ok"}


def test_sigkill_then_resume_runs_each_exactly_once(tmp_path):
    for attempt in range(3):      # the kill must catch a run under way (a run lasts ~0.1 s: the one
        out = tmp_path / f"s{attempt}"     # seen running may end before the kill; then again, afresh)
        p = start([HEADLINE, *SLOW, "--jobs", 2], out)
        wait_for_rows(out, 3, p)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60 and not any(r["status"] == "running" for r in records(out).values()):
            time.sleep(0.005)
        os.killpg(p.pid, signal.SIGKILL)                   # the sweep and its workers, as a crash would
        p.communicate(timeout=30)
        before = records(out)
        finished = {f: (f / "run.json").stat().st_mtime_ns for f, r in before.items() if r["status"] == "ok"}
        stale = [f for f, r in before.items() if r["status"] == "running"]
        if stale:
            break
    assert len(finished) >= 3 and stale                    # killed mid-run: left "running" with a dead pid
    s = invoke("sweep", "--status", out)
    assert s.exit_code == 0 and "not running now" in s.stdout and "stale" in s.stdout
    r = invoke("sweep", HEADLINE, *SLOW, "--out", out, "--jobs", 2)
    assert r.exit_code == 0, r.output
    t = table(out)
    assert len(t) == N_SLOW and t["run_id"].is_unique and set(t["status"]) == {"ok"}
    # no finished run recomputed: its folder and record untouched, and it is the one in the table
    for f, mt in finished.items():
        assert (f / "run.json").stat().st_mtime_ns == mt
        assert (out / t.set_index("run_id").loc[f.name, "run_dir"]).resolve() == f.resolve()
    # a killed run was run again in a fresh folder; the stale one is kept as it was
    for f in stale:
        assert json.loads((f / "run.json").read_text())["status"] == "running"
        again = out / t.set_index("run_id").loc[f.name, "run_dir"]
        assert again.name == f"{f.name}-2" and json.loads((again / "run.json").read_text())["status"] == "ok"
    n_folders = len(records(out))
    assert n_folders == N_SLOW + len(stale)


def test_workers_stop_their_runs_when_the_sweep_process_is_killed(tmp_path):
    """Only the sweep's own process is killed: its workers notice, end their run (interrupted at its
    next chunk, or finished if it was about to), start no other and exit; nothing stays running."""
    out = tmp_path / "s"
    p = start([HEADLINE, *SLOW, "--jobs", 2], out)
    wait_for_rows(out, 2, p)
    os.kill(p.pid, signal.SIGKILL)
    p.communicate(timeout=30)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 30:
        recs = records(out)
        if all(r["status"] != "running" for r in recs.values()):
            break
        time.sleep(0.1)
    assert all(r["status"] in ("ok", "interrupted") for r in recs.values()), recs
    for r in recs.values():
        if r["status"] == "interrupted":
            assert "the sweep process is gone" in r["message"]
    # and the workers exit (an orphan would wait for work for ever)
    from nfexp.studies.store import pid_alive

    pids = {r["pid"] for r in recs.values()}
    t0 = time.monotonic()
    while any(pid_alive(pid) for pid in pids) and time.monotonic() - t0 < 30:
        time.sleep(0.1)
    assert not any(pid_alive(pid) for pid in pids)


def _kernel_state(_=None):
    """(overloads, cache hits, cache misses) of the continuous loop's kernel in this process."""
    from nfexp.sim.loops import run_continuous

    st = run_continuous.stats
    return len(run_continuous.overloads), sum(st.cache_hits.values()), sum(st.cache_misses.values())


def test_workers_inherit_the_kernels_and_never_load_them(tmp_path):
    """The parent loads the loop once; its forked workers run many runs without loading or
    compiling a kernel (numba's cache counters and the compiled overloads do not change)."""
    from nfexp.studies.executors import LocalPool, task_of
    from nfexp.studies.store import StudyFolder
    from nfexp.studies.sweep import load_quick

    sw = load_quick(HEADLINE, ["controller.gains.K_F=0.5,0.7,0.9,1.1"], extra_sets=["simulation.t_end=0.2"])
    store = StudyFolder(tmp_path / "s", "sweep")
    pool = LocalPool(2, {"continuous": sw.runs[0].config})
    try:
        parent = _kernel_state()
        assert parent[0] == 1                                 # loaded here, before the fork
        results = [pool.submit(task_of(r, store)).result() for r in sw.runs]
        assert [r["status"] for r in results] == ["ok"] * 4
        assert len({r["pid"] for r in results} - {os.getpid()}) >= 1
        seen = {pool.pool.submit(_kernel_state).result() for _ in range(6)}
        assert seen == {parent}
    finally:
        pool.close()
