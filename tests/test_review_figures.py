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
            if col == "1000*e":                              # the motion error in mrad
                np.testing.assert_array_equal(x, sig["t"].to_numpy())
                np.testing.assert_allclose(y, 1000.0 * sig["e"].to_numpy(), rtol=1e-15)
            elif col in sig.columns:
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
    # identical curves stay told apart: component 2 dashed over component 1, the desired force dashed on top
    for title in ("a)", "b)", "c)", "d)"):
        l1, l2 = _axes(f5, title).get_lines()
        assert l1.get_linestyle() == "-" and l2.get_linestyle() == "--" and l2.get_zorder() > l1.get_zorder()
    lam_d, lam = _axes(f6, "e)").get_lines()
    assert lam_d.get_linestyle() == "--" and lam.get_linestyle() == "-" and lam_d.get_zorder() > lam.get_zorder()
    assert "[mrad]" in _axes(f6, "a)").get_ylabel()
    # the force-error axis is scaled by the error from metrics.force_from on, not by the start
    ax_f = _axes(f6, "f)")
    late = sig["lam_err"][sig["t"] >= 0.1].to_numpy()                 # force_from of the short runs
    lo, hi = ax_f.get_ylim()
    assert lo <= late.min() and hi >= late.max() and (hi - lo) <= 1.3 * (late.max() - late.min())
    assert len(fig6_lines := [ln for ln in _axes(f6, "f)").get_lines()]) == 1, fig6_lines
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
    # by default: the force error, the real tip's error, the effort, in display units, short names
    assert [ax.get_title("left") for ax in fig.axes] == ["force err RMS [%]", "tip err RMS last [mrad]", "effort RMS [N m]"]
    assert {ax.get_xlabel() for ax in fig.axes} == {"K_F"}
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["2", "5", "not ok"]
    assert fig.legends[0].get_title().get_text() == "Lambda"
    for m, scale in (("tip_err_rms_last", 1e3), ("force_err_rms_pct", 1.0)):      # rad shown in mrad
        for lam in (2.0, 5.0):
            (ln,) = [ln for ln in _lines(fig).values() if ln.get_gid() == f"{m}|controller.gains.K_F|controller.gains.Lambda={lam}"]
            sub = tab[tab["controller.gains.Lambda"] == lam].sort_values("controller.gains.K_F")
            np.testing.assert_array_equal(ln.get_xdata(), sub["controller.gains.K_F"].to_numpy())
            np.testing.assert_allclose(ln.get_ydata(), scale * sub[m].to_numpy(), rtol=1e-15)
    # other metrics on request
    figs = sweep_figures(tf, metrics=["e_max", "e_rms", "force_err_max_pct"])
    (ln,) = [ln for ln in _lines(figs["sweep_controller_gains_K_F"]).values()
             if ln.get_gid() == "e_max|controller.gains.K_F|controller.gains.Lambda=5.0"]
    np.testing.assert_allclose(ln.get_ydata(), 1e3 * tab[tab["controller.gains.Lambda"] == 5.0]
                               .sort_values("controller.gains.K_F")["e_max"].to_numpy(), rtol=1e-15)
    # heat map cells: the pivot of the table (independently, with pandas), in display units
    hm = figs["heatmap"]
    for m, scale in (("e_rms", 1e3), ("force_err_max_pct", 1.0)):
        (mesh,) = [c for ax in hm.axes for c in ax.collections if c.get_gid() == f"heatmap|{m}"]
        want = scale * tab.pivot(index="controller.gains.Lambda", columns="controller.gains.K_F", values=m).to_numpy()
        got = np.ma.filled(mesh.get_array().astype(float), np.nan).reshape(want.shape)
        np.testing.assert_allclose(got, want, rtol=1e-15)
        assert [t.get_text() for t in hm.axes[0].get_xticklabels()] == ["0.5", "1"]
    assert np.isnan(want).sum() == 0 and np.isnan(
        tab.pivot(index="controller.gains.Lambda", columns="controller.gains.K_F", values="e_rms").to_numpy()).sum() == 1


