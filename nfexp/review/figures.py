"""Paper-style figures (matplotlib) of runs, sweeps and studies, drawn from their folders' files.

Every figure is drawn under the style file ``paper.mplstyle`` beside this module (sizes, fonts,
line widths: legible at print size); no plot sets its own sizes.  Axes carry the quantity and its
SI unit (from :mod:`nfexp.layout`).  Every line drawn from a table carries a ``gid``
``<run id>:<column>`` (or ``<run id>:<expression>``), so what is drawn can be checked against the
Parquet files.

* :func:`run_figures` (one run, or several overlaid, one legend per figure, outside the panels,
  from the run names): the paper's Fig. 4 (desired tip velocity, path, desired force), Fig. 5
  (total, compensatory, PD, force control; component 2 dashed), Fig. 6 (motion error in mrad,
  weights, widths, centres, desired (dashed) and realised force, force error scaled from
  ``metrics.force_from`` on) and the arm's path on the constraint; disturbance onsets dotted;
* :func:`sweep_figures`: the metrics that matter (force error, tip error, effort; or those asked)
  against each swept parameter, one line per value of a second axis, log axes where the values
  are log-spaced; a heat map per metric for a 2-D grid;
* :func:`study_figures`: each controller relative to the baseline per scenario, log axis, baseline at 1.

Display units are those of :mod:`nfexp.runs.display` (mrad, %, N m), names short (the last
component of a path); a controller or experiment has one colour in every figure (:func:`colors_for`).
"""
from __future__ import annotations

import functools
import math
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .entities import rule_columns, signal_unit
from ..runs.display import (STUDY_DEFAULT, SWEEP_DEFAULT, fmt, metric_label, metric_scale, short_names, signal_scale,
                             signal_shown_unit)
from .folders import RunFolder, TableFolder, finite, unique_labels

STYLE = Path(__file__).with_name("paper.mplstyle")
FORMATS = ("png", "pdf", "svg")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


@contextmanager
def paper_style():
    """The paper style, for the figures made inside the block (their tick labels: :func:`plain_ticks`)."""
    plt = _plt()
    before = set(plt.get_fignums())
    with plt.style.context(str(STYLE)):
        try:
            yield plt
        finally:
            for n in set(plt.get_fignums()) - before:
                plain_ticks(plt.figure(n))


_MATH = r"$\mathdefault{"


@functools.lru_cache(maxsize=1)
def _plain_ticks_formatter():
    from matplotlib.ticker import ScalarFormatter

    class PlainTicks(ScalarFormatter):
        """matplotlib's ScalarFormatter of the style (``axes.formatter.use_mathtext``: the offset and
        the power of ten, e.g. x10^-3, set as mathtext) whose tick labels are plain text: the same
        DejaVu Sans glyphs and Unicode minus, without parsing each label as mathtext (measured under
        cProfile: mathtext's parser was 39 % of drawing and saving a run's four figures, 5 % with
        plain tick labels; matplotlib caches 50 parsed expressions)."""

        def __call__(self, x, pos=None):
            s = super().__call__(x, pos)
            return s[len(_MATH):-2] if s.startswith(_MATH) and s.endswith("}$") else s

    return PlainTicks


def plain_ticks(fig) -> None:
    """Give every axis of ``fig`` whose major formatter is matplotlib's plain ScalarFormatter the
    :class:`PlainTicks` one (log axes and others keep theirs)."""
    from matplotlib.ticker import ScalarFormatter

    cls = _plain_ticks_formatter()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if type(axis.get_major_formatter()) is ScalarFormatter:
                axis.set_major_formatter(cls())


def _unit(col: str) -> str:
    u = signal_shown_unit(col, signal_unit(col)[0])
    return f" [{u}]" if u else ""


def _palette(plt):
    return plt.rcParams["axes.prop_cycle"].by_key()["color"]


#: colour index (in the style's cycle) of the shipped controllers and experiments, so that one
#: controller has one colour in every figure: a study's bars, its runs overlaid, a report
FIXED_COLORS = {"pd": 0, "baseline-pd": 0, "exact": 1, "computed-torque": 1, "nf-paper": 2, "paper": 2,
                "nf-pretrained": 3, "paper-pretrained": 3, "nf-force": 4, "headline": 4,
                "headline-disturbed": 5, "mismatch": 6, "headline-cosim": 7,
                "regressor": 5, "regressor-force": 7, "rbf": 9, "rbf-force": 6, "nf-force-tuned": 10}

#: colours after the style's cycle, so that a figure of more labels than the cycle has (the default
#: battery's ten controllers) still gives each its own: matplotlib's tab10 rest, then tab20's light ones
EXTRA_COLORS = ["#7f7f7f", "#bcbd22", "#c5b0d5", "#98df8a", "#ffbb78", "#aec7e8", "#ff9896", "#c49c94",
                "#f7b6d2", "#9edae5"]


def color_key(label: str) -> str:
    """What a colour belongs to: the controller of a study's run (``<controller>.<scenario>``), the
    experiment name (a run label ``name (run id)``), or the label itself."""
    return str(label).split(" (")[0].split(".")[0]


