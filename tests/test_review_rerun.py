"""run.rrd read back (rerun's RrdReader + ChunkStore, rerun-sdk[catalog]) against the run folder's
Parquet files: every entity, as many rows, the same values; the arm against the forward
kinematics (eq. 2.1); the membership curves against eq. 4.4; the blueprint embedded; one
recording per run with recording id = run id; output.rerun / --rerun; the viewer commands and a
headless screenshot (needs Debian's mesa-vulkan-drivers: skipped without it, a failure under CI=true).
"""
from __future__ import annotations

import os

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import _forkcli
from _review import _rerun_home, make_run, runs, study, sweep  # noqa: F401  (fixtures)
from nfexp.layout import SIGNAL_TABLE, signal_names

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _store(path):
    import rerun as rr

    reader = rr.chunk.RrdReader(str(path))
    return reader, rr.chunk.ChunkStore.from_chunks(list(reader.stream()))


def _column(store, entity, component):
    """(t [s], values) of one component of an entity, as the recording holds them."""
    tab = store.reader(index="t", contents=entity).to_arrow_table()
    t = tab.column("t").cast("int64").to_numpy() / 1e9
    return t, tab.column(f"{entity}:{component}").to_pylist()


@pytest.fixture(scope="module")
def recorded(runs):
    from nfexp.review import write_recording

    folder = runs[0]
    path = write_recording(folder)
    reader, store = _store(path)
    return folder, path, reader, store


def test_every_signal_column_is_an_entity_with_the_parquet_values(recorded):
    from nfexp.review.entities import signal_entity

    folder, _, _, store = recorded
    sig = pd.read_parquet(folder / "timeseries.parquet")
    assert list(sig.columns) == signal_names(6)
    for col in sig.columns[1:]:
        t, vals = _column(store, signal_entity(col), "Scalars:scalars")
        assert len(vals) == len(sig), col
        np.testing.assert_array_equal(np.array([v[0] for v in vals]), sig[col].to_numpy(), err_msg=col)
        np.testing.assert_allclose(t, sig["t"].to_numpy(), atol=1e-9, rtol=0)


def test_entity_tree_places_every_layout_column(recorded):
    """Every signal-table column of the layout has a group; the tree is the documented one."""
    from nfexp.review.entities import GROUPS, signal_entity

    assert set(GROUPS) == set(SIGNAL_TABLE.names) - {"t"}
    assert signal_entity("q1") == "/joint/q1" and signal_entity("lam") == "/force/lam"
    assert signal_entity("u1") == "/control/u1" and signal_entity("e") == "/error/e"
    assert signal_entity("ghat_3") == "/nf/g3/ghat" and signal_entity("g_3") == "/nf/g3/g"
    _, _, _, store = recorded
    names = str(store.schema())
    for ent in ("/joint/q1", "/force/lam", "/control/uc1", "/error/e", "/nf/g6/ghat", "/nf/g6/W", "/nf/g6/mf/x2",
                "/arm/plane/links", "/arm/plane/force", "/arm/plane/constraint"):
        assert f"Entity path: {ent}\n" in names, ent


def test_rule_base_series_equal_the_rulebase_parquet(recorded):
    from nfexp.review.entities import rule_columns

    folder, _, _, store = recorded
    rb = pd.read_parquet(folder / "rulebase.parquet")
    for k in range(1, 7):
        for block in ("W", "c1", "c2", "r1", "r2"):
            t, vals = _column(store, f"/nf/g{k}/{block}", "Scalars:scalars")
            assert len(vals) == len(rb)
            np.testing.assert_array_equal(np.array(vals), rb[rule_columns(k, 9, block)].to_numpy())


def test_membership_curves_follow_eq_4_4(recorded):
    """Each curve point (x, mu) satisfies mu = exp(-r^2 (x - c)^2) with that rule's c, r at that time."""
    folder, _, _, store = recorded
    rb = pd.read_parquet(folder / "rulebase.parquet").set_index("t")
    t, strips = _column(store, "/nf/g2/mf/x1", "LineStrips2D:strips")
    assert 2 <= len(strips) <= len(rb)
    for ti, frame in zip(t[::7], strips[::7]):
        row = rb.iloc[np.argmin(np.abs(rb.index.to_numpy() - ti))]
        assert len(frame) == 9
        for j, strip in enumerate(frame, start=1):
            p = np.array(strip, dtype=float)
            c, r = row[f"c_2_{j}_1"], row[f"r_2_{j}_1"]
            np.testing.assert_allclose(p[:, 1], np.exp(-(r * (p[:, 0] - c)) ** 2), atol=2e-6)