def test_a_log_spaced_axis_is_drawn_on_a_log_scale(tmp_path):
    from _review import write_log_sweep
    from nfexp.review.figures import log_spaced, sweep_figures
    from nfexp.review.folders import TableFolder

    figs = sweep_figures(TableFolder.read(write_log_sweep(tmp_path / "s")))
    assert {ax.get_xscale() for ax in figs["sweep_controller_adaptation_F_W"].axes} == {"log"}
    assert {ax.get_xscale() for ax in figs["sweep_controller_adaptation_force_gain"].axes} == {"linear"}
    assert log_spaced(np.logspace(-1, 1, 5)) and log_spaced([1, 10, 1000]) and not log_spaced([0.5, 1, 2])
    assert not log_spaced(np.linspace(1, 100, 10)) and not log_spaced([0, 1, 10, 100])


def test_a_metric_that_does_not_vary_gets_no_panel(tmp_path):
    from _review import write_log_sweep
    from nfexp.review.figures import sweep_figures
    from nfexp.review.folders import ReviewError, TableFolder

    tf = TableFolder.read(write_log_sweep(tmp_path / "s"))
    fig = sweep_figures(tf, metrics=None)["sweep_controller_adaptation_F_W"]
    assert len(fig.axes) == 3
    tf.table["effort_rms"] = 3.0
    fig = sweep_figures(tf)["sweep_controller_adaptation_F_W"]
    assert [ax.get_title("left") for ax in fig.axes] == ["force err RMS [%]", "tip err RMS last [mrad]"]
    with pytest.raises(ReviewError, match="--metrics nope"):
        sweep_figures(tf, metrics=["nope"])