def colors_for(plt, labels) -> list:
    """One colour per label, the same for the same controller or experiment in every figure: the
    shipped names have fixed colours, other names a colour from a hash of the name; labels that
    would share a colour within one figure take the next free one (:data:`EXTRA_COLORS` extend the
    style's cycle, so up to 18 labels have distinct colours)."""
    pal = _palette(plt) + EXTRA_COLORS
    keys = [color_key(lb) for lb in labels]
    if len(set(keys)) < len(keys):                   # the same controller twice (several scenarios): by label
        keys = [str(lb) for lb in labels]
    import zlib

    taken, out = {}, []
    for k in keys:
        if k in taken:
            out.append(pal[taken[k]])
            continue
        i = FIXED_COLORS.get(k, zlib.crc32(k.encode()) % len(pal))
        used = set(taken.values())
        for d in range(len(pal)):
            if (i + d) % len(pal) not in used:
                i = (i + d) % len(pal)
                break
        taken[k] = i
        out.append(pal[i])
    return out


def _colors(plt, n):
    pal = _palette(plt)
    return [pal[i % len(pal)] for i in range(n)]


# ----------------------------------------------------------------------------- runs


def _quiet(fn):
    """Draw with numpy's floating-point warnings off: a diverged run's NaN and inf are drawn as gaps,
    not reported as RuntimeWarnings with source lines on stderr."""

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


def _series(ax, runs, cols, colors, *, single=None, styles=("-", "--"), scale=1.0):
    """Draw columns of each run's signal table (times ``scale``) against t.  One run: a colour per
    column (``single``); several runs: a colour per run.  Either way a line style per column, so
    two columns that coincide stay told apart (the dashed one drawn on top)."""
    overlay = len(runs) > 1
    for i, run in enumerate(runs):
        sig = run.signals
        t = sig["t"].to_numpy()
        for m, col in enumerate(cols):
            color = colors[i] if overlay else (single or colors)[m % len(single or colors)]
            ln, = ax.plot(t, scale * sig[col].to_numpy(), color=color, linestyle=styles[m % len(styles)],
                          zorder=2 + m)
            ln.set_gid(f"{run.run_id}:{col}" if scale == 1 else f"{run.run_id}:{scale:g}*{col}")
    ax.set_xlabel("t [s]")


def onsets(run: RunFolder) -> list[float]:
    """Times at which the run's disturbances start (torque, noise, payload, parameter change)."""
    out = []
    for d in run.config.get("disturbances") or []:
        if isinstance(d, dict):
            t = d.get("t_start", d.get("t"))
            try:
                t = float(t)
            except (TypeError, ValueError):
                continue
            if math.isfinite(t) and t > 0 and t not in out:
                out.append(t)
    return sorted(out)


def _mark_onsets(axs, runs, colors):
    """A dotted vertical line at every disturbance onset, on every time axis (run colour when overlaid)."""
    drew = False
    for i, run in enumerate(runs):
        for t in onsets(run):
            for ax in axs:
                ln = ax.axvline(t, color=colors[i] if len(runs) > 1 else "0.35", linestyle=":", linewidth=0.9,
                                zorder=1.5)
                ln.set_gid(f"onset:{run.run_id}:{t:g}")
            drew = True
    return drew


def _bottom_xlabels(axs):
    """A grid sharing t: the time label on the bottom row only."""
    for ax in axs[:-1].flat:
        ax.set_xlabel("")


def _figure_legend(fig, runs, colors, entries=(), onset=False, loc="outside upper center"):
    """One legend for the figure, outside the panels: a colour per run (several runs), then the
    series (``entries``: label and line style, colour given for one run), then the disturbance onsets."""
    from matplotlib.lines import Line2D

    handles = []
    if len(runs) > 1:
        handles += [Line2D([], [], color=c, label=r.label) for r, c in zip(runs, colors)]
    for label, kw in entries:
        kw = dict(kw)
        if len(runs) > 1:
            kw["color"] = "0.35"
        handles.append(Line2D([], [], label=label, **kw))
    if onset:
        handles.append(Line2D([], [], color="0.35", linestyle=":", linewidth=0.9, label="disturbance onset"))
    if handles:
        fig.legend(handles=handles, loc=loc, ncols=min(len(handles), 4))


def _fig4(plt, runs):
    fig, axs = plt.subplots(1, 3, figsize=(7.0, 2.3))
    cols = colors_for(plt, [r.label for r in runs])
    a, b, c = axs
    for i, run in enumerate(runs):
        sig = run.signals
        _, _, R = run.geometry()
        t = sig["t"].to_numpy()
        kw = {"color": cols[i]}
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
    _figure_legend(fig, runs, cols)
    return fig


#: the colours of a single run's two components (1 solid, 2 dashed)
def _component_colors(plt):
    pal = _palette(plt)
    return [pal[0], pal[1]]


