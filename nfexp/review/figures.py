"""Paper-style figures (matplotlib) of runs, sweeps and studies, drawn from their folders' files.

Every figure is drawn under the style file ``paper.mplstyle`` beside this module (sizes, fonts,
line widths: legible at print size); no plot sets its own sizes.  Axes carry the quantity and its
SI unit (from :mod:`nfexp.layout`).  Every line drawn from a table carries a ``gid``
``<run id>:<column>`` (or ``<run id>:<expression>``), so what is drawn can be checked against the
Parquet files.

* :func:`run_figures` (one run, or several overlaid, legends from the run names): the paper's
  Fig. 4 (desired tip velocity, path, desired force), Fig. 5 (total, compensatory, PD, force
  control), Fig. 6 (motion error, weights, widths, centres, desired and realised force, force
  error) and the arm's path on the constraint;
* :func:`sweep_figures`: each metric against each swept parameter, and a heat map per metric
  for a 2-D grid;
* :func:`study_figures`: grouped bars of the metrics per scenario and controller.
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .entities import rule_columns, signal_unit
from .folders import METRIC_UNITS, RunFolder, TableFolder, finite, unique_labels

STYLE = Path(__file__).with_name("paper.mplstyle")
FORMATS = ("png", "pdf", "svg")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


@contextmanager
def paper_style():
    """The paper style, for the figures made inside the block."""
    plt = _plt()
    with plt.style.context(str(STYLE)):
        yield plt


def _unit(col: str) -> str:
    u = signal_unit(col)[0]
    return f" [{u}]" if u else ""


def _colors(plt, n):
    cyc = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return [cyc[i % len(cyc)] for i in range(n)]


# ----------------------------------------------------------------------------- runs


def _quiet(fn):
    """Draw with numpy's floating-point warnings off: a diverged run's NaN and inf are drawn as gaps,
    not reported as RuntimeWarnings with source lines on stderr."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with np.errstate(all="ignore"):
            return fn(*args, **kwargs)
    return wrapper


@_quiet
def run_figures(runs: list[RunFolder]) -> dict:
    """Figures of one run, or of several overlaid: ``{name: matplotlib Figure}``.

    Names: ``fig4_reference``, ``fig5_control``, ``fig6_adaptation``, ``arm_path``.
    """
    runs = list(runs)
    unique_labels(runs)
    with paper_style() as plt:
        return {"fig4_reference": _fig4(plt, runs), "fig5_control": _fig5(plt, runs),
                "fig6_adaptation": _fig6(plt, runs), "arm_path": _arm_path(plt, runs)}


def _series(ax, runs, cols, colors, *, comp_labels=None, styles=("-", "--", ":", "-.")):
    """Draw columns of each run's signal table against t: single run, one colour per column;
    several runs, one colour per run and one line style per column."""
    overlay = len(runs) > 1
    for i, run in enumerate(runs):
        sig = run.signals
        t = sig["t"].to_numpy()
        for m, col in enumerate(cols):
            label = (comp_labels or cols)[m]
            kw = {"color": colors[i], "linestyle": styles[m % len(styles)]} if overlay else {}
            ln, = ax.plot(t, sig[col].to_numpy(), label=f"{run.label}: {label}" if overlay else label, **kw)
            ln.set_gid(f"{run.run_id}:{col}")
    ax.set_xlabel("t [s]")
    if not overlay:
        ax.legend(loc="best")


def _bottom_xlabels(axs):
    """A grid sharing t: the time label on the bottom row only."""
    for ax in axs[:-1].flat:
        ax.set_xlabel("")


def _run_legend(fig, runs, colors, styles=()):
    """Several runs: one legend for the figure, a colour per run (and a line style per component)."""
    if len(runs) < 2:
        return
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=c, label=r.label) for r, c in zip(runs, colors)]
    handles += [Line2D([], [], color="0.3", linestyle=ls, label=lab) for lab, ls in zip(styles, ("-", "--", ":"))]
    fig.legend(handles=handles, loc="outside upper center", ncols=min(len(handles), 5))