def test_study_bars_are_ratios_to_the_baseline(study, tmp_path):
    from _review import write_battery_study
    from nfexp.review.figures import study_figures
    from nfexp.review.folders import TableFolder

    tab = pd.read_parquet(study / "study.parquet")
    (fig,) = study_figures(TableFolder.read(study)).values()
    for m in ("e_rms_last", "force_err_rms_pct"):
        (bars,) = [b for ax in fig.axes for b in ax.containers if b.patches[0].get_gid() == f"{m}|headline"]
        want = [tab[(tab.scenario == s) & (tab.controller == "headline")][m].iloc[0]
                / tab[(tab.scenario == s) & (tab.controller == "baseline-pd")][m].iloc[0] for s in ("nominal", "torque-step")]
        np.testing.assert_allclose([b.get_width() for b in bars], want, rtol=1e-15)
        assert not [b for ax in fig.axes for b in ax.containers if b.patches[0].get_gid() == f"{m}|baseline-pd"]
    ax = [a for a in fig.axes if a.get_title("left").startswith("e RMS last")][0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["nominal", "torque-step"]
    assert ax.get_xscale() == "log" and ax.get_xlabel() == "ratio to baseline-pd"
    (base,) = [ln for ln in ax.get_lines() if ln.get_gid() == "baseline|e_rms_last|baseline-pd"]
    assert list(base.get_xdata()) == [1.0, 1.0]
    # round-off: drawn at 1e-6, hatched, the axis not stretched to 1e-12
    (fig,) = study_figures(TableFolder.read(write_battery_study(tmp_path / "b"))).values()
    ax = [a for a in fig.axes if a.get_title("left").startswith("force err RMS")][0]
    (bars,) = [b for b in ax.containers if b.patches[0].get_gid() == "force_err_rms_pct|exact"]
    w = [b.get_width() for b in bars]
    assert w[0] == 1e-6 and bars[0].get_hatch() == "////" and w[1] == pytest.approx(0.1, rel=1e-12) and not bars[1].get_hatch()
    assert ax.get_xlim()[0] >= 1e-7
    assert "\u2264 1e-06 (round-off)" in [t.get_text() for t in fig.legends[0].get_texts()]


def test_a_controller_has_one_colour_in_every_figure(runs, study):
    """The study's bars and the overlay of its runs give each controller the same colour."""
    from matplotlib.colors import to_hex

    from nfexp.review.figures import run_figures, study_figures
    from nfexp.review.folders import RunFolder, TableFolder

    (fig,) = study_figures(TableFolder.read(study)).values()
    bar = {b.patches[0].get_gid().split("|")[1]: to_hex(b.patches[0].get_facecolor()) for ax in fig.axes for b in ax.containers}
    over = run_figures([RunFolder(p) for p in runs])["fig5_control"]
    legend = {t.get_text(): to_hex(h.get_color()) for t, h in zip(over.legends[0].get_texts(), over.legends[0].legend_handles)}
    assert bar["headline"] == legend["headline"]
    base = [ln for ax in fig.axes for ln in ax.get_lines() if (ln.get_gid() or "").startswith("baseline|")][0]
    assert to_hex(base.get_color()) == legend["baseline-pd"]
    assert len(set(legend[k] for k in ("headline", "baseline-pd", "paper"))) == 3


def test_tuning_figures_history_importances_best(tmp_path):
    import optuna

    from _review import write_tuning
    from nfexp.review.figures import figures_for

    folder = write_tuning(tmp_path / "t")
    tab = pd.read_parquet(folder / "summary.parquet")
    figs = figures_for([folder])
    assert {"tune_history", "tune_importance", "tune_best", "sweep_controller_gains_K_F"} <= set(figs)
    (ax,) = figs["tune_history"].axes
    lines = {ln.get_gid(): ln for ln in ax.get_lines()}
    feas = tab[tab.feasible]
    np.testing.assert_array_equal(lines["history|feasible"].get_ydata(), feas["objective"].to_numpy())
    np.testing.assert_array_equal(lines["history|infeasible"].get_xdata(), tab[~tab.feasible]["trial"].to_numpy())
    best = tab["objective"].where(tab.feasible).cummin().ffill()             # pandas: the best feasible so far
    ok = best.notna().to_numpy()
    np.testing.assert_array_equal(lines["history|best"].get_ydata(), best[ok].to_numpy())
    assert "1 force_err_rms_pct" not in ax.get_title("left") and "objective = force_err_rms_pct" in ax.get_title("left")
    assert [t.get_text() for t in figs["tune_history"].legends[0].get_texts()] == [
        "feasible trial", "infeasible trial", "best feasible so far"]
    # Optuna's own importances, drawn as they are
    study = optuna.load_study(study_name="tune-kf", storage=f"sqlite:///{folder / 'optuna.db'}")
    want = optuna.importance.get_param_importances(study)
    (ax,) = figs["tune_importance"].axes
    got = {b.get_gid().split("|", 1)[1]: b.get_width() for b in ax.patches}
    assert got == pytest.approx(dict(want), rel=1e-12) and sum(got.values()) == pytest.approx(1.0)
    assert [t.get_text() for t in ax.get_yticklabels()] == [{"controller.gains.K_F": "K_F"}.get(k, "F_W") for k in want]
    # the best feasible trial: its values, and where they lie in the searched ranges (K_F on a log scale)
    b = tab[tab.feasible].sort_values("objective").iloc[0]
    (ax,) = figs["tune_best"].axes
    pos = {p.get_gid(): p.get_width() for p in ax.patches}
    assert pos["best|controller.gains.K_F"] == pytest.approx(np.log(b["controller.gains.K_F"] / 0.05) / np.log(20.0))
    assert pos["best|controller.adaptation.F_W"] == pytest.approx((b["controller.adaptation.F_W"] - 1) / 49)
    assert f"K_F = {b['controller.gains.K_F']:.3g}" in [t.get_text() for t in ax.get_yticklabels()]
    # the scatter of every trial: a colour with a legend for each kind, K_F on its (log) search scale
    fig = figs["sweep_controller_gains_K_F"]
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["feasible trial", "infeasible trial"]
    assert {a.get_xscale() for a in fig.axes} == {"log"}


def test_disturbance_onsets_are_marked(runs, tmp_path):
    from _review import make_run
    from nfexp.review.figures import run_figures
    from nfexp.review.folders import RunFolder

    r = make_run(tmp_path, "headline", ["disturbances=[{type: torque_step, joint: 1, amplitude: 0.5, t_start: 0.3}]"])
    figs = run_figures([RunFolder(r.folder)])
    marks = [ln for ax in figs["fig6_adaptation"].axes for ln in ax.get_lines() if (ln.get_gid() or "").startswith("onset:")]
    assert len(marks) == 3 and all(list(ln.get_xdata()) == [0.3, 0.3] for ln in marks)
    assert "disturbance onset" in [t.get_text() for t in figs["fig5_control"].legends[0].get_texts()]
    assert not [ln for ax in run_figures([RunFolder(runs[0])])["fig6_adaptation"].axes for ln in ax.get_lines()
                if (ln.get_gid() or "").startswith("onset:")]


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


def test_plot_metrics_option(sweep, runs, tmp_path):
    from nfexp.cli import app

    r = runner.invoke(app, ["plot", str(sweep), "-o", str(tmp_path / "s"), "--metrics", "e_max,h_max"])
    assert r.exit_code == 0, r.output
    for args in (["--metrics", "nope"], ["--metrics", ","]):
        r = runner.invoke(app, ["plot", str(sweep), "-o", str(tmp_path / "x"), *args])
        assert r.exit_code == 2 and r.stderr.startswith("error: --metrics") and len(r.stderr.splitlines()) == 1, r.output
    r = runner.invoke(app, ["plot", str(runs[0]), "-o", str(tmp_path / "x"), "--metrics", "e_max"])
    assert r.exit_code == 2 and "for a sweep or a study" in r.stderr
    assert not (tmp_path / "x").exists()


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


# ----------------------------------------------------------------------------- readable as a reader sees it
# Each kind of figure is drawn at the size it is written and looked at the way a reader would:
# no two pieces of text overlap, no legend lies on data, no panel collapsed, no layout warning.

def _texts(fig):
    """Every text artist a reader sees, with what it is (for the message)."""
    out = []

    def add(t, what):
        if t is not None and t.get_visible() and t.get_text().strip():
            out.append((t, what))

    if getattr(fig, "_suptitle", None) is not None:
        add(fig._suptitle, "suptitle")
    for t in fig.texts:
        if t is not getattr(fig, "_suptitle", None):
            add(t, "figure text")
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    for lg in legends:
        add(lg.get_title(), "legend title")
        for t in lg.get_texts():
            add(t, "legend")
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        where = ax.get_title("left") or ax.get_title() or ax.get_ylabel() or "axes"
        for loc in ("left", "center", "right"):
            add(ax.title if loc == "center" else getattr(ax, f"_{loc}_title"), f"{where}: title")
        add(ax.xaxis.label, f"{where}: xlabel")
        add(ax.yaxis.label, f"{where}: ylabel")
        for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y")):
            lo, hi = sorted(axis.get_view_interval())
            add(axis.get_offset_text(), f"{where}: {name} offset")
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                loc = tick.get_loc()
                if loc is not None and lo - 1e-9 * abs(hi - lo) <= loc <= hi + 1e-9 * abs(hi - lo):
                    add(tick.label1, f"{where}: {name} tick")
                    add(tick.label2, f"{where}: {name} tick")
        for t in ax.texts:
            add(t, f"{where}: text")
    return out


def _overlap(a, b, tol=0.5):
    return min(a.x1, b.x1) - max(a.x0, b.x0) > tol and min(a.y1, b.y1) - max(a.y0, b.y0) > tol


def _data_points(ax):
    """Display coordinates of what is drawn in the axes: the lines (densified) and the bars' corners."""
    pts = []
    for ln in ax.get_lines():
        if not ln.get_visible():
            continue
        xy = np.column_stack([np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)])
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if len(xy) == 0:
            continue
        d = ln.get_transform().transform(xy)
        if len(d) > 1 and ln.get_linestyle() not in ("None", "none", " ", ""):
            s = np.linspace(0, 1, 12)[:, None, None]
            d = (d[:-1][None] * (1 - s) + d[1:][None] * s).reshape(-1, 2)
        pts.append(d)
    for p in ax.patches:
        if p.get_visible() and p.get_height() if hasattr(p, "get_height") else False:
            bb = p.get_window_extent()
            pts.append(np.array([[bb.x0, bb.y1], [bb.x1, bb.y1], [(bb.x0 + bb.x1) / 2, bb.y1]]))
    if not pts:
        return np.empty((0, 2))
    d = np.concatenate(pts)
    box = ax.get_window_extent()
    inside = (d[:, 0] >= box.x0) & (d[:, 0] <= box.x1) & (d[:, 1] >= box.y0) & (d[:, 1] <= box.y1)
    return d[inside]