def _fig5(plt, runs):
    fig, axs = plt.subplots(2, 2, figsize=(7.0, 4.6), sharex=True)
    cols = colors_for(plt, [r.label for r in runs])
    single = _component_colors(plt)
    spec = [("a) total control", ["u1", "u2"], "u"),
            ("b) compensatory control", ["uc1", "uc2"], r"u_C = \hat f"),
            ("c) PD control", ["upd1", "upd2"], "u_{PD}"),
            ("d) force control", ["uf1", "uf2"], "u_F")]
    for ax, (title, cs, sym) in zip(axs.flat, spec):
        _series(ax, runs, cs, cols, single=single)
        ax.set_title(title)
        ax.set_ylabel(f"${sym}$" + _unit(cs[0]))
    onset = _mark_onsets(list(axs.flat), runs, cols)
    _bottom_xlabels(axs)
    _figure_legend(fig, runs, cols, [("component 1", {"color": single[0]}),
                                     ("component 2 (dashed)", {"color": single[1], "linestyle": "--"})], onset)
    return fig


def _rule_lines(ax, runs, blocks, colors, ylabel):
    """Every rule's value of the given rule-base blocks over time (the paper's Fig. 6b-d).

    What the law adapts: the neuro-fuzzy law all three blocks, the RBF network its weights (its
    centres and widths are drawn flat, held), the regressor law a_hat1..a_hat7 (the first seven
    slots of the W block) in the weights' panel and nothing in the others."""
    drew = False
    for i, run in enumerate(runs):
        rb = run.rulebase
        comp = run.compensator()
        if rb is None or comp not in ("neuro_fuzzy", "", "rbf", "regressor"):
            continue             # no rule base, or one the controller does not use (compensator none/exact)
        t = rb["t"].to_numpy()
        if comp == "regressor":
            if "W" not in blocks:
                continue
            for a, col in enumerate([c for c in rb.columns if c.startswith("W_")][:7], start=1):
                kw = {"color": colors[i], "alpha": 0.55} if len(runs) > 1 else {}
                ln, = ax.plot(t, rb[col].to_numpy(), linewidth=0.8, **kw)
                ln.set_gid(f"{run.run_id}:a_hat{a}")
            drew = True
            continue
        for k, n in enumerate(run.rule_sizes, start=1):
            for block in blocks:
                for col in rule_columns(k, n, block):
                    kw = {"color": colors[i], "alpha": 0.55} if len(runs) > 1 else {}
                    ln, = ax.plot(t, rb[col].to_numpy(), linewidth=0.6, **kw)
                    ln.set_gid(f"{run.run_id}:{col}")
        drew = True
    if not drew:
        comp = ", ".join(sorted({r.compensator() or "?" for r in runs}))
        what = "\n(regressor: its a_hat is in the weights' panel)" if "regressor" in comp else ""
        ax.text(0.5, 0.5, f"no rule base in use\n(compensator: {comp}){what}", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_ylabel(ylabel)
    ax.set_xlabel("t [s]")


def force_from(run: RunFolder) -> float:
    """``metrics.force_from`` of the run [s] (0 when the config has none)."""
    try:
        return float(((run.config.get("metrics") or {}).get("force_from")) or 0.0)
    except (TypeError, ValueError):
        return 0.0


def _force_error_axis(ax, runs):
    """The force-error axis scaled by the data from ``metrics.force_from`` on (the steady ripple the
    metrics measure), the earlier part shaded and its peak, off the scale, written there."""
    t0 = max(force_from(r) for r in runs)
    if t0 <= 0:
        return
    late, early = [], []
    for run in runs:
        sig = run.signals
        t, y = sig["t"].to_numpy(), sig["lam_err"].to_numpy()
        late.append(y[(t >= t0) & np.isfinite(y)])
        early.append(y[(t < t0) & np.isfinite(y)])
    late, early = np.concatenate(late), np.concatenate(early)
    if not len(late):
        return
    lo, hi = float(late.min()), float(late.max())
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1e-9) * 0.5
    lo, hi = lo - pad, hi + pad
    ax.axvspan(0.0, t0, color="0.9", zorder=0, linewidth=0)
    if len(early) and (early.min() < lo or early.max() > hi):
        peak = early.max() if early.max() > hi else early.min()      # the extreme off the scale
        ax.set_ylim(lo, hi)
        ax.text(t0 / 2, 0.96, f"start:\n{peak:.3g}\n{signal_unit('lam_err')[0]}", transform=ax.get_xaxis_transform(),
                ha="center", va="top", fontsize=6.5, color="0.2", zorder=5,
                bbox={"facecolor": "0.9", "edgecolor": "none", "pad": 1.0},
                gid="force-start-peak")