def _fig4(plt, runs):
    fig, axs = plt.subplots(1, 3, figsize=(7.0, 2.3))
    cols = _colors(plt, len(runs))
    a, b, c = axs
    for i, run in enumerate(runs):
        sig = run.signals
        _, _, R = run.geometry()
        t = sig["t"].to_numpy()
        kw = {"color": cols[i]} if len(runs) > 1 else {}
        ln, = a.plot(t, R * sig["dtheta_d"].to_numpy(), label=run.label, **kw)
        ln.set_gid(f"{run.run_id}:R*dtheta_d")
        phi_d = sig["phi_d"].to_numpy()
        ln, = b.plot(R * np.cos(phi_d), R * np.sin(phi_d), label=run.label, **kw)
        ln.set_gid(f"{run.run_id}:R*cos(phi_d),R*sin(phi_d)")
        ln, = c.plot(t, sig["lam_d"].to_numpy(), label=run.label, **kw)
        ln.set_gid(f"{run.run_id}:lam_d")
    _, _, R0 = runs[0].geometry()
    ang = np.linspace(0, 2 * np.pi, 361)
    b.plot(R0 * np.cos(ang), R0 * np.sin(ang), color="0.7", linewidth=0.6, zorder=0, label="constraint")
    b.set_aspect("equal")
    b.set_xlabel("x [m]")
    b.set_ylabel("y [m]")
    a.set_title("a) desired velocity of the tip")
    a.set_ylabel(r"$R\,\dot\varphi_d$ [m/s]")
    a.set_xlabel("t [s]")
    b.set_title("b) desired path of the tip")
    c.set_title("c) desired force")
    c.set_ylabel(r"$\lambda_d$" + _unit("lam_d"))
    c.set_xlabel("t [s]")
    _run_legend(fig, runs, cols)
    return fig


def _fig5(plt, runs):
    fig, axs = plt.subplots(2, 2, figsize=(7.0, 4.4), sharex=True)
    cols = _colors(plt, len(runs))
    spec = [("a) total control", ["u1", "u2"], "u", ["$u_1$", "$u_2$"]),
            ("b) compensatory control", ["uc1", "uc2"], r"u_C = \hat f", [r"$\hat f_1$", r"$\hat f_2$"]),
            ("c) PD control", ["upd1", "upd2"], "u_{PD}", ["$u_{PD,1}$", "$u_{PD,2}$"]),
            ("d) force control", ["uf1", "uf2"], "u_F", ["$u_{F,1}$", "$u_{F,2}$"])]
    for ax, (title, cs, sym, labels) in zip(axs.flat, spec):
        _series(ax, runs, cs, cols, comp_labels=labels)
        ax.set_title(title)
        ax.set_ylabel(f"${sym}$" + _unit(cs[0]))
    _bottom_xlabels(axs)
    _run_legend(fig, runs, cols, ["component 1", "component 2"])
    return fig


def _rule_lines(ax, runs, blocks, colors, ylabel):
    """Every rule's value of the given rule-base blocks over time (the paper's Fig. 6b-d)."""
    drew = False
    for i, run in enumerate(runs):
        rb = run.rulebase
        if rb is None or run.compensator() not in ("neuro_fuzzy", ""):
            continue             # no rule base, or one the controller does not use (compensator none/exact)
        t = rb["t"].to_numpy()
        first = True
        for k, n in enumerate(run.rule_sizes, start=1):
            for block in blocks:
                for col in rule_columns(k, n, block):
                    kw = {"color": colors[i], "alpha": 0.55} if len(runs) > 1 else {}
                    ln, = ax.plot(t, rb[col].to_numpy(), linewidth=0.6,
                                  label=run.label if (first and len(runs) > 1) else None, **kw)
                    ln.set_gid(f"{run.run_id}:{col}")
                    first = False
        drew = True
    if not drew:
        comp = ", ".join(sorted({r.compensator() or "?" for r in runs}))
        ax.text(0.5, 0.5, f"no rule base in use (compensator: {comp})", ha="center", va="center", transform=ax.transAxes)
    ax.set_ylabel(ylabel)
    ax.set_xlabel("t [s]")


