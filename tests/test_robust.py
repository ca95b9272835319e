"""Runs that cannot lie or crash: bounded memory, interruption, files complete or absent, a full
disk, a stalled or diverging solver, and a record that always says what happened."""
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
import pyarrow.parquet as pq
import pytest

import _forkcli
from conftest import EXPERIMENTS, ROOT

HEADLINE = EXPERIMENTS / "headline.yaml"
STATUSES = {"running", "ok", "diverged", "failed", "interrupted"}


def _strict_json(path: Path) -> dict:
    """json.loads that refuses NaN and Infinity (not JSON)."""
    def bad(x):
        raise ValueError(f"{path.name}: {x} is not JSON")
    return json.loads(path.read_text(), parse_constant=bad)


def _folder(out: Path) -> Path:
    (f,) = [p.parent for p in out.glob("*/*/run.json") if not p.parent.is_symlink()]     # not the latest link
    return f


def _cli(*args, **kw):
    return _forkcli.Popen([sys.executable, "-m", "nfexp.cli", *map(str, args)], cwd=ROOT,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _assert_final_files_read(folder: Path):
    """Every file under a final name is complete: Parquet readable, JSON strict, YAML loads."""
    import yaml

    for p in folder.iterdir():
        if p.name.endswith(".partial"):
            continue
        if p.suffix == ".parquet":
            pq.read_table(p)
        elif p.suffix == ".json":
            _strict_json(p)
        elif p.suffix == ".yaml":
            yaml.safe_load(p.read_text())


# ----------------------------------------------------------------------------- chunks


def test_chunked_run_equals_one_chunk():
    """Cutting a run into chunks changes nothing (states, held values and noise carry over)."""
    from nfexp.prepare import prepare
    from nfexp.sim.engine import Simulation

    sets = ["simulation.t_end=0.6", "simulation.controller=sampled", "simulation.controller_dt=0.003",
            "disturbances=[{type: torque_noise, joint: 1, rms: 0.2}, {type: force_noise, rms: 0.3},"
            " {type: payload, t: 0.2, mass: 0.1}]"]
    for mode in (["simulation.controller=continuous", "simulation.controller_dt=null"], []):
        exp, _ = prepare(HEADLINE, sets=sets + mode)
        one = Simulation(exp)
        a = one.advance(10 ** 6)
        assert one.status == "ok"
        many = Simulation(exp)
        parts = []
        for n in (1, 2, 3, 50, 7, 500):
            parts.append(many.advance(n).signals)
        while not many.done:
            parts.append(many.advance(97).signals)
        np.testing.assert_array_equal(a.signals, np.concatenate(parts))


def test_memory_is_bounded_by_the_chunk(tmp_path):
    """A run 3x longer uses no more memory: its rows stream to disk (peak RSS of the process).

    Measured: 369 MiB at 300 s and 370 MiB at 600 s (the row-group buffers and the chunk are the
    constant part); before the rows streamed, the table alone grew by 124 MiB per 300 s.
    """
    script = ("import resource, sys; from nfexp.prepare import prepare; from nfexp.runs import run_to_folder;"
              "exp, _ = prepare(sys.argv[1], sets=[f'simulation.t_end={sys.argv[2]}']);"
              "r = run_to_folder(exp, sys.argv[3]); assert r.status == 'ok', r.message;"
              "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")
    peak = {}
    for t_end in (200, 600):
        out = subprocess.run([sys.executable, "-c", script, str(HEADLINE), str(t_end), str(tmp_path / str(t_end))],
                             cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr
        peak[t_end] = int(out.stdout.strip().splitlines()[-1]) / 1024            # MiB
    grown_mib = 400 / 1e-3 * (54 + 271 / 10) * 8 / 2 ** 20        # ~247 MiB more rows, if they were kept
    print(f"peak RSS: {peak[200]:.0f} MiB (200 s), {peak[600]:.0f} MiB (600 s); the rows grew by {grown_mib:.0f} MiB")
    assert peak[600] - peak[200] < 0.1 * grown_mib
    # (a table of several full row groups is a Parquet dataset folder: read it as pandas and pyarrow do)
    assert pq.read_table(_folder(tmp_path / "600") / "timeseries.parquet", columns=["t"]).num_rows == 600 / 1e-3 + 1


# ----------------------------------------------------------------------------- interruption


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_at_the_next_chunk_and_keeps_the_rows(tmp_path, sig, code):
    out = tmp_path / "out"
    p = _cli("run", HEADLINE, "--out", out, "-q", "--set", "simulation.t_end=2000")
    folder = None
    deadline = time.time() + 120
    while time.time() < deadline:                # wait until the run is under way (its first row group written)
        runs = list(out.glob("*/*/timeseries.parquet.parts"))
        if runs:
            folder = runs[0].parent
            break
        time.sleep(0.05)
    assert folder is not None, "the run did not start"
    time.sleep(1.0)
    t0 = time.time()
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    stopped_in = time.time() - t0
    assert p.returncode == code, err
    assert stopped_in < 5.0     # a chunk is ~0.1 s of work, writing the tail the rest: ~0.3 s idle, 2-4 s on a loaded 2-core box
    assert "Traceback" not in err and err.strip().startswith("interrupted")
    rec = _strict_json(folder / "run.json")
    assert rec["status"] == "interrupted" and signal.Signals(sig).name in rec["message"]
    ts = pd.read_parquet(folder / "timeseries.parquet")
    # every row up to the stop: consecutive steps from 0, as many as the record says
    np.testing.assert_allclose(ts["t"].to_numpy(), np.arange(len(ts)) * 1e-3, atol=1e-9)
    assert len(ts) == rec["rows"] and 0 < rec["t_stop"] < 2000
    assert ts["t"].iloc[-1] == pytest.approx(rec["t_stop"])
    m = _strict_json(folder / "metrics.json")
    assert m["sim_s"] == pytest.approx(rec["t_stop"]) and m["samples"] == len(ts)
    assert not list(folder.glob("*.partial"))


def test_flush_seconds_is_how_long_rows_wait_for_the_disk(tmp_path):
    """output.flush_seconds: a run whose chunks come slowly (a progress callback that sleeps 60 ms)
    commits its rows as parts once they are that old -- at about every chunk at 50 ms, none in the
    run's half second at the default 5 s -- and the final tables are the same either way."""
    from nfexp.prepare import prepare
    from nfexp.runs import files, run_to_folder

    def parts_seen(flush):          # 3001 steps: a first chunk of 2000, then 200 a chunk (chunk_seconds 0)
        exp, _ = prepare(HEADLINE, sets=["simulation.t_end=3", f"output.flush_seconds={flush}"])
        seen = []

        def slow(sim):
            time.sleep(0.06)
            found = tmp_path.glob(f"{flush}/*/*/timeseries.parquet.parts/part-*.parquet")   # (and via latest)
            seen.append(len({p.resolve() for p in found}))

        r = run_to_folder(exp, tmp_path / str(flush), progress=slow, chunk_seconds=0.0)
        assert r.status == "ok"
        return seen, pd.read_parquet(r.folder / "timeseries.parquet")

    assert files.FLUSH_SECONDS == 5.0
    fast, ts_fast = parts_seen(0.05)
    slow, ts_slow = parts_seen(5.0)
    assert len(fast) == len(slow) >= 5 and fast == sorted(fast) and fast[-1] >= 3, fast    # ~a part a chunk
    assert slow == [0] * len(slow), slow
    pd.testing.assert_frame_equal(ts_fast, ts_slow)


def test_sigkill_leaves_no_broken_file_under_a_final_name(tmp_path):
    out = tmp_path / "out"
    p = _cli("run", HEADLINE, "--out", out, "-q", "--set", "simulation.t_end=2000", start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and not list(out.glob("*/*/timeseries.parquet.parts/part-*.parquet")):
        time.sleep(0.05)
    time.sleep(0.7)
    os.killpg(p.pid, signal.SIGKILL)     # the run and its watchdog, as a power cut (the run alone: test_hostile2)
    p.communicate(timeout=60)
    folder = _folder(out)
    _assert_final_files_read(folder)
    assert not (folder / "timeseries.parquet").exists()       # never completed: no final name
    rec = _strict_json(folder / "run.json")
    assert rec["status"] == "running" and rec["pid"] == p.pid and rec["host"]   # stale, and says whose
    # the complete row groups are readable parts: consecutive steps from t = 0 (issue 14)
    ts = pd.read_parquet(folder / "timeseries.parquet.parts")
    assert len(ts) > 0
    np.testing.assert_allclose(ts["t"].to_numpy(), np.arange(len(ts)) * 1e-3, atol=1e-9)


# ----------------------------------------------------------------------------- a full disk


def _mount_tmpfs(where: Path, size: str) -> bool:
    where.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True)
    return r.returncode == 0


def test_full_disk_ends_as_failed_with_valid_json(tmp_path):
    """On a 3 MB file system the tables cannot be completed: the run ends as failed, its record is
    valid JSON saying why, and no file under a final name is truncated."""
    disk = tmp_path / "small"
    if not _mount_tmpfs(disk, "3m"):
        pytest.skip("cannot mount a tmpfs here; test_full_disk_simulated covers the same path")
    try:
        p = _cli("run", HEADLINE, "--out", disk, "-q", "--set", "simulation.t_end=60")
        _, err = p.communicate(timeout=300)
        assert p.returncode == 1, err
        assert "Traceback" not in err
        folder = _folder(disk)
        rec = _strict_json(folder / "run.json")
        assert rec["status"] == "failed" and ("No space" in rec["message"] or "space" in rec["message"].lower())
        _assert_final_files_read(folder)
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


def test_full_disk_simulated(tmp_path, monkeypatch):
    """ENOSPC from the Parquet writer half-way: failed, message, valid JSON, no half file."""
    import errno

    from nfexp.prepare import prepare
    from nfexp.runs import files, run_to_folder

    calls = [0]
    real = files.ParquetStream.flush

    def flush(self):
        calls[0] += 1
        if calls[0] > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self)

    monkeypatch.setattr(files.ParquetStream, "flush", flush)
    exp, _ = prepare(HEADLINE, sets=["simulation.t_end=200"])
    run = run_to_folder(exp, tmp_path)
    assert run.status == "failed" and "No space left" in run.message
    rec = _strict_json(run.folder / "run.json")
    assert rec["status"] == "failed"
    _assert_final_files_read(run.folder)
    assert not list(run.folder.glob("*.partial"))
    # the two row groups written before the disk filled are kept (issue 14): a folder of complete parts
    ts = pd.read_parquet(run.folder / "timeseries.parquet")
    np.testing.assert_allclose(ts["t"].to_numpy(), np.arange(len(ts)) * 1e-3, atol=1e-9)
    assert (run.folder / "timeseries.parquet").is_dir() and len(ts) > 0 and "rows kept" in run.message


# ----------------------------------------------------------------------------- divergence and solvers


def test_force_and_control_blow_up_while_the_joints_look_calm():
    """Sampled at 200 Hz with the force loop undamped, lam grows without bound: diverged, on the force."""
    from nfexp.prepare import prepare
    from nfexp.sim import simulate

    exp, _ = prepare(HEADLINE, sets=["simulation.controller=sampled", "simulation.controller_dt=0.005",
                                     "controller.gains.K_F=1.5", "controller.robust.K_z=0",
                                     "controller.adaptation.F_c=0", "controller.adaptation.F_r=0"])
    r = simulate(exp)
    assert r.status == "diverged" and ("force" in r.message or "control" in r.message), r.message
    assert r.t_stop < exp.simulation.t_end
    lam = r.signals["lam"].to_numpy()
    assert np.all(np.isfinite(lam)) and np.abs(lam).max() <= 1e6 * 1.5 ** 5
    assert np.abs(r.signals[["dq1", "dq2"]].to_numpy()).max() < exp.simulation.limits.speed


def test_solve_ivp_reports_divergence():
    """A 1e4 N m torque step: DOP853 stops as diverged (the speed limit), like RK4."""
    from nfexp.prepare import prepare
    from nfexp.sim import simulate

    sets = ["simulation.t_end=1.0", "disturbances=[{type: torque_step, joint: 1, t_start: 0.1, amplitude: 1.0e4}]"]
    for integ in ("rk4", "solve_ivp"):
        exp, _ = prepare(HEADLINE, sets=sets + [f"simulation.integrator={integ}"])
        r = simulate(exp)
        assert r.status == "diverged", (integ, r.message)
        assert 0.1 <= r.t_stop < 1.0
        assert np.abs(r.signals[["dq1", "dq2"]].to_numpy()[:-1]).max() <= exp.simulation.limits.speed


def test_solve_ivp_stall_fails_in_bounded_time(tmp_path):
    """K_D = 1e6 makes the loop stiff: DOP853 would take tiny steps for ever; it stops as failed."""
    from nfexp.prepare import prepare
    from nfexp.runs import run_to_folder

    exp, _ = prepare(HEADLINE, sets=["simulation.t_end=2", "simulation.integrator=solve_ivp",
                                     "controller.gains.K_D=[1e6,1e6]"])
    t0 = time.time()
    run = run_to_folder(exp, tmp_path)
    assert time.time() - t0 < 120
    assert run.status == "failed" and "stalled" in run.message
    rec = _strict_json(run.folder / "run.json")
    assert rec["status"] == "failed"
    _assert_final_files_read(run.folder)


def test_every_record_is_strict_json_with_nulls_explained(tmp_path):
    """A run that turns non-finite writes null (never NaN) and says why."""
    from nfexp.prepare import prepare
    from nfexp.runs import run_to_folder

    exp, _ = prepare(HEADLINE, sets=["simulation.t_end=0.5", "reference.force.profile=constant",
                                     "reference.force.value=0", "metrics.force_from=0"])
    run = run_to_folder(exp, tmp_path)
    m = _strict_json(run.folder / "metrics.json")
    assert m["force_err_rms_pct"] is None and "lam_d is zero" in m["nulls"]["force_err_rms_pct"]
    rec = _strict_json(run.folder / "run.json")
    assert rec["status"] in STATUSES


def test_statuses_are_the_documented_ones(tmp_path):
    """The statuses a run record can hold are those the manual's run.json row lists (docs/runs.md)."""
    import re

    from nfexp.runs.folder import STATUSES as CODE

    row = next(line for line in (ROOT / "docs" / "runs.md").read_text().splitlines() if line.startswith("| `run.json` |"))
    documented = set(re.search(r"`status` \(([^)]*)\)", row).group(1).split(" / "))
    assert set(CODE) == documented == STATUSES


def test_progress_bar_on_a_terminal_only(tmp_path):
    """A bar on a terminal for a run that takes more than a moment; none with -q or when piped."""
    import pty

    args = [sys.executable, "-m", "nfexp.cli", "run", str(HEADLINE), "--out", str(tmp_path / "o"),
            "--set", "simulation.t_end=260"]          # estimated at 2.2 s: just over the bar's threshold
    master, slave = pty.openpty()
    p = _forkcli.Popen(args, cwd=ROOT, stdin=slave, stdout=slave, stderr=slave)
    os.close(slave)
    seen = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        seen += chunk
    p.wait(timeout=300)
    os.close(master)
    assert p.returncode == 0
    assert b"simulating" in seen and b"/ 260 s" in seen
    piped = _forkcli.run(args, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert piped.returncode == 0 and "simulating" not in piped.stderr