def _fig6(plt, runs):
    fig, axs = plt.subplots(3, 2, figsize=(7.0, 6.6), sharex=True)
    cols = colors_for(plt, [r.label for r in runs])
    (a, b), (c, d), (e, f) = axs
    _series(a, runs, ["e"], cols, single=_component_colors(plt), scale=signal_scale("e"))
    a.set_title("a) motion error")
    a.set_ylabel(r"$e_\theta = \theta_d - \theta$" + _unit("e"))
    _rule_lines(b, runs, ["W"], cols, r"$w_j$ [N m]")
    b.set_title("b) weights of the rule conclusions")
    _rule_lines(c, runs, ["r1", "r2"], cols, r"$r_{ji}$ [1/input unit]")
    c.set_title("c) widths")
    _rule_lines(d, runs, ["c1", "c2"], cols, r"$c_{ji}$ [input unit]")
    d.set_title("d) centres")
    lam_colors = ["k", _palette(plt)[0]]
    _series(e, runs, ["lam_d", "lam"], cols, single=lam_colors, styles=("--", "-"))
    for ln in e.get_lines():                         # the desired force (dashed) on top of the realised one
        if ln.get_gid().endswith(":lam_d"):
            ln.set_zorder(4)
    e.set_title("e) desired and realised force")
    e.set_ylabel(r"$\lambda$" + _unit("lam"))
    _series(f, runs, ["lam_err"], cols, single=_component_colors(plt))
    f.set_title("f) force error")
    f.set_ylabel(r"$\tilde\lambda = \lambda_d - \lambda$" + _unit("lam_err"))
    _force_error_axis(f, runs)
    onset = _mark_onsets([a, e, f], runs, cols)
    _bottom_xlabels(axs)
    _figure_legend(fig, runs, cols, [(r"$\lambda_d$ (e, dashed)", {"color": "k", "linestyle": "--"}),
                                     (r"$\lambda$ (e)", {"color": lam_colors[1]})], onset)
    return fig


def _arm_path(plt, runs, n_poses: int = 6):
    fig, ax = plt.subplots(figsize=(3.6, 3.9))
    cols = colors_for(plt, [r.label for r in runs])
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
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncols=2)
    return fig


# ----------------------------------------------------------------------------- sweeps and studies


def _metric_label(m: str) -> str:
    return metric_label(m)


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


def log_spaced(x) -> bool:
    """Whether swept values are best read on a log axis: positive and evenly spaced in log (three
    values or more, a decade or more), or spanning more than two decades."""
    u = np.unique(np.asarray(x, dtype=float))
    u = u[np.isfinite(u)]
    if len(u) < 3 or u[0] <= 0:
        return False
    r = u[1:] / u[:-1]
    return bool((u[-1] / u[0] >= 10 and r.max() / r.min() < 1.05) or u[-1] / u[0] > 100)


def _log_if_wide(ax, y):
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if len(y) and np.all(y > 0) and y.max() / y.min() > 100:
        ax.set_yscale("log")


def _grid(plt, n, ncols=3, w=7.0, h_row=2.0, extra=0.3):
    ncols = max(1, min(ncols, n))
    nrows = max(1, math.ceil(n / ncols))
    fig, axs = plt.subplots(nrows, ncols, figsize=(w, h_row * nrows + extra), squeeze=False)
    for ax in axs.flat[n:]:
        ax.remove()
    return fig, list(axs.flat[:n])


def _varies(y) -> bool:
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    return len(y) > 1 and float(y.max() - y.min()) > 1e-9 * max(abs(float(y.max())), abs(float(y.min())), 1e-300)


def sweep_metrics(tf: TableFolder, metrics=None) -> list[str]:
    """The metrics a sweep figure shows: those asked (``--metrics``), else the force error, the
    real tip's error and the effort; of those, only the ones that vary (at least one panel)."""
    have = tf.metrics
    if metrics:
        bad = [m for m in metrics if m not in have]
        if bad:
            from .folders import ReviewError

            raise ReviewError(f"--metrics {','.join(bad)}: not a metric of {tf.path} (it has: {', '.join(have)})")
        return list(metrics)
    own = is_tuning(tf) and "objective" in have and objective_text(tf.info.get("objective")) not in SWEEP_DEFAULT
    chosen = ((["objective"] if own else []) + [m for m in SWEEP_DEFAULT if m in have]) or have[:3]
    varying = [m for m in chosen if _varies(tf.table[m].map(finite))]
    return varying or chosen[:1]


def axis_types(tf: TableFolder) -> dict:
    """Swept column -> its axis type (grid, zip, random, repeats) from ``sweep.json`` (grid if unknown)."""
    out = {}
    listed = tf.info.get("axes")
    if isinstance(listed, list):
        for a in listed:
            if isinstance(a, dict):
                n = a.get("name") or a.get("path")
                if isinstance(n, list):
                    n = None
                if n:
                    out[str(n)] = str(a.get("type", "grid"))
    return {a: out.get(a, "grid") for a in tf.axes}


def axis_scales(tf: TableFolder) -> dict:
    """Swept column -> ``log`` where ``sweep.json`` says the axis was searched or drawn on a log scale."""
    out = {}
    for a in tf.info.get("axes") or []:
        if isinstance(a, dict) and isinstance(a.get("name"), str) and a.get("scale") == "log":
            out[a["name"]] = "log"
    return out