def _fig6(plt, runs):
    fig, axs = plt.subplots(3, 2, figsize=(7.0, 6.4), sharex=True)
    cols = _colors(plt, len(runs))
    (a, b), (c, d), (e, f) = axs
    _series(a, runs, ["e"], cols, comp_labels=[r"$e_\theta$"])
    a.set_title("a) motion error")
    a.set_ylabel(r"$e_\theta = \theta_d - \theta$" + _unit("e"))
    _rule_lines(b, runs, ["W"], cols, r"$w_j$ [N m]")
    b.set_title("b) weights of the rule conclusions")
    _rule_lines(c, runs, ["r1", "r2"], cols, r"$r_{ji}$ [1/input unit]")
    c.set_title("c) widths")
    _rule_lines(d, runs, ["c1", "c2"], cols, r"$c_{ji}$ [input unit]")
    d.set_title("d) centres")
    _series(e, runs, ["lam_d", "lam"], cols, comp_labels=[r"$\lambda_d$", r"$\lambda$"])
    e.set_title("e) desired and realised force")
    e.set_ylabel(r"$\lambda$" + _unit("lam"))
    _series(f, runs, ["lam_err"], cols, comp_labels=[r"$\tilde\lambda$"])
    f.set_title("f) force error")
    f.set_ylabel(r"$\tilde\lambda = \lambda_d - \lambda$" + _unit("lam_err"))
    _bottom_xlabels(axs)
    _run_legend(fig, runs, cols, [r"e): $\lambda_d$", r"e): $\lambda$"])
    return fig


def _arm_path(plt, runs, n_poses: int = 6):
    fig, ax = plt.subplots(figsize=(3.6, 3.4))
    cols = _colors(plt, len(runs))
    l1, l2, R = runs[0].geometry()
    ang = np.linspace(0, 2 * np.pi, 361)
    ax.plot(R * np.cos(ang), R * np.sin(ang), color="0.6", linewidth=0.8, label=f"constraint, R = {R:g} m")
    for i, run in enumerate(runs):
        sig = run.signals
        l1, _, R = run.geometry()
        x, y = sig["x"].to_numpy(), sig["y"].to_numpy()
        q1 = sig["q1"].to_numpy()
        for m, k in enumerate(np.linspace(0, len(sig) - 1, n_poses).round().astype(int) if len(sig) else []):
            ex, ey = l1 * np.cos(q1[k]), l1 * np.sin(q1[k])      # NaN or inf (a diverged run) draws nothing
            ln, = ax.plot([0, ex, x[k]], [0, ey, y[k]], "-o", color=cols[i], markersize=2.5, linewidth=1.2,
                          alpha=0.25 + 0.75 * (m + 1) / n_poses)
            ln.set_gid(f"{run.run_id}:pose@{float(sig['t'].iloc[k]):.6g}")
        ln, = ax.plot(x, y, color=cols[i], linewidth=1.6, label=f"{run.label}: tip" if len(runs) > 1 else "tip")
        ln.set_gid(f"{run.run_id}:x,y")
        phi_d = sig["phi_d"].to_numpy()
        ln, = ax.plot(R * np.cos(phi_d), R * np.sin(phi_d), color="k", linewidth=0.7, linestyle="--",
                      label="desired" if i == 0 else None)
        ln.set_gid(f"{run.run_id}:R*cos(phi_d),R*sin(phi_d)")
    ax.plot([0], [0], "ks", markersize=4)
    ax.set_aspect("equal")
    reach = 1.08 * (l1 + l2)
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("the arm's path on the constraint")
    ax.legend(loc="lower left")
    return fig


# ----------------------------------------------------------------------------- sweeps and studies


def _metric_label(m: str) -> str:
    u = METRIC_UNITS.get(m, "")
    return f"{m} [{u}]" if u else m


def _axis_values(col):
    """Numeric positions and tick labels for a swept column (numbers as they are; other values as
    categories in their order of appearance)."""
    vals = list(col)
    try:
        x = np.array([float(v) for v in vals])
        if np.all(np.isfinite(x)):
            return x, None
    except (TypeError, ValueError):
        pass
    cats = list(dict.fromkeys(str(v) for v in vals))
    return np.array([cats.index(str(v)) for v in vals], dtype=float), cats


