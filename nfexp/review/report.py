"""A self-contained HTML report of a run, sweep or study folder: one file, figures embedded.

The page holds the metrics table, the run record (status and message) or the sweep/study table,
the resolved configuration (runs) or the sweep/study description, and every figure of
:mod:`nfexp.review.figures` as an embedded PNG (``data:`` URI): it opens in a browser from the
file system, with no server and nothing fetched.  A few lines of script mark in the page how
many figures the browser decoded (``data-figures-shown`` on ``<body>``) and log an error to the
console for a figure it could not show, so a headless browser can check the page.
"""
from __future__ import annotations

import base64
import html
import io
import json
import math
from datetime import datetime, timezone
from pathlib import Path

from ..runs.files import output_problem, write_text
from ..version import __version__
from ..runs.display import BY_KEY, STUDY_DEFAULT, SWEEP_DEFAULT, metric_label, metric_scale, metric_unit
from ..metricdefs import DEFAULT_RANK
from .figures import figures_for, is_tuning, run_figures
from .folders import ReviewError, RunFolder, TableFolder, kind_of

REPORT = "report.html"

_CSS = """
body { font-family: DejaVu Sans, Helvetica, Arial, sans-serif; margin: 24px auto; max-width: 1100px;
       color: #222; background: #fff; font-size: 14px; }
h1 { font-size: 22px; margin-bottom: 4px; } h2 { font-size: 17px; margin-top: 28px; border-bottom: 1px solid #ddd; }
.meta { color: #666; font-size: 12px; }
table { border-collapse: collapse; font-size: 12px; margin: 8px 0; white-space: nowrap; }
th, td { border: 1px solid #ddd; padding: 3px 8px; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
.status-ok { color: #1a7f37; font-weight: bold; } .status-bad { color: #c62828; font-weight: bold; }
figure { margin: 16px 0; } figure img { width: 100%; height: auto; box-sizing: border-box; border: 1px solid #eee; }
figcaption { font-size: 12px; color: #555; }
pre { background: #f7f7f7; padding: 8px; font-size: 11px; overflow-x: auto; max-height: 480px; }
.scroll { overflow-x: auto; max-width: 100%; }
h3 { font-size: 14px; margin: 14px 0 4px; }
"""

_CHECK = """<script>
addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var shown = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.setAttribute("data-figures-shown", String(shown.length));
  if (shown.length !== imgs.length) { console.error("report: " + (imgs.length - shown.length) + " figure(s) not shown"); }
  var root = document.documentElement;
  document.body.setAttribute("data-page-overflow", String(root.scrollWidth > root.clientWidth ? 1 : 0));
  var clipped = Array.prototype.filter.call(document.querySelectorAll("table"), function (t) {
    var box = t.closest(".scroll") || t.parentElement;
    return !t.closest(".scroll") && t.scrollWidth > box.clientWidth + 1;
  });
  document.body.setAttribute("data-tables-clipped", String(clipped.length));
});
</script>"""

CAPTIONS = {
    "fig4_reference": "Fig. 4: a) desired velocity of the tip, b) its path, c) the desired force.",
    "fig5_control": "Fig. 5: a) total control, b) compensatory control, c) PD control, d) force control.",
    "fig6_adaptation": "Fig. 6: a) motion error, b) weights of the rule conclusions, c) widths, d) centres of the "
                       "Gaussian functions, e) desired and realised contact force, f) force error.",
    "arm_path": "The arm on the constraint: poses at evenly spaced times (fainter earlier), the tip's path and "
                "the desired path.",
    "heatmap": "Each metric over the 2-D grid of swept parameters.",
    "study_bars": "Each controller's metric relative to the baseline's under the same scenario (the ratios of "
                  "study.md), on a log axis; the baseline at 1.",
    "tune_history": "The objective of every trial (feasible or not) and the best feasible so far.",
    "tune_importance": "Optuna's parameter importances (fANOVA).",
    "tune_best": "The best feasible trial: each parameter's value and its place in the searched range.",
}


def _png(fig) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=160)          # at least the page's width: shown at full width
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _fmt(v) -> str:
    if isinstance(v, bool) or v is None:
        return "-" if v is None else str(v)
    if isinstance(v, (int,)):
        return str(v)
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else f"{v:.4g}"
    return html.escape(str(v))


def _status(s: str) -> str:
    cls = "status-ok" if s == "ok" else "status-bad"
    return f'<span class="{cls}">{html.escape(str(s))}</span>'


def _shown(k: str, v):
    """A metric's value in its display unit (mrad, %, N m: as the CLI and the figures show it)."""
    if isinstance(v, (int, float)) and not isinstance(v, bool) and k in BY_KEY:
        return v * metric_scale(k)
    return v