def readability_problems(fig) -> list[str]:
    import warnings

    from matplotlib.transforms import Bbox

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fig.canvas.draw()
    probs = [f"warning: {w.message}" for w in caught if "layout" in str(w.message) or "collapsed" in str(w.message)]
    r = fig.canvas.get_renderer()
    texts = [(t.get_window_extent(r), t.get_text(), what) for t, what in _texts(fig)]
    W, H = fig.bbox.width, fig.bbox.height           # the saved figure is this canvas (no tight crop)
    for bb, text, what in texts:
        if bb.x0 < -0.5 or bb.y0 < -0.5 or bb.x1 > W + 0.5 or bb.y1 > H + 0.5:
            probs.append(f"text outside the figure: {what} {text!r}")
    for i in range(len(texts)):
        for j in range(i + 1, len(texts)):
            (a, ta, wa), (b, tb, wb) = texts[i], texts[j]
            if _overlap(a, b):
                probs.append(f"text overlap: {wa} {ta!r} and {wb} {tb!r}")
    for ax in fig.axes:
        if ax.get_visible():
            bb = ax.get_window_extent(r)
            if getattr(ax, "_colorbar", None) is not None:       # a colour bar is thin by design: its length counts
                bb = Bbox.from_bounds(0, 0, max(bb.width, bb.height), max(bb.width, bb.height))
            if bb.width < 30 or bb.height < 30:
                probs.append(f"collapsed axes {ax.get_title('left') or ax.get_ylabel()!r}: {bb.width:.0f} x {bb.height:.0f} px")
    for lg in list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]:
        lb = lg.get_window_extent(r)
        for ax in fig.axes:
            pts = _data_points(ax)
            n = int(((pts[:, 0] > lb.x0) & (pts[:, 0] < lb.x1) & (pts[:, 1] > lb.y0) & (pts[:, 1] < lb.y1)).sum())
            if n:
                probs.append(f"legend {[t.get_text() for t in lg.get_texts()][:3]} covers {n} data points of "
                             f"{ax.get_title('left') or ax.get_ylabel()!r}")
            if lg in fig.legends and _overlap(lb, ax.get_window_extent(r), tol=1.0):
                probs.append(f"figure legend lies on the panel {ax.get_title('left') or ax.get_ylabel()!r}")
    return probs


