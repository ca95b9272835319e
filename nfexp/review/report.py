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
from .figures import run_figures, study_figures, sweep_figures
from .folders import METRIC_UNITS, ReviewError, RunFolder, TableFolder, kind_of

REPORT = "report.html"

_CSS = """
body { font-family: DejaVu Sans, Helvetica, Arial, sans-serif; margin: 24px auto; max-width: 1100px;
       color: #222; background: #fff; font-size: 14px; }
h1 { font-size: 22px; margin-bottom: 4px; } h2 { font-size: 17px; margin-top: 28px; border-bottom: 1px solid #ddd; }
.meta { color: #666; font-size: 12px; }
table { border-collapse: collapse; font-size: 12px; margin: 8px 0; }
th, td { border: 1px solid #ddd; padding: 3px 8px; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
.status-ok { color: #1a7f37; font-weight: bold; } .status-bad { color: #c62828; font-weight: bold; }
figure { margin: 16px 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 12px; color: #555; }
pre { background: #f7f7f7; padding: 8px; font-size: 11px; overflow-x: auto; max-height: 480px; }
.scroll { overflow-x: auto; max-height: 520px; }
"""

_CHECK = """<script>
addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var shown = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.setAttribute("data-figures-shown", String(shown.length));
  if (shown.length !== imgs.length) { console.error("report: " + (imgs.length - shown.length) + " figure(s) not shown"); }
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
    "study_bars": "Metrics per scenario (groups) and controller (bars).",
}


def _png(fig) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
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


def _metrics_table(m: dict) -> str:
    rows = "".join(f'<tr><td class="l">{html.escape(k)}</td><td>{_fmt(v)}</td>'
                   f'<td class="l">{html.escape(METRIC_UNITS.get(k, ""))}</td></tr>' for k, v in m.items())
    return f'<table><tr><th class="l">metric</th><th>value</th><th class="l">unit</th></tr>{rows}</table>'


def _table(df) -> str:
    cols = list(df.columns)
    head = "".join(f'<th class="l">{html.escape(str(c))}</th>' for c in cols)
    body = []
    for _, row in df.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            if c == "status":
                cells.append(f'<td class="l">{_status(v)}</td>')
            else:
                cells.append(f'<td class="{"l" if isinstance(v, str) else ""}">{_fmt(v)}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f'<div class="scroll"><table><tr>{head}</tr>{"".join(body)}</table></div>'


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
    cfg = (run.path / "config.resolved.yaml").read_text()
    body = (f"<h2>Run</h2><table>{info}</table>"
            f"<h2>Metrics</h2>{_metrics_table(run.metrics) if run.metrics else '<p>no metrics.json</p>'}"
            f"<h2>Figures</h2>{_figures(run_figures([run]))}"
            f"<h2>Configuration (config.resolved.yaml)</h2><pre>{html.escape(cfg)}</pre>")
    return _page(f"nfexp run: {run.name}", body)


def table_report(tf: TableFolder) -> str:
    figs = sweep_figures(tf) if tf.kind == "sweep" else study_figures(tf)
    tab = tf.table
    n_ok = int((tab["status"].astype(str) == "ok").sum()) if "status" in tab.columns else len(tab)
    lead = (f"<p>{len(tab)} runs, {n_ok} ok"
            + (f"; swept: {', '.join(html.escape(a) for a in tf.axes)}" if tf.kind == "sweep" else "")
            + "</p>")
    what = "summary.parquet" if tf.kind == "sweep" else "study.parquet"
    desc = json.dumps(tf.info, indent=2, default=str) if tf.info else "(none)"
    body = (f"<h2>{'Sweep' if tf.kind == 'sweep' else 'Study'}</h2>{lead}"
            f"<h2>Metrics ({what})</h2>{_table(tab)}"
            f"<h2>Figures</h2>{_figures(figs)}"
            f"<h2>Description ({'sweep' if tf.kind == 'sweep' else 'study'}.json)</h2><pre>{html.escape(desc)}</pre>")
    return _page(f"nfexp {tf.kind}: {tf.name}", body)


def write_report(path: str | Path, out: str | Path | None = None) -> Path:
    """Write the report of a run, sweep or study folder to ``out`` (default ``<folder>/report.html``).

    ``out`` must be absent or a regular file (a device or a folder is never replaced: ReviewError);
    the page appears complete or not at all (no ``.partial`` file is left behind on a failure).
    """
    p = Path(path)
    dest = Path(out) if out is not None else p / REPORT
    why = output_problem(out if out is not None else dest)
    if why:
        raise ReviewError(f"-o {out}: {why}" if out is not None else f"{dest}: {why}")
    kind = kind_of(p)
    if kind == "run":
        text = run_report(RunFolder(p))
    elif kind in ("sweep", "study"):
        text = table_report(TableFolder.read(p))
    else:
        raise ReviewError(f"{p}: a report needs a run, sweep or study folder")
    write_text(dest, text)
    return dest
