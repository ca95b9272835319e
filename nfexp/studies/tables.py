"""Readable tables of a study's results: the terminal (rich) and Markdown, from the same cells."""
from __future__ import annotations

import math


def fmt(v, digits: int = 4) -> str:
    """A cell: numbers to ``digits`` significant digits, missing values as '-'."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, (int,)) and not isinstance(v, bool):
        return str(v)
    try:
        x = float(v)
    except (TypeError, ValueError):
        s = str(v)
        return "-" if s in ("", "<NA>", "nan", "None") else s
    if not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def rich_table(title: str, header: list[str], rows: list[list[str]], right: set | None = None):
    """A rich table; every text escaped (``[mrad]`` is a unit, not rich markup)."""
    from rich.table import Table
    from rich.text import Text

    # every string as Text: names, labels and messages come from outside and are never read as markup
    right = right if right is not None else set(range(1, len(header)))
    t = Table(title=Text(str(title)), show_header=True, header_style="bold")
    for i, h in enumerate(header):
        t.add_column(Text(str(h)), justify="right" if i in right else "left")
    for r in rows:
        t.add_row(*(Text(str(c)) for c in r))
    return t


def broken_limit(row, info: dict) -> str:
    """Why a tuning trial is infeasible: the run's status (with ``require_ok``), or the first
    ``limits`` entry its metric exceeds; '' for a feasible trial."""
    if row.get("feasible") in (True, 1):
        return ""
    st = str(row.get("status", ""))
    if info.get("require_ok", True) and st not in ("ok", ""):
        return f"status {st}"
    for m, bound in (info.get("limits") or {}).items():
        v = row.get(m)
        try:
            if v is None or not math.isfinite(float(v)):
                return f"{m} missing"
            if float(v) > float(bound):
                return f"{m} > {fmt(bound)}"
        except (TypeError, ValueError):
            continue
    return "objective missing" if row.get("objective") is None else "infeasible"


def best_table(table, metric: str, axes: list[str], top: int, metrics=None, info: dict | None = None):
    """(header, rows, right-aligned columns) of the best ``top`` rows: the rank metric first (sorted,
    missing values last), then the swept parameters by short name, the other metrics that matter
    (``metrics``, default force error, tip error, effort), status and run id; every metric in its
    display unit, named in the header.  A tuning table (``trial``, ``feasible``) starts with the
    trial, its objective, whether it is feasible and which limit an infeasible one broke, feasible
    trials first."""
    from ..runs.display import SWEEP_DEFAULT, metric_label, metric_scale, short_names

    info = info or {}
    tuning = "feasible" in table.columns and "trial" in table.columns
    axes = [a for a in axes if a in table.columns and a != "trial"]
    objective = info.get("objective") if isinstance(info.get("objective"), dict) else {}
    same = next(iter(objective)) if len(objective) == 1 and list(objective.values())[0] == 1 else None
    extra = [m for m in (metrics or SWEEP_DEFAULT) if m in table.columns and m != metric
             and not (metric == "objective" and m == same and not metrics)]      # the objective is that metric
    if metric not in table.columns or not len(table):
        return [], [], set()
    t = table.copy()
    if tuning:
        t["_feasible"] = t["feasible"].fillna(False).astype(bool)
        t = t.sort_values(["_feasible", metric], ascending=[False, True], na_position="last", kind="stable")
    else:
        t = t.sort_values(metric, na_position="last", kind="stable")
    t = t.head(top)
    short = short_names(axes)
    cols = (["trial"] if tuning else []) + [metric] + (["feasible", "broke"] if tuning else []) + axes + extra
    cols += [c for c in ("status", "run_id") if c in t.columns]
    header = [{"trial": "trial", "feasible": "feasible", "broke": "broke", "status": "status",
               "run_id": "run id"}.get(c) or short.get(c) or metric_label(c) for c in cols]
    rows = []
    for _, r in t.iterrows():
        rec = r.to_dict()
        line = []
        for c in cols:
            if c == "feasible":
                line.append("yes" if rec.get("_feasible") else "no")
            elif c == "broke":
                line.append(broken_limit(rec, info))
            elif c in axes or c in ("trial", "status", "run_id"):
                v = rec.get(c)
                line.append(fmt(v.item() if hasattr(v, "item") else v))
            else:
                v = rec.get(c)
                try:
                    line.append(fmt(float(v) * metric_scale(c)))
                except (TypeError, ValueError):
                    line.append(fmt(v))
        rows.append(line)
    right = {i for i, c in enumerate(cols) if c not in ("status", "run_id", "feasible", "broke")}
    return header, rows, right


def markdown_table(header: list[str], rows: list[list[str]], right: set | None = None) -> str:
    right = right if right is not None else set(range(1, len(header)))
    esc = [[c.replace("|", "\\|") for c in r] for r in [header] + rows]
    lines = ["| " + " | ".join(esc[0]) + " |",
             "|" + "|".join("---:" if i in right else "---" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in esc[1:]]
    return "\n".join(lines) + "\n"


def frame_cells(df, columns: list[str]) -> list[list[str]]:
    out = []
    for _, row in df.iterrows():
        out.append([fmt(row[c].item() if hasattr(row[c], "item") else row[c]) for c in columns])
    return out