def _second_axis(tab, axis, others, types):
    """The other axis drawn as one line per value: the first with at most 8 values that is not random."""
    for o in others:
        if types.get(o) != "random" and tab[o].astype(str).nunique() <= 8:
            return o
    return None


@_quiet
def sweep_figures(sweep: TableFolder, metrics=None) -> dict:
    """``sweep_<axis>`` for each swept parameter (the metrics against it, one line per value of a
    second axis, the median over any further axes) and, for a 2-D grid, ``heatmap`` (one panel
    per metric)."""
    tab = sweep.table
    axes = sweep.axes
    metrics = sweep_metrics(sweep, metrics)
    types = axis_types(sweep)
    short = short_names(axes)
    ok = tab["status"].astype(str).eq("ok").to_numpy() if "status" in tab.columns else np.ones(len(tab), bool)
    out = {}
    with paper_style() as plt:
        for axis in axes:
            others = [a for a in axes if a != axis]
            tuning = is_tuning(sweep)
            second = None if tuning else _second_axis(tab, axis, others, types)
            rest = [] if tuning else [o for o in others if o != second]
            fig, axs = _grid(plt, len(metrics), h_row=2.1, extra=0.6)
            x_all, cats = _axis_values(tab[axis])
            if tuning:
                feas = tab["feasible"].fillna(False).astype(bool).to_numpy()
                groups = [(True, np.flatnonzero(feas)), (False, np.flatnonzero(~feas))]
                groups = [g for g in groups if len(g[1])]
            elif second is not None:
                keys = list(dict.fromkeys(tab[second]))
                try:
                    keys = sorted(keys)
                except TypeError:
                    pass
                groups = [(k, np.flatnonzero(tab[second].astype(str).to_numpy() == str(k))) for k in keys]
            else:
                groups = [(None, np.arange(len(tab)))]
            colors = ([_palette(plt)[0] if k else "red" for k, _ in groups] if tuning else _colors(plt, len(groups)))
            markers_only = tuning or types.get(axis) in ("random", "tune")
            for ax, m in zip(axs, metrics):
                y_all = np.array([finite(v) for v in tab[m]]) * metric_scale(m)
                for (key, rows), color in zip(groups, colors):
                    xs = np.unique(x_all[rows])
                    ys = np.array([np.nanmedian(y_all[rows][x_all[rows] == v])
                                   if np.any(np.isfinite(y_all[rows][x_all[rows] == v])) else np.nan for v in xs])
                    if tuning:                       # every trial a point (no median over equal values)
                        xs, ys = x_all[rows], y_all[rows]
                    ln, = ax.plot(xs, ys, ("x" if tuning and not key else "o") if markers_only else "-o", color=color,
                                  markersize=3)
                    ln.set_gid(f"{m}|{axis}|" + (f"feasible={key}" if tuning else
                                                 '' if second is None else f'{second}={key}'))
                    bad = rows[~ok[rows]]
                    if len(bad) and not tuning:
                        fin = y_all[np.isfinite(y_all)]
                        ax.plot(x_all[bad], np.full(len(bad), fin.min() if len(fin) else 0.0), "x", color="red",
                                markersize=5, zorder=5)
                _log_if_wide(ax, y_all)
                if cats:
                    ax.set_xticks(range(len(cats)), cats)
                elif log_spaced(x_all) or axis_scales(sweep).get(axis) == "log":
                    ax.set_xscale("log")
                ax.set_xlabel(short[axis])
                ax.set_title(_metric_label(m))
            from matplotlib.lines import Line2D

            handles = []
            if tuning:
                handles += [Line2D([], [], color=c, marker="o" if k else "x", linestyle="none", markersize=3,
                                   label="feasible trial" if k else "infeasible trial") for (k, _), c in zip(groups, colors)]
            elif second is not None:
                handles += [Line2D([], [], color=c, marker="o", markersize=3, label=fmt(k))
                            for (k, _), c in zip(groups, colors)]
            if not ok.all() and not tuning:
                handles.append(Line2D([], [], color="red", marker="x", linestyle="none", label="not ok"))
            if handles:
                title = None if second is None else short[second] + (" (median over " + ", ".join(
                    short[r] for r in rest) + ")" if rest else "")
                fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 6), title=title)
            fig.suptitle(f"{sweep.name}: against {short[axis]}", fontsize=8)
            out[f"sweep_{_safe(axis)}"] = fig
        if len(axes) == 2 and _is_grid(tab, axes):       # (not for scattered points, e.g. a tuning study's)
            out["heatmap"] = _heatmaps(plt, sweep, axes, metrics, short)
    return out


def is_tuning(tf: TableFolder) -> bool:
    """Whether a sweep folder is a tuning study's (``nfexp tune``: trials, objective, feasibility)."""
    return tf.kind == "sweep" and (tf.info.get("kind") == "tune"
                                   or {"trial", "objective", "feasible"} <= set(tf.table.columns))