def _metrics_table(m: dict) -> str:
    rows = "".join(f'<tr><td class="l">{html.escape(k)}</td><td>{_fmt(_shown(k, v))}</td>'
                   f'<td class="l">{html.escape(metric_unit(k))}</td></tr>'
                   for k, v in m.items())
    return f'<table><tr><th class="l">metric</th><th>value</th><th class="l">unit</th></tr>{rows}</table>'


def _cells_table(header: list[str], rows: list[list[str]], right: set) -> str:
    head = "".join(f'<th class="{"" if i in right else "l"}">{html.escape(h)}</th>' for i, h in enumerate(header))
    body = []
    for r in rows:
        cells = []
        for i, (h, v) in enumerate(zip(header, r)):
            if h == "status":
                cells.append(f'<td class="l">{_status(v)}</td>')
            else:
                cells.append(f'<td class="{"" if i in right else "l"}">{html.escape(v)}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f'<div class="scroll"><table><tr>{head}</tr>{"".join(body)}</table></div>'


def runs_table(tf: TableFolder) -> str:
    """Every run of a sweep, tuning or study folder, as the terminal shows the best: the rank metric
    first and sorted (a tuning's feasible trials first), short names, every metric in its display
    unit named in the header; a study by scenario and controller."""
    from ..studies.tables import best_table, fmt

    tab = tf.table
    if tf.kind == "sweep":
        rank = "objective" if is_tuning(tf) else str(tf.info.get("rank") or DEFAULT_RANK)
        rank = rank if rank in tab.columns else (tf.metrics[0] if tf.metrics else None)
        if rank is None:
            return "<p>no metric in the table</p>"
        header, rows, right = best_table(tab, rank, tf.axes, len(tab), [m for m in tf.metrics if m != rank], tf.info)
        return _cells_table(header, rows, right)
    metrics = [m for m in STUDY_DEFAULT if m in tf.metrics] + [m for m in tf.metrics if m not in STUDY_DEFAULT]
    cols = ["scenario", "controller"] + metrics + [c for c in ("status", "message") if c in tab.columns]
    header = [metric_label(c) if c in metrics else c for c in cols]
    rows = [[fmt(_shown(c, r[c].item() if hasattr(r[c], "item") else r[c])) for c in cols] for _, r in tab.iterrows()]
    return _cells_table(header, rows, {i for i, c in enumerate(cols) if c in metrics})


def ratio_tables(tf: TableFolder) -> str:
    """The ratio tables of study.md: per metric, scenarios x controllers, each value and its ratio to the baseline."""
    from ..studies.disturb import pivots
    from .figures import study_baseline

    tab = tf.table
    scen = list(dict.fromkeys(tab["scenario"].astype(str)))
    ctrl = list(dict.fromkeys(tab["controller"].astype(str)))
    base = study_baseline(tf, ctrl)
    rows = [{k: (v.item() if hasattr(v, "item") else v) for k, v in r.items()} for r in tab.to_dict("records")]
    for r in rows:
        r["scenario"], r["controller"] = str(r["scenario"]), str(r["controller"])
        r.setdefault("status", "ok")
    parts = []
    for title, header, body in pivots(rows, scen, ctrl, base):
        parts.append(f"<h3>{html.escape(title)} (in parentheses: the ratio to {html.escape(base)})</h3>"
                     + _cells_table(header, body, set(range(1, len(header)))))
    return "".join(parts)


def best_trial(tf: TableFolder) -> str:
    """A tuning study's best feasible trial (its values and objective) and best.yaml."""
    tab = tf.table
    feas = tab[tab["feasible"].fillna(False).astype(bool)] if "feasible" in tab.columns else tab.head(0)
    if not len(feas) or "objective" not in tab.columns:
        return "<p>no feasible trial</p>"
    b = feas.sort_values("objective", kind="stable").iloc[0]
    facts = [("trial", b.get("trial")), ("objective", b.get("objective"))] + [(a, b.get(a)) for a in tf.axes] + [
        (metric_label(m), _shown(m, b.get(m))) for m in SWEEP_DEFAULT
        if m in tab.columns] + [("run", b.get("run_id"))]
    info = "".join(f'<tr><td class="l">{html.escape(str(k))}</td><td>{_fmt(v.item() if hasattr(v, "item") else v)}'
                   f'</td></tr>' for k, v in facts if v is not None)
    y = tf.path / "best.yaml"
    yml = f"<h3>best.yaml (run it with <code>nfexp run best.yaml</code>)</h3><pre>{html.escape(y.read_text())}</pre>" \
        if y.exists() else ""
    return f'<table id="best-trial">{info}</table>{yml}'


def _figures(figs: dict) -> str:
    parts = []
    for name, fig in figs.items():
        cap = CAPTIONS.get(name, name.replace("_", " "))
        parts.append(f'<figure id="{html.escape(name)}"><img alt="{html.escape(name)}" '
                     f'src="data:image/png;base64,{_png(fig)}"><figcaption>{html.escape(cap)}</figcaption></figure>')
    return "\n".join(parts)


def _page(title: str, body: str) -> str:
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head>\n<body>\n"
            f"<h1>{html.escape(title)}</h1>\n"
            f'<p class="meta">made by nfexp {html.escape(__version__)} on {stamp} from the folder\'s files</p>\n'
            f"{body}\n{_CHECK}\n</body></html>\n")