def _all_figures(runs, sweep, study, tmp_path):
    from nfexp.review.figures import figures_for, run_figures, study_figures, sweep_figures
    from nfexp.review.folders import RunFolder, TableFolder
    from _review import write_battery_study, write_big_grid, write_log_sweep, write_tuning

    figs = {f"run/{k}": f for k, f in run_figures([RunFolder(runs[0])]).items()}
    figs |= {f"pd/{k}": f for k, f in run_figures([RunFolder(runs[1])]).items()}
    figs |= {f"overlay/{k}": f for k, f in run_figures([RunFolder(p) for p in runs]).items()}
    figs |= {f"sweep/{k}": f for k, f in sweep_figures(TableFolder.read(sweep)).items()}
    figs |= {f"logsweep/{k}": f for k, f in sweep_figures(TableFolder.read(write_log_sweep(tmp_path / "ls"))).items()}
    figs |= {f"grid/{k}": f for k, f in sweep_figures(TableFolder.read(write_big_grid(tmp_path / "g"))).items()}
    figs |= {f"study/{k}": f for k, f in study_figures(TableFolder.read(study)).items()}
    figs |= {f"battery/{k}": f for k, f in study_figures(TableFolder.read(write_battery_study(tmp_path / "b"))).items()}
    figs |= {f"tuning/{k}": f for k, f in figures_for([write_tuning(tmp_path / "t")]).items()}
    return figs