def objective_text(objective) -> str:
    """The objective as the tuning file wrote it: ``force_err_rms_pct`` or ``2 e_rms_last + force_err_rms_pct``."""
    if not isinstance(objective, dict) or not objective:
        return "objective"
    return " + ".join((f"{w:g} " if w != 1 else "") + str(m) for m, w in objective.items())


def history_figure(plt, trials, objective, feasible, title: str):
    """The optimisation history: every trial's objective (feasible: dots, infeasible: crosses; a
    legend for each) and the best feasible so far (a step line)."""
    n = np.asarray(trials, dtype=float)
    y = np.asarray(objective, dtype=float)
    ok = np.asarray(feasible, dtype=bool)
    order = np.argsort(n, kind="stable")
    n, y, ok = n[order], y[order], ok[order]
    best = np.fmin.accumulate(np.where(ok & np.isfinite(y), y, np.inf))
    fig, ax = plt.subplots(figsize=(7.0, 2.9))
    pal = _palette(plt)
    ln, = ax.plot(n[ok], y[ok], "o", ms=3, color=pal[0], label="feasible trial")
    ln.set_gid("history|feasible")
    if np.any(~ok):
        ln, = ax.plot(n[~ok], y[~ok], "x", ms=4, color="red", label="infeasible trial")
        ln.set_gid("history|infeasible")
    fin = np.isfinite(best)
    ln, = ax.step(n[fin], best[fin], where="post", color="k", linewidth=1.2, label="best feasible so far")
    ln.set_gid("history|best")
    fy = y[np.isfinite(y)]
    if len(fy) and np.all(fy > 0) and fy.max() / fy.min() > 30:
        ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective")
    ax.set_title(title)
    fig.legend(loc="outside lower center", ncols=3)
    return fig


def tuning_figures(tf: TableFolder) -> dict:
    """A tuning study: ``tune_history`` (objective per trial, best so far), ``tune_importance``
    (Optuna's parameter importances, from ``optuna.db``; absent when Optuna cannot compute them)
    and ``tune_best`` (where the best feasible trial lies in each parameter's searched range)."""
    tab = tf.table
    short = short_names(tf.axes)
    feas = tab["feasible"].fillna(False).astype(bool).to_numpy()
    obj = np.array([finite(v) for v in tab["objective"]])
    out = {}
    with paper_style() as plt:
        best_i = int(np.nanargmin(np.where(feas, obj, np.nan))) if np.any(feas & np.isfinite(obj)) else None
        title = f"{tf.name}: objective = {objective_text(tf.info.get('objective'))}"
        if best_i is not None:
            title += f" (best: {fmt(float(obj[best_i]))}, trial {int(tab['trial'].iloc[best_i])})"
        out["tune_history"] = history_figure(plt, tab["trial"].to_numpy(), obj, feas, title)
        imp = param_importances(tf)
        if imp:
            fig, ax = plt.subplots(figsize=(7.0, 0.35 * len(imp) + 1.1))
            names = list(imp)
            bars = ax.barh(np.arange(len(names)), [imp[k] for k in names], color=_palette(plt)[0])
            for b_, k in zip(bars, names):
                b_.set_gid(f"importance|{k}")
            ax.set_yticks(np.arange(len(names)), [short.get(k, k) for k in names])
            ax.set_ylim(len(names) - 0.5, -0.5)
            ax.set_xlabel("importance (Optuna, fANOVA; sums to 1)")
            ax.set_title(f"{tf.name}: parameter importances")
            ax.grid(axis="y", visible=False)
            out["tune_importance"] = fig
        ranges = {a.get("name"): a for a in (tf.info.get("axes") or []) if isinstance(a, dict)}
        if best_i is not None:
            params = [a for a in tf.axes if a in ranges and "low" in ranges[a] and "high" in ranges[a]]
            if params:
                fig, ax = plt.subplots(figsize=(7.0, 0.35 * len(params) + 1.1))
                pos, labels = [], []
                for a in params:
                    r, v = ranges[a], float(tab[a].iloc[best_i])
                    lo, hi = float(r["low"]), float(r["high"])
                    if r.get("scale") == "log" and lo > 0 and v > 0:
                        pos.append((math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo)) if hi > lo else 0.5)
                    else:
                        pos.append((v - lo) / (hi - lo) if hi > lo else 0.5)
                    labels.append(f"{short[a]} = {fmt(v)}")
                bars = ax.barh(np.arange(len(params)), pos, color=_palette(plt)[0])
                for b_, a in zip(bars, params):
                    b_.set_gid(f"best|{a}")
                ax.set_yticks(np.arange(len(params)), labels)
                ax.set_ylim(len(params) - 0.5, -0.5)
                ax.set_xlim(0, 1)
                ax.set_xlabel("place in the searched range (0: low, 1: high; log where the parameter is)")
                ax.set_title(f"{tf.name}: best feasible trial {int(tab['trial'].iloc[best_i])}")
                ax.grid(axis="y", visible=False)
                out["tune_best"] = fig
    return out