def test_arm_follows_the_forward_kinematics(recorded):
    """Links base -> elbow -> tip: the elbow at l1 (cos q1, sin q1), the tip at the table's (x, y),
    which is l1 (cos q1, sin q1) + l2 (cos q2, sin q2) (eq. 2.1) on the circle of radius R; the force
    arrow is 2 lam (x, y) (radial, |.| = F_tip) at one common scale."""
    folder, _, _, store = recorded
    sig = pd.read_parquet(folder / "timeseries.parquet")
    l1, l2, R = 0.4, 0.3, 0.5
    _, links = _column(store, "/arm/plane/links", "LineStrips2D:strips")
    assert len(links) == len(sig)
    P = np.array([s[0] for s in links], dtype=float)            # (n, 3, 2)
    q1, q2 = sig["q1"].to_numpy(), sig["q2"].to_numpy()
    np.testing.assert_allclose(P[:, 0], 0.0, atol=0)
    np.testing.assert_allclose(P[:, 1, 0], l1 * np.cos(q1), atol=1e-6)
    np.testing.assert_allclose(P[:, 2, 0], l1 * np.cos(q1) + l2 * np.cos(q2), atol=1e-6)
    np.testing.assert_allclose(P[:, 2, 1], l1 * np.sin(q1) + l2 * np.sin(q2), atol=1e-6)
    np.testing.assert_allclose(np.hypot(P[:, 2, 0], P[:, 2, 1]), R, atol=1e-6)
    _, vec = _column(store, "/arm/plane/force", "Arrows2D:vectors")
    V = np.array([v[0] for v in vec], dtype=float)
    mag = np.hypot(V[:, 0], V[:, 1])
    F = sig["F_tip"].abs().to_numpy()
    big = F > 0.2 * F.max()
    scale = mag[big] / F[big]
    np.testing.assert_allclose(scale, scale[0], rtol=1e-5)       # one scale for the whole run
    radial = V[big] / mag[big, None] - np.sign(sig["lam"].to_numpy()[big, None]) * P[big, 2] / R
    np.testing.assert_allclose(radial, 0.0, atol=1e-5)
    _, tipd = _column(store, "/arm/plane/tip_desired", "Points2D:positions")
    phi_d = sig["phi_d"].to_numpy()
    np.testing.assert_allclose(np.array([p[0] for p in tipd]), np.stack([R * np.cos(phi_d), R * np.sin(phi_d)], 1),
                               atol=1e-6)


def test_panels_plot_the_papers_quantities_in_display_units(recorded):
    """Fig. 4a's panel: the tip's desired speed R dphi_d [m/s] (against the Parquet table's
    R dtheta_d, and against the derivative of phi_d by finite differences: theta - phi is constant
    on the constraint); Fig. 6a's: e in mrad and de in mrad/s, in two panels; the run's metrics
    in their display units."""
    from nfexp.review.entities import DISPLAY, SUMMARY

    folder, _, _, store = recorded
    sig = pd.read_parquet(folder / "timeseries.parquet")
    R = 0.5
    t, v = _column(store, DISPLAY["R_dphi_d"], "Scalars:scalars")
    v = np.array([x[0] for x in v])
    assert len(v) == len(sig)
    np.testing.assert_allclose(v, R * sig["dtheta_d"].to_numpy(), rtol=1e-12, atol=0)
    ts, phi_d = sig["t"].to_numpy(), sig["phi_d"].to_numpy()
    fd = R * np.gradient(phi_d, ts)
    assert np.ptp(fd) > 0                                          # the reference moves
    np.testing.assert_allclose(v[1:-1], fd[1:-1], atol=0.02 * np.max(np.abs(fd)), rtol=0)
    for col, unit in (("e", "mrad"), ("de", "mrad/s")):
        _, x = _column(store, DISPLAY[col], "Scalars:scalars")
        np.testing.assert_allclose(np.array([y[0] for y in x]), 1e3 * sig[col].to_numpy(), rtol=1e-12, atol=0)
        _, names = _column(store, DISPLAY[col], "SeriesLines:names")
        assert f"{col} [{unit}]" in str(names)
    txt = store.reader(None, contents=SUMMARY).to_arrow_table().column(f"{SUMMARY}:TextDocument:text").to_pylist()
    m = json.loads((folder / "metrics.json").read_text())
    assert f"| e_rms_last | {m['e_rms_last'] * 1e3:.4g} | mrad |" in str(txt)


def test_blueprint_embedded_with_the_paper_layout(recorded):
    folder, _, reader, _ = recorded
    (bp,) = reader.blueprints()
    assert bp.application_id == "nfexp"
    names = set()
    for ch in reader.stream(store=bp):
        if ch.entity_path.startswith("/view/"):
            rb = ch.to_record_batch()
            for f in rb.schema.names:
                if f.endswith("ViewBlueprint:display_name"):
                    names |= {v[0] if isinstance(v, list) else v for v in rb.column(f).to_pylist() if v}
    want = {"4a desired velocity", "4c desired force", "5a total control", "5b compensatory control",
            "5c PD control", "5d force control", "6a motion error", "6a motion error rate", "6b weights",
            "6c widths", "6d centres",
            "6e desired and realised force", "6f force error",
            "arm on the constraint: tip (blue), desired (green), force (red)"}
    assert want <= names, want - names
    assert sum(n.startswith("membership functions") for n in names) == 6