def _log_if_wide(ax, y):
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if len(y) and np.all(y > 0) and y.max() / y.min() > 100:
        ax.set_yscale("log")


def _grid(plt, n, ncols=3, w=7.0, h_row=2.0):
    ncols = max(1, min(ncols, n))
    nrows = max(1, math.ceil(n / ncols))
    fig, axs = plt.subplots(nrows, ncols, figsize=(w, h_row * nrows + 0.3), squeeze=False)
    for ax in axs.flat[n:]:
        ax.set_visible(False)
    return fig, list(axs.flat[:n])


@_quiet
def sweep_figures(sweep: TableFolder) -> dict:
    """``sweep_<axis>`` for each swept parameter (every metric against it; one line per value of the
    other axes) and, for a 2-D grid, ``heatmap`` (one panel per metric)."""
    tab = sweep.table
    axes, metrics = sweep.axes, sweep.metrics
    ok = tab["status"].astype(str).eq("ok").to_numpy() if "status" in tab.columns else np.ones(len(tab), bool)
    out = {}
    with paper_style() as plt:
        for axis in axes:
            others = [a for a in axes if a != axis]
            fig, axs = _grid(plt, len(metrics))
            x_all, cats = _axis_values(tab[axis])
            groups = tab.groupby(others, sort=True, dropna=False).indices if others else {(): np.arange(len(tab))}
            for ax, m in zip(axs, metrics):
                y_all = np.array([finite(v) for v in tab[m]])
                for key, rows in groups.items():
                    rows = np.asarray(rows)
                    rows = rows[np.argsort(x_all[rows], kind="stable")]
                    key = key if isinstance(key, tuple) else (key,)
                    label = ", ".join(f"{o} = {v}" for o, v in zip(others, key)) or None
                    ln, = ax.plot(x_all[rows], y_all[rows], "-o", label=label)
                    ln.set_gid(f"{m}|{axis}|{label or ''}")
                    bad = rows[~ok[rows]]
                    if len(bad):
                        ax.plot(x_all[bad], np.full(len(bad), np.nanmin(y_all) if np.any(np.isfinite(y_all)) else 0),
                                "x", color="red", label="not ok" if key == next(iter(groups)) else None)
                _log_if_wide(ax, y_all)
                ax.set_xlabel(axis)
                ax.set_ylabel(_metric_label(m))
                if cats:
                    ax.set_xticks(range(len(cats)), cats)
                if others and len(groups) <= 6:
                    ax.legend(loc="best")
            fig.suptitle(f"{sweep.name}: metrics against {axis}", fontsize=9)
            out[f"sweep_{_safe(axis)}"] = fig
        if len(axes) == 2 and _is_grid(tab, axes):       # (not for scattered points, e.g. a tuning study's)
            out["heatmap"] = _heatmaps(plt, sweep, axes, metrics)
    return out


def _is_grid(tab, axes) -> bool:
    """Whether two swept columns form a full grid, each cell once."""
    a0, a1 = (tab[a].astype(str) for a in axes)
    return len(tab) == a0.nunique() * a1.nunique() == len(set(zip(a0, a1)))


def pivot(tab, axes, metric):
    """(x values, y values, Z[y, x]) of a metric over a 2-D grid (NaN where a cell has no ok value)."""
    a0, a1 = axes
    xs = list(dict.fromkeys(tab[a0]))
    ys = list(dict.fromkeys(tab[a1]))
    try:
        xs, ys = sorted(xs), sorted(ys)
    except TypeError:
        pass
    Z = np.full((len(ys), len(xs)), np.nan)
    for _, row in tab.iterrows():
        Z[ys.index(row[a1]), xs.index(row[a0])] = finite(row[metric])
    return xs, ys, Z