def param_importances(tf: TableFolder) -> dict:
    """Optuna's parameter importances of the study in ``optuna.db`` ({column: importance}, largest
    first), or {} when there is no database or too few finished trials."""
    db = tf.path / "optuna.db"
    if not db.exists():
        return {}
    try:
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        study = optuna.load_study(study_name=tf.name, storage=f"sqlite:///{db.resolve()}")
        imp = optuna.importance.get_param_importances(study)
    except Exception:                    # too few trials, one value only, an unreadable file: no figure
        return {}
    return {str(k): float(v) for k, v in imp.items()}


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


def _heatmaps(plt, sweep, axes, metrics, short):
    from matplotlib.colors import LogNorm, Normalize

    nx = len(pivot(sweep.table, axes, metrics[0])[0])
    ny = len(pivot(sweep.table, axes, metrics[0])[1])
    ncols = max(1, min(3, len(metrics), int(6.3 // max(nx * 0.42, 1.9))))
    w_panel = 7.0 / ncols
    fig, axs = _grid(plt, len(metrics), ncols=ncols, h_row=min(4.5, max(2.2, 0.3 * ny + 1.2)), extra=0.4)
    cell_pt = 72 * 0.62 * w_panel / nx                 # about the width of a cell, in points
    fs = min(7.0, cell_pt / (5 * 0.62))
    for ax, m in zip(axs, metrics):
        xs, ys, Z = pivot(sweep.table, axes, m)
        Z = Z * metric_scale(m)
        fin = Z[np.isfinite(Z)]
        norm = (LogNorm() if len(fin) and np.all(fin > 0) and fin.max() / fin.min() > 100 else Normalize())
        mesh = ax.pcolormesh(np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5,
                             np.ma.masked_invalid(Z), norm=norm, shading="flat")
        mesh.set_gid(f"heatmap|{m}")
        if fs >= 4.5:
            for (r, c), v in np.ndenumerate(Z):
                if np.isfinite(v):
                    rgb = mesh.cmap(mesh.norm(v))[:3]
                    dark = 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2] < 0.55
                    ax.text(c, r, fmt(float(v)), ha="center", va="center", fontsize=fs, color="w" if dark else "k")
                else:
                    ax.text(c, r, "failed", ha="center", va="center", fontsize=fs * 0.9, color="red")
        ax.set_xticks(range(len(xs)), [fmt(v) for v in xs], rotation=45 if nx > 5 else 0,
                      ha="right" if nx > 5 else "center")
        ax.set_yticks(range(len(ys)), [fmt(v) for v in ys])
        ax.set_xlabel(short[axes[0]])
        ax.set_ylabel(short[axes[1]])
        ax.set_title(_metric_label(m))
        ax.grid(False)
        fig.colorbar(mesh, ax=ax, shrink=0.85)
    fig.suptitle(f"{sweep.name}: {short[axes[0]]} x {short[axes[1]]}", fontsize=8)
    return fig


#: ratios at or below this are drawn at it, hatched: the round-off of an exact model
RATIO_FLOOR = 1e-6


def study_baseline(study: TableFolder, controllers: list[str]) -> str:
    """The controller the ratios are taken to: study.json's ``baseline``, else ``pd``, else the first."""
    b = study.info.get("baseline")
    if b in controllers:
        return b
    return "pd" if "pd" in controllers else controllers[0]


def study_ratios(study: TableFolder, metric: str):
    """(scenarios, controllers, baseline, R[controller][scenario]): each value over the baseline's
    under the same scenario (NaN where either is missing, not finite, or the baseline's is 0)."""
    tab = study.table
    scen = list(dict.fromkeys(tab["scenario"].astype(str)))
    ctrl = list(dict.fromkeys(tab["controller"].astype(str)))
    base = study_baseline(study, ctrl)

    first = {}                                 # (controller, scenario) -> the metric of its first row
    for c, s, v in zip(tab["controller"].astype(str), tab["scenario"].astype(str), tab[metric]):
        first.setdefault((c, s), v)

    def value(c, s):
        return finite(first[(c, s)]) if (c, s) in first else math.nan

    R = {}
    for c in ctrl:
        R[c] = {}
        for s in scen:
            v, b = value(c, s), value(base, s)
            R[c][s] = v / b if (np.isfinite(v) and np.isfinite(b) and b != 0) else math.nan
    return scen, ctrl, base, R


def study_not_ok(study: TableFolder) -> set:
    """The (controller, scenario) pairs whose run did not end ok (diverged, failed): their metrics, if
    any, are of the samples up to the stop."""
    tab = study.table
    if "status" not in tab.columns:
        return set()
    bad = tab[tab["status"].astype(str) != "ok"]
    return set(zip(bad["controller"].astype(str), bad["scenario"].astype(str)))


@_quiet
def study_figures(study: TableFolder, metrics=None) -> dict:
    """``study_bars``: per metric (those of ``study.md``), each controller's value relative to the
    baseline's under the same scenario, on a log axis with the baseline at 1; ratios at or below
    :data:`RATIO_FLOOR` (round-off) are drawn there, hatched; a run that did not end ok is drawn
    cross-hatched (its metrics are those of the samples up to the stop)."""
    have = study.metrics
    if metrics:
        bad = [m for m in metrics if m not in have]
        if bad:
            from .folders import ReviewError

            raise ReviewError(f"--metrics {','.join(bad)}: not a metric of {study.path} (it has: {', '.join(have)})")
    else:
        metrics = [m for m in STUDY_DEFAULT if m in have] or have[:4]
    with paper_style() as plt:
        scen, ctrl, base, _ = study_ratios(study, metrics[0])
        others = [c for c in ctrl if c != base] or ctrl
        colors = dict(zip(ctrl, colors_for(plt, ctrl)))
        ncols = 1 if len(metrics) == 1 else 2
        nrows = math.ceil(len(metrics) / ncols)
        h_row = max(1.9, 0.07 * len(scen) * max(1, len(others)) + 0.9)
        fig, axs = plt.subplots(nrows, ncols, figsize=(7.0, h_row * nrows + 0.6), sharey=True, squeeze=False)
        for ax in axs.flat[len(metrics):]:
            ax.remove()
        height = 0.8 / max(1, len(others))
        clipped_any = False
        not_ok = study_not_ok(study)
        not_ok_drawn = False
        y = np.arange(len(scen))
        for ax, m in zip(axs.flat, metrics):
            _, _, _, R = study_ratios(study, m)
            allv = []
            for j, c in enumerate(others):
                h = np.array([R[c][s] for s in scen])
                clipped = np.isfinite(h) & (h <= RATIO_FLOOR)
                hd = np.where(clipped, RATIO_FLOOR, h)
                allv += list(hd[np.isfinite(hd)])
                bars = ax.barh(y + (j - (len(others) - 1) / 2) * height, np.nan_to_num(hd, nan=0.0), height * 0.92,
                               color=colors[c])
                for b_, cl, s_ in zip(bars, clipped, scen):
                    b_.set_gid(f"{m}|{c}")
                    if cl:
                        b_.set_hatch("////")
                        b_.set_edgecolor("w")
                        clipped_any = True
                    elif (c, s_) in not_ok and b_.get_width() > 0:
                        b_.set_hatch("xxxx")
                        b_.set_edgecolor("k")
                        not_ok_drawn = True
            ln = ax.axvline(1.0, color=colors[base], linestyle="--", linewidth=1.0)
            ln.set_gid(f"baseline|{m}|{base}")
            ax.set_xscale("log")
            fin = [v for v in allv if v > 0] + [1.0]
            ax.set_xlim(10 ** math.floor(math.log10(min(fin)) - 0.3), 10 ** math.ceil(math.log10(max(fin)) + 0.3))
            ax.set_yticks(y, scen)
            ax.set_ylim(len(scen) - 0.5, -0.5)            # the first scenario on top
            ax.set_xlabel(f"ratio to {base}")
            ax.set_title(_metric_label(m))
            ax.grid(axis="y", visible=False)
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch

        handles = [Patch(facecolor=colors[c], label=c) for c in others if c != base]
        handles.append(Line2D([], [], color=colors[base], linestyle="--", label=f"{base} (baseline) = 1"))
        if clipped_any:
            handles.append(Patch(facecolor="0.6", hatch="////", edgecolor="w", label=f"\u2264 {RATIO_FLOOR:g} (round-off)"))
        if not_ok_drawn:
            handles.append(Patch(facecolor="0.6", hatch="xxxx", edgecolor="k", label="did not end ok (up to its stop)"))
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 4))
        fig.suptitle(f"{study.name}: each controller relative to {base}, per scenario", fontsize=8)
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