def test_time_axes_span_the_run_with_room_for_the_last_tick_label(recorded):
    """Every time-series panel's time axis runs from 0 past the last sample (so the viewer's tick
    label at the end, centred on its tick, is not cut off by the plot's edge)."""
    from nfexp.review.blueprint import TIME_MARGIN

    folder, _, reader, _ = recorded
    t_end = float(pd.read_parquet(folder / "timeseries.parquet")["t"].iloc[-1])
    (bp,) = reader.blueprints()
    ranges = [v for ch in reader.stream(store=bp) if ch.entity_path.endswith("/TimeAxis")
              for v in ch.to_record_batch().column("TimeAxis:view_range").to_pylist() if v]
    assert len(ranges) == 13                        # Fig. 4 and 6e-f: 4, Fig. 5: 4, Fig. 6a-d: 2 (e, de) + 3
    for (r,) in ranges:
        assert r["start"] == 0
        assert r["end"] == pytest.approx((1 + TIME_MARGIN) * t_end * 1e9, rel=1e-9)
        assert r["end"] > t_end * 1e9


def test_one_recording_per_run_id_and_one_application(sweep):
    result = runner.invoke(_app(), ["rerun", str(sweep)])
    assert result.exit_code == 0, result.output
    files = [Path(p) for p in result.stdout.split()]
    assert len(files) == 4 and all(f.name == "run.rrd" for f in files)
    import rerun as rr

    seen = set()
    for f in files:
        (rec,) = rr.chunk.RrdReader(str(f)).recordings()
        assert rec.application_id == "nfexp"
        assert rec.recording_id == f.parent.name
        seen.add(rec.recording_id)
    assert len(seen) == 4


def _app():
    from nfexp.cli import app

    return app


def test_output_rerun_writes_the_recording_and_says_so(tmp_path):
    on = make_run(tmp_path / "on", sets=["output.rerun=true"])
    off = make_run(tmp_path / "off")
    assert (on.folder / "run.rrd").exists() and not (off.folder / "run.rrd").exists()
    rec = json.loads((on.folder / "run.json").read_text())["recording"]
    assert rec["status"] == "ok" and rec["bytes"] == (on.folder / "run.rrd").stat().st_size
    assert "recording" not in json.loads((off.folder / "run.json").read_text())
    # the same file as making it afterwards from the folder
    from nfexp.review import write_recording

    _, a = _store(on.folder / "run.rrd")
    _, b = _store(write_recording(on.folder, tmp_path / "again.rrd"))
    for ent in ("/force/lam", "/nf/g1/W"):
        (ta, va), (tb, vb) = _column(a, ent, "Scalars:scalars"), _column(b, ent, "Scalars:scalars")
        np.testing.assert_array_equal(ta, tb)
        assert va == vb, ent


