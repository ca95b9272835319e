"""Figures of a run, of several runs, of a sweep and of a study: what is drawn equals the tables
(each line's data against the Parquet columns, each bar against study.parquet, each heat-map cell
against summary.parquet), the axes carry units, and the files are written in every format."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from _review import _rerun_home, runs, study, sweep  # noqa: F401  (fixtures)

runner = CliRunner()


def _lines(fig):
    return {ln.get_gid(): ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid()}


def _axes(fig, title_start):
    (ax,) = [a for a in fig.axes if (a.get_title("left") or a.get_title()).startswith(title_start)]
    return ax


def test_run_figures_draw_the_parquet_columns(runs):
    from nfexp.review.figures import run_figures
    from nfexp.review.folders import RunFolder
    from nfexp.review.entities import rule_columns

    folder = runs[0]
    run = RunFolder(folder)
    sig = pd.read_parquet(folder / "timeseries.parquet")
    rb = pd.read_parquet(folder / "rulebase.parquet")
    figs = run_figures([run])
    assert set(figs) == {"fig4_reference", "fig5_control", "fig6_adaptation", "arm_path"}
    rid = folder.name
    R = 0.5
    checked = 0
    for name, fig in figs.items():
        for gid, ln in _lines(fig).items():
            assert gid.startswith(rid + ":"), gid
            col = gid.split(":", 1)[1]
            x, y = np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)
            if col in sig.columns:
                np.testing.assert_array_equal(x, sig["t"].to_numpy())
                np.testing.assert_array_equal(y, sig[col].to_numpy())
            elif col in rb.columns:
                np.testing.assert_array_equal(x, rb["t"].to_numpy())
                np.testing.assert_array_equal(y, rb[col].to_numpy())
            elif col == "R*dtheta_d":
                np.testing.assert_allclose(y, R * sig["dtheta_d"].to_numpy(), rtol=1e-15)
            elif col == "R*cos(phi_d),R*sin(phi_d)":
                np.testing.assert_allclose(np.hypot(x, y), R, rtol=1e-12)
                np.testing.assert_allclose(np.unwrap(np.arctan2(y, x)), sig["phi_d"].to_numpy(), atol=1e-12)
            elif col == "x,y":
                np.testing.assert_array_equal(x, sig["x"].to_numpy())
                np.testing.assert_array_equal(y, sig["y"].to_numpy())
            elif col.startswith("pose@"):
                k = int(np.argmin(np.abs(sig["t"].to_numpy() - float(col[5:]))))
                np.testing.assert_allclose(x, [0, 0.4 * np.cos(sig["q1"].iloc[k]), sig["x"].iloc[k]], atol=1e-12)
            else:
                raise AssertionError(f"unchecked line {gid}")
            checked += 1
    # every panel of the paper's figures is there, and holds what it should
    f5, f6 = figs["fig5_control"], figs["fig6_adaptation"]
    for title, cols in (("a)", ["u1", "u2"]), ("b)", ["uc1", "uc2"]), ("c)", ["upd1", "upd2"]), ("d)", ["uf1", "uf2"])):
        assert [ln.get_gid() for ln in _axes(f5, title).get_lines()] == [f"{rid}:{c}" for c in cols]
    w = [ln.get_gid() for ln in _axes(f6, "b)").get_lines()]
    assert w == [f"{rid}:{c}" for k in range(1, 7) for c in rule_columns(k, 9, "W")]
    assert len(_axes(f6, "c)").get_lines()) == len(_axes(f6, "d)").get_lines()) == 108
    assert [ln.get_gid() for ln in _axes(f6, "e)").get_lines()] == [f"{rid}:lam_d", f"{rid}:lam"]
    # units on the axes
    assert "[N m]" in _axes(f5, "a)").get_ylabel() and "[N/m]" in _axes(f6, "f)").get_ylabel()
    assert _axes(f6, "f)").get_xlabel() == "t [s]"
    assert checked == 3 + 8 + (1 + 54 + 108 + 108 + 2 + 1) + (6 + 2)   # every line drawn was checked


def test_several_runs_overlaid_with_run_names(runs):
    from nfexp.review.figures import run_figures
    from nfexp.review.folders import RunFolder

    figs = run_figures([RunFolder(p) for p in runs])
    ax = _axes(figs["fig5_control"], "a)")
    gids = [ln.get_gid() for ln in ax.get_lines()]
    assert gids == [f"{p.name}:{c}" for p in runs for c in ("u1", "u2")]
    for p in runs:
        sig = pd.read_parquet(p / "timeseries.parquet")
        (ln,) = [ln for ln in ax.get_lines() if ln.get_gid() == f"{p.name}:u2"]
        np.testing.assert_array_equal(ln.get_ydata(), sig["u2"].to_numpy())
    legend = [t.get_text() for t in figs["fig5_control"].legends[0].get_texts()]
    assert legend[:3] == ["headline", "baseline-pd", "paper"]
    # the PD baseline has no rule base: the weights panel holds the other two runs' lines only
    w = {ln.get_gid().split(":")[0] for ln in _axes(figs["fig6_adaptation"], "b)").get_lines()}
    assert w == {runs[0].name, runs[2].name}


def test_duplicate_run_names_are_told_apart(runs):
    from nfexp.review.figures import run_figures
    from nfexp.review.folders import RunFolder

    figs = run_figures([RunFolder(runs[0]), RunFolder(runs[0])])
    legend = [t.get_text() for t in figs["fig4_reference"].legends[0].get_texts()]
    assert legend == [f"headline ({runs[0].name})"] * 2


def test_sweep_metrics_against_each_parameter_and_heat_map(sweep):
    from nfexp.review.figures import sweep_figures
    from nfexp.review.folders import TableFolder

    tf = TableFolder.read(sweep)
    tab = pd.read_parquet(sweep / "summary.parquet")
    assert tf.axes == ["controller.gains.K_F", "controller.gains.Lambda"]
    assert tf.metrics[:3] == ["e_rms", "e_rms_last", "e_max"]
    figs = sweep_figures(tf)
    assert set(figs) == {"sweep_controller_gains_K_F", "sweep_controller_gains_Lambda", "heatmap"}
    fig = figs["sweep_controller_gains_K_F"]
    for lam in (2.0, 5.0):
        (ln,) = [ln for ln in _lines(fig).values() if ln.get_gid() == f"e_max|controller.gains.K_F|controller.gains.Lambda = {lam}"]
        sub = tab[tab["controller.gains.Lambda"] == lam].sort_values("controller.gains.K_F")
        np.testing.assert_array_equal(ln.get_xdata(), sub["controller.gains.K_F"].to_numpy())
        np.testing.assert_array_equal(ln.get_ydata(), sub["e_max"].to_numpy())
    # heat map cells: the pivot of the table (independently, with pandas)
    hm = figs["heatmap"]
    for m in ("e_rms", "force_err_max_pct"):
        (mesh,) = [c for ax in hm.axes for c in ax.collections if c.get_gid() == f"heatmap|{m}"]
        want = tab.pivot(index="controller.gains.Lambda", columns="controller.gains.K_F", values=m).to_numpy()
        got = np.ma.filled(mesh.get_array().astype(float), np.nan).reshape(want.shape)
        np.testing.assert_array_equal(got, want)
    assert np.isnan(want).sum() == 0 and np.isnan(
        tab.pivot(index="controller.gains.Lambda", columns="controller.gains.K_F", values="e_rms").to_numpy()).sum() == 1


def test_study_grouped_bars(study):
    from nfexp.review.figures import study_figures
    from nfexp.review.folders import TableFolder

    tab = pd.read_parquet(study / "study.parquet")
    (fig,) = study_figures(TableFolder.read(study)).values()
    for m in ("e_rms", "force_err_rms_pct"):
        for c in ("headline", "baseline-pd"):
            (bars,) = [b for ax in fig.axes for b in ax.containers if b.patches[0].get_gid() == f"{m}|{c}"]
            want = [tab[(tab.scenario == s) & (tab.controller == c)][m].iloc[0] for s in ("nominal", "torque-step")]
            np.testing.assert_array_equal([b.get_height() for b in bars], want)
    ax = [a for a in fig.axes if a.get_ylabel().startswith("e_rms [")][0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["nominal", "torque-step"]


@pytest.mark.parametrize("fmt,magic", [("png", b"\x89PNG"), ("pdf", b"%PDF"), ("svg", b"<?xml")])
def test_plot_command_writes_every_format(runs, tmp_path, fmt, magic):
    from nfexp.cli import app

    result = runner.invoke(app, ["plot", str(runs[0]), str(runs[1]), "-o", str(tmp_path), "--format", fmt])
    assert result.exit_code == 0, result.output
    files = sorted(result.stdout.split())
    assert [f.rsplit("/", 1)[-1] for f in files] == sorted(
        f"{n}.{fmt}" for n in ("fig4_reference", "fig5_control", "fig6_adaptation", "arm_path"))
    for f in files:
        with open(f, "rb") as fh:
            assert fh.read(5).startswith(magic)


def test_plot_sweep_and_study_commands(sweep, study, tmp_path):
    from nfexp.cli import app

    a = runner.invoke(app, ["plot", str(sweep), "-o", str(tmp_path / "s")])
    b = runner.invoke(app, ["plot", str(study), "-o", str(tmp_path / "t")])
    assert a.exit_code == 0 and b.exit_code == 0, (a.output, b.output)
    assert {p.name for p in (tmp_path / "s").iterdir()} == {
        "sweep_controller_gains_K_F.png", "sweep_controller_gains_Lambda.png", "heatmap.png"}
    assert {p.name for p in (tmp_path / "t").iterdir()} == {"study_bars.png"}


@pytest.mark.parametrize("args", [["--format", "jpg"], ["MIX"], ["--", "/no/such/folder"]])
def test_plot_bad_input(runs, sweep, tmp_path, args):
    from nfexp.cli import app

    if args == ["MIX"]:
        args = [str(runs[0]), str(sweep)]
    else:
        args = [str(runs[0]), *args] if args[0] == "--format" else args[1:]
    result = runner.invoke(app, ["plot", *args, "-o", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert not (tmp_path / "out").exists()