def test_every_kind_of_figure_is_readable(runs, sweep, study, tmp_path):
    """Run, overlay, sweep (log axis, long names), 2-D heat map, study: nothing overlaps, nothing collapsed."""
    import matplotlib.pyplot as plt

    from nfexp.review.figures import paper_style

    with paper_style():
        figs = _all_figures(runs, sweep, study, tmp_path)
        assert {"logsweep/heatmap", "grid/heatmap", "battery/study_bars", "overlay/fig6_adaptation",
                "tuning/tune_history", "tuning/tune_importance", "tuning/tune_best"} <= set(figs)
        problems = {name: readability_problems(f) for name, f in figs.items()}
    for f in figs.values():
        plt.close(f)
    bad = {k: v for k, v in problems.items() if v}
    assert not bad, "\n".join(f"{k}: {p}" for k, v in bad.items() for p in v[:6])


def test_the_readability_check_finds_what_it_looks_for():
    """The check itself: overlapping labels, a legend on the data, a text beyond the figure's edge
    and a collapsed panel are each reported."""
    import matplotlib.pyplot as plt

    from nfexp.review.figures import paper_style

    with paper_style():
        fig, ax = plt.subplots(figsize=(3, 2))
        ax.plot(np.linspace(0, 1, 50), np.linspace(0, 1, 50), label="a line")
        ax.text(0.5, 0.5, "one text")
        ax.text(0.5, 0.5, "another text")
        ax.legend(loc="center")
        probs = readability_problems(fig)
        plt.close(fig)
        assert any(p.startswith("text overlap") and "one text" in p for p in probs)
        assert any(p.startswith("legend") and "covers" in p for p in probs)
        assert not any(p.startswith("text outside") for p in probs)
        fig, ax = plt.subplots(figsize=(3, 2), layout="none")     # (the constrained layout would make room)
        ax.text(1.02, 0.5, "beyond the right edge", transform=fig.transFigure)
        probs = readability_problems(fig)
        plt.close(fig)
        assert any(p.startswith("text outside the figure") and "beyond the right edge" in p for p in probs), probs
        fig = plt.figure(figsize=(3, 2), layout="none")
        fig.add_axes([0.1, 0.1, 0.8, 0.05])
        probs = readability_problems(fig)
        plt.close(fig)
        assert any(p.startswith("collapsed axes") for p in probs)


@pytest.mark.parametrize("law", ["regressor", "rbf"])
def test_fig6_shows_what_each_competitor_adapts(law, tmp_path):
    """Fig. 6's adaptation panels (issue 19): the regressor law's a_hat1..7 (the W block's first
    seven columns) in the weights' panel and nothing in the width and centre panels; the RBF
    network's weights, and its centres and widths drawn flat (held)."""
    from conftest import EXPERIMENTS
    from nfexp import run_to_folder
    from nfexp.config import load_experiment
    from nfexp.review.figures import run_figures
    from nfexp.review.folders import RunFolder

    exp = load_experiment(EXPERIMENTS / f"{law}.yaml", sets=["simulation.t_end=0.5", "output.rulebase_every=10"])
    folder = run_to_folder(exp, tmp_path).folder
    rb = pd.read_parquet(folder / "rulebase.parquet")
    f6 = run_figures([RunFolder(folder)])["fig6_adaptation"]
    wl = _axes(f6, "b)").get_lines()
    Wcols = [c for c in rb.columns if c.startswith("W_")]
    if law == "regressor":
        assert [ln.get_gid() for ln in wl] == [f"{folder.name}:a_hat{i}" for i in range(1, 8)]
        for ln, col in zip(wl, Wcols[:7]):
            np.testing.assert_array_equal(ln.get_ydata(), rb[col].to_numpy())
        assert np.ptp(rb[Wcols[5]].to_numpy()) > 0          # a_hat6 (gravity) moves
        assert not _axes(f6, "c)").get_lines() and not _axes(f6, "d)").get_lines()
        assert "a_hat" in " ".join(t.get_text() for t in _axes(f6, "c)").texts)
    else:
        assert len(wl) == len(Wcols) and max(np.ptp(ln.get_ydata()) for ln in wl) > 0
        for ln in _axes(f6, "d)").get_lines():
            assert np.ptp(ln.get_ydata()) == 0.0             # centres held