def test_cli_run_rerun_flag(tmp_path):
    out = tmp_path / "res"
    res = _forkcli.run([sys.executable, "-m", "nfexp.cli", "run", str(ROOT / "experiments" / "headline.yaml"),
                        "--out", str(out), "-q", "--rerun", "--set", "simulation.t_end=0.2"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    folder = Path(res.stdout.strip())
    assert (folder / "run.rrd").stat().st_size > 0


def test_a_failed_recording_does_not_fail_the_run(tmp_path, monkeypatch):
    from nfexp.review import rerun as rmod

    def boom(folder, path=None):
        raise OSError("disk full")

    monkeypatch.setattr(rmod, "write_recording", boom)
    r = make_run(tmp_path, sets=["output.rerun=true"])
    assert r.status == "ok" and not (r.folder / "run.rrd").exists()
    rec = json.loads((r.folder / "run.json").read_text())["recording"]
    assert rec["status"] == "failed" and "disk full" in rec["message"]


@pytest.mark.parametrize("what", ["missing", "not-a-run", "broken-parquet"])
def test_bad_folders_are_one_error_line_and_exit_2(tmp_path, runs, what):
    import shutil

    if what == "missing":
        target = tmp_path / "nope"
    elif what == "not-a-run":
        target = tmp_path / "empty"
        target.mkdir()
    else:
        target = tmp_path / "broken"
        shutil.copytree(runs[0], target)
        (target / "timeseries.parquet").write_text("not parquet")
        (target / "run.rrd").unlink(missing_ok=True)
    result = runner.invoke(_app(), ["rerun", str(target)])
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and str(target) in lines[0], lines
    assert "Traceback" not in result.output
    assert not (target / "run.rrd").exists() and not (target / "run.rrd.partial").exists()


def test_view_opens_every_recording_in_one_viewer(runs):
    from nfexp.review.viewer import rerun_binary

    result = runner.invoke(_app(), ["view", "--print", str(runs[0]), str(runs[1])])
    assert result.exit_code == 0, result.output
    cmd = result.stdout.split()
    assert cmd[0] == str(rerun_binary()) and Path(cmd[0]).is_file()
    assert cmd[1:] == [str(runs[0] / "run.rrd"), str(runs[1] / "run.rrd")]
    assert (runs[1] / "run.rrd").exists()          # made because it was missing
    web = runner.invoke(_app(), ["view", "--print", "--web", str(runs[0] / "run.rrd")])
    assert web.stdout.split()[1:] == ["--web-viewer", str(runs[0] / "run.rrd")]


def test_screenshot_without_a_vulkan_driver_says_what_to_install(runs, tmp_path, monkeypatch):
    monkeypatch.setenv("VK_ICD_FILENAMES", str(tmp_path / "none.json"))
    result = runner.invoke(_app(), ["screenshot", str(runs[0]), "-o", str(tmp_path / "s.png")])
    assert result.exit_code == 1
    assert "mesa-vulkan-drivers" in result.stderr and not (tmp_path / "s.png").exists()


def test_headless_screenshot_shows_the_layout(recorded, tmp_path):
    """Needs a Vulkan driver (Debian: apt-get install -y mesa-vulkan-drivers): skipped without one,
    a failure under CI=true."""
    from PIL import Image

    from conftest import need
    from nfexp.review.viewer import vulkan_drivers

    need(vulkan_drivers, "Debian: apt-get install -y mesa-vulkan-drivers", name="a Vulkan driver")
    folder = recorded[0]
    out = tmp_path / "shot.png"
    result = runner.invoke(_app(), ["screenshot", str(folder), "-o", str(out), "--size", "1200x700", "--wait", "0.5"])
    assert result.exit_code == 0, result.output
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert img.shape[0] >= 700 and img.shape[1] >= 1200
    # the arm's joints (255, 200, 60) and links (230, 230, 230) are drawn, and the plots have colour
    joints = np.all(np.abs(img - [255, 200, 60]) <= 12, axis=2).sum()
    links = np.all(np.abs(img - [230, 230, 230]) <= 6, axis=2).sum()
    assert joints > 20 and links > 100, (joints, links)
    assert len(np.unique(img.reshape(-1, 3) // 16, axis=0)) > 60


def test_view_web_serves_the_web_viewer(runs, tmp_path):
    """`nfexp view RUN --web` serves the viewer the wheel bundles over HTTP (no display needed)."""
    import socket
    import subprocess
    import sys
    import time
    import urllib.request

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path), "XDG_DATA_HOME": str(tmp_path),
           "XDG_CACHE_HOME": str(tmp_path)}
    p = subprocess.Popen([sys.executable, "-m", "nfexp.cli", "view", str(runs[0]), "--web", "--port", str(port)],
                         cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        page = None
        deadline = time.time() + 60
        while time.time() < deadline and page is None:
            try:
                page = urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2).read().decode()
            except OSError:
                time.sleep(0.3)
        assert page is not None, "the web viewer did not answer"
        assert "Rerun" in page and "<html" in page.lower()
    finally:
        os.killpg(p.pid, 15)
        p.wait(timeout=30)


def test_regressor_run_records_its_estimate_as_the_learning_panel(tmp_path):
    """A regressor-law run (issue 19): /nf/a_hat holds the rule-base table's first seven W columns
    (a_hat1..7) and the 6b panel shows it; the rule base it does not use is not recorded."""
    from conftest import EXPERIMENTS
    from nfexp import run_to_folder
    from nfexp.config import load_experiment
    from nfexp.review import write_recording

    exp = load_experiment(EXPERIMENTS / "regressor.yaml", sets=["simulation.t_end=0.5", "output.rulebase_every=10"])
    folder = run_to_folder(exp, tmp_path).folder
    path = write_recording(folder)
    _, store = _store(path)
    rb = pd.read_parquet(folder / "rulebase.parquet")
    _, vals = _column(store, "/nf/a_hat", "Scalars:scalars")
    want = rb[[c for c in rb.columns if c.startswith("W_")][:7]].to_numpy()
    np.testing.assert_array_equal(np.array(vals), want)
    assert np.ptp(want[:, 5]) > 0
    names = str(store.schema())
    assert "Entity path: /nf/a_hat\n" in names and "Entity path: /nf/g1/W\n" not in names