def run_report(run: RunFolder) -> str:
    rec = run.record
    facts = [("run", run.run_id), ("folder", str(run.path)), ("status", rec.get("status", "unknown")),
             ("message", rec.get("message")), ("started (UTC)", rec.get("started_utc")),
             ("git commit", rec.get("git_commit")), ("nfexp", rec.get("nfexp_version")),
             ("wall time [s]", rec.get("wall_s")), ("command", rec.get("command"))]
    info = "".join(f'<tr><td class="l">{html.escape(k)}</td><td class="l">'
                   f'{_status(v) if k == "status" else _fmt(v)}</td></tr>' for k, v in facts if v is not None)
    cfg = run.config_text
    body = (f"<h2>Run</h2><table>{info}</table>"
            f"<h2>Metrics</h2>{_metrics_table(run.metrics) if run.metrics else '<p>no metrics.json</p>'}"
            f"<h2>Figures</h2>{_figures(run_figures([run]))}"
            f"<h2>Configuration (config.resolved.yaml)</h2><pre>{html.escape(cfg)}</pre>")
    return _page(f"nfexp run: {run.name}", body)


def table_report(tf: TableFolder) -> str:
    tuning = is_tuning(tf)
    figs = figures_for([tf.path])
    tab = tf.table
    n_ok = int((tab["status"].astype(str) == "ok").sum()) if "status" in tab.columns else len(tab)
    kind = "tune" if tuning else tf.kind
    noun = {"tune": "trials", "sweep": "runs", "study": "runs"}[kind]
    lead = (f"<p>{len(tab)} {noun}, {n_ok} ok"
            + (f"; swept: {', '.join(html.escape(a) for a in tf.axes)}" if tf.kind == "sweep" else "")
            + "</p>")
    what = "summary.parquet" if tf.kind == "sweep" else "study.parquet"
    desc = json.dumps(tf.info, indent=2, default=str) if tf.info else "(none)"
    extra = ""
    if tuning:
        extra = f"<h2>Best trial</h2>{best_trial(tf)}"
    elif tf.kind == "study":
        extra = f"<h2>Ratios to the baseline (study.md)</h2>{ratio_tables(tf)}"
    title = {"tune": "Tuning study", "sweep": "Sweep", "study": "Study"}[kind]
    body = (f"<h2>{title}</h2>{lead}{extra}"
            f"<h2>{'Trials' if tuning else 'Runs'} ({what})</h2>{runs_table(tf)}"
            f"<h2>Figures</h2>{_figures(figs)}"
            f"<h2>Description ({'sweep' if tf.kind == 'sweep' else 'study'}.json)</h2><pre>{html.escape(desc)}</pre>")
    return _page(f"nfexp {kind}: {tf.name}", body)


def write_report(path: str | Path, out: str | Path | None = None, run: str | None = None) -> Path:
    """Write the report of a run, sweep or study folder to ``out`` (default ``<folder>/report.html``);
    ``run``: the report of that run of a sweep's dataset (default ``<folder>/report-<run id>.html``).

    ``out`` must be absent or a regular file (a device or a folder is never replaced: ReviewError);
    the page appears complete or not at all (no ``.partial`` file is left behind on a failure).
    """
    p = Path(path)
    one = None
    if run is not None:
        from .folders import DatasetRun

        if kind_of(p) != "sweep":
            raise ReviewError(f"--run {run}: {p} is not a sweep folder")
        one = DatasetRun(p, run)
    dest = Path(out) if out is not None else (p / f"report-{one.run_id}.html" if one is not None else p / REPORT)
    why = output_problem(out if out is not None else dest)
    if why:
        raise ReviewError(f"-o {out}: {why}" if out is not None else f"{dest}: {why}")
    kind = kind_of(p)
    if one is not None:
        text = run_report(one)
    elif kind == "run":
        text = run_report(RunFolder(p))
    elif kind in ("sweep", "study"):
        text = table_report(TableFolder.read(p))
    else:
        raise ReviewError(f"{p}: a report needs a run, sweep or study folder")
    write_text(dest, text)
    return dest