def test_the_default_batterys_controllers_have_distinct_colours():
    """The README's study figure (issue 19): every controller of the default battery its own colour."""
    import yaml

    from nfexp.review.figures import colors_for, paper_style
    from nfexp.studies.disturb import DEFAULT_BATTERY

    ctrl = list(yaml.safe_load(DEFAULT_BATTERY.read_text())["controllers"])
    assert len(ctrl) > 8                                  # more than the style's cycle
    with paper_style() as plt:
        from matplotlib.colors import to_hex

        cols = [to_hex(c) for c in colors_for(plt, ctrl)]
    assert len(set(cols)) == len(ctrl), dict(zip(ctrl, cols))


def test_a_run_that_did_not_end_ok_is_marked_in_the_study_bars(study, tmp_path):
    """A diverged run's metrics are those of its samples up to the stop: its bar is cross-hatched and
    the legend says so; the others are drawn as before."""
    import shutil

    from nfexp.review.figures import study_figures
    from nfexp.review.folders import TableFolder

    copy = tmp_path / "s"
    shutil.copytree(study, copy)
    tab = pd.read_parquet(copy / "study.parquet")
    tab.loc[(tab.scenario == "torque-step") & (tab.controller == "headline"), "status"] = "diverged"
    tab.to_parquet(copy / "study.parquet", index=False)
    for folder, marked in ((study, False), (copy, True)):
        (fig,) = study_figures(TableFolder.read(folder)).values()
        (bars,) = [b for ax in fig.axes for b in ax.containers if b.patches[0].get_gid() == "force_err_rms_pct|headline"]
        assert [b.get_hatch() for b in bars] == [None, "xxxx" if marked else None]
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert ("did not end ok (up to its stop)" in labels) == marked


def test_tick_labels_are_plain_text_and_the_power_of_ten_is_mathtext():
    """Under the paper style a tick label is plain text (the numbers of matplotlib's own formatter,
    not parsed as mathtext one by one) and the axis' power of ten is still set as mathtext; a log
    axis keeps its own formatter."""
    from matplotlib.ticker import LogFormatterSciNotation, ScalarFormatter

    from nfexp.review.figures import STYLE, paper_style

    with paper_style() as plt:
        fig, (ax, lx) = plt.subplots(1, 2)
        ax.plot([0.0, 1.0], [1.0e-5, 3.0e-5])
        lx.plot([1.0, 1.0e4], [1.0, 2.0])
        lx.set_xscale("log")
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_yticklabels()]
    with plt.style.context(str(STYLE)):
        plain = ScalarFormatter(useMathText=False)
    plain.set_axis(ax.yaxis)
    want = plain.format_ticks(ax.yaxis.get_ticklocs())
    assert labels and labels == want and not any("$" in s for s in labels), (labels, want)
    off = ax.yaxis.get_offset_text().get_text()
    assert off.startswith(r"$\times") and "10^{\N{MINUS SIGN}5}" in off, off      # x10^-5, as mathtext
    assert isinstance(lx.xaxis.get_major_formatter(), LogFormatterSciNotation)
    plt.close(fig)