def _heatmaps(plt, sweep, axes, metrics):
    fig, axs = _grid(plt, len(metrics), h_row=2.3)
    for ax, m in zip(axs, metrics):
        xs, ys, Z = pivot(sweep.table, axes, m)
        fin = Z[np.isfinite(Z)]
        from matplotlib.colors import LogNorm

        norm = LogNorm() if len(fin) and np.all(fin > 0) and fin.max() / fin.min() > 100 else None
        mesh = ax.pcolormesh(np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5,
                             np.ma.masked_invalid(Z), norm=norm, shading="flat")
        mesh.set_gid(f"heatmap|{m}")
        for (r, c), v in np.ndenumerate(Z):
            ax.text(c, r, "failed" if not np.isfinite(v) else f"{v:.3g}", ha="center", va="center", fontsize=6,
                    color="red" if not np.isfinite(v) else "w")
        ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, (int, float)) else str(v) for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, (int, float)) else str(v) for v in ys])
        ax.set_xlabel(axes[0])
        ax.set_ylabel(axes[1])
        ax.set_title(_metric_label(m))
        ax.grid(False)
        fig.colorbar(mesh, ax=ax, shrink=0.85)
    fig.suptitle(f"{sweep.name}: {axes[0]} x {axes[1]}", fontsize=9)
    return fig


@_quiet
def study_figures(study: TableFolder) -> dict:
    """``study_bars``: one panel per metric, bars grouped by scenario, one bar per controller."""
    tab = study.table
    metrics = study.metrics
    scen = list(dict.fromkeys(tab["scenario"].astype(str)))
    ctrl = list(dict.fromkeys(tab["controller"].astype(str)))
    with paper_style() as plt:
        fig, axs = _grid(plt, len(metrics), ncols=2, h_row=2.2)
        colors = _colors(plt, len(ctrl))
        width = 0.8 / max(1, len(ctrl))
        for ax, m in zip(axs, metrics):
            allv = []
            for j, c in enumerate(ctrl):
                h = []
                for s in scen:
                    rows = tab[(tab["scenario"].astype(str) == s) & (tab["controller"].astype(str) == c)]
                    h.append(finite(rows[m].iloc[0]) if len(rows) else math.nan)
                h = np.array(h)
                allv += list(h)
                bars = ax.bar(np.arange(len(scen)) + (j - (len(ctrl) - 1) / 2) * width, np.nan_to_num(h, nan=0.0),
                              width * 0.95, color=colors[j], label=c)
                for b_ in bars:
                    b_.set_gid(f"{m}|{c}")
                for b_, v in zip(bars, h):
                    if not np.isfinite(v):
                        ax.text(b_.get_x() + b_.get_width() / 2, 0, "n/a", ha="center", va="bottom", fontsize=6,
                                color="red", rotation=90)
            _log_if_wide(ax, allv)
            ax.set_xticks(range(len(scen)), scen, rotation=20, ha="right")
            ax.set_ylabel(_metric_label(m))
            ax.grid(axis="x", visible=False)
        if axs:
            axs[0].legend(loc="best", title="controller")
        fig.suptitle(f"{study.name}: metrics per scenario and controller", fontsize=9)
        return {"study_bars": fig}


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in str(name))


# ----------------------------------------------------------------------------- files


def save_figures(figs: dict, outdir: str | Path, fmt: str = "png") -> list[Path]:
    """Write each figure as ``outdir/<name>.<fmt>`` and close it; returns the files."""
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r}: one of {', '.join(FORMATS)}")
    plt = _plt()
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    with plt.style.context(str(STYLE)):
        for name, fig in figs.items():
            f = out / f"{name}.{fmt}"
            fig.savefig(f, format=fmt)
            plt.close(fig)
            files.append(f)
    return files


def figures_for(paths: list[str | Path]) -> dict:
    """The figures of what the paths are: one run or several (overlaid), one sweep, one study."""
    from .folders import ReviewError, kind_of

    kinds = [kind_of(Path(p)) for p in paths]
    if not paths:
        raise ReviewError("nothing to plot: give a run, sweep or study folder")
    if all(k == "run" for k in kinds):
        return run_figures([RunFolder(p) for p in paths])
    if len(paths) == 1 and kinds[0] == "sweep":
        return sweep_figures(TableFolder.read(paths[0]))
    if len(paths) == 1 and kinds[0] == "study":
        return study_figures(TableFolder.read(paths[0]))
    raise ReviewError(f"{', '.join(str(p) for p in paths)}: give run folders (one or several), "
                      f"or one sweep or one study folder")