def figures_for(paths: list[str | Path], metrics=None, run: str | None = None) -> dict:
    """The figures of what the paths are: one run or several (overlaid), one sweep, one study
    (``metrics``: the metrics of a sweep's or a study's figures, default theirs); ``run``: the
    run's figures of that run of one sweep's dataset."""
    from .folders import DatasetRun, ReviewError, kind_of

    kinds = [kind_of(Path(p)) for p in paths]
    if not paths:
        raise ReviewError("nothing to plot: give a run, sweep or study folder")
    if run is not None:
        if len(paths) != 1 or kinds[0] != "sweep":
            raise ReviewError(f"--run {run}: give one sweep folder")
        return run_figures([DatasetRun(paths[0], run)])
    if all(k == "run" for k in kinds):
        return run_figures([RunFolder(p) for p in paths])
    if len(paths) == 1 and kinds[0] == "sweep":
        tf = TableFolder.read(paths[0])
        return {**sweep_figures(tf, metrics), **(tuning_figures(tf) if is_tuning(tf) else {})}
    if len(paths) == 1 and kinds[0] == "study":
        return study_figures(TableFolder.read(paths[0]), metrics)
    raise ReviewError(f"{', '.join(str(p) for p in paths)}: give run folders (one or several), "
                      f"or one sweep or one study folder")
