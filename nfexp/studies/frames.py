"""A study's table as a typed DataFrame: the columns every row has, and one Parquet type per column."""
from __future__ import annotations

import math

from ..metricdefs import KERNEL_WALL, TABLE_ORDER
from .plan import RunSpec
from .store import StudyFolder


def typed_column(values: list):
    """A swept column's values as one Parquet type: bool, int64, float64 or string; anything else
    (lists, mappings, mixed types) as its JSON text."""
    import json

    import numpy as np
    import pandas as pd

    vals = list(values)
    if vals and all(isinstance(v, bool) for v in vals):
        return pd.array(vals, dtype="boolean")
    if vals and all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
        return np.array(vals, dtype=np.int64)
    if vals and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return np.array([float(v) for v in vals], dtype=np.float64)
    if all(isinstance(v, str) for v in vals):
        return pd.array(vals, dtype="string")
    return pd.array([json.dumps(v) for v in vals], dtype="string")


#: metric columns in their order (then any other metric a run wrote)
METRIC_ORDER = TABLE_ORDER


def base_row(spec: RunSpec, res: dict, store: StudyFolder) -> dict:
    """The columns every table has: run_id, seed, the metrics, status, message, times, run_dir."""
    m = dict(res.get("metrics") or {})
    m.pop("wall_s", None)
    row = {"run_id": spec.run_id, "seed": spec.seed}
    for k in METRIC_ORDER:
        row[k] = m.pop(k, None)
    for k, v in m.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            row[k] = v
    row.update(status=res.get("status"), message=res.get("message") or "", wall_s=res.get("wall_s"),
               **{KERNEL_WALL: res.get(KERNEL_WALL)},
               run_dir=store.rel(res["folder"]) if res.get("folder") else "")
    return row


def frame(rows: list[dict], label_columns: list[str]):
    """The table of rows: label columns typed (:func:`typed_column`), metrics as float64 (NaN where
    a run has none), integers as nullable Int64, text as strings."""
    import numpy as np
    import pandas as pd

    cols = list(label_columns)
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    data = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        if c in label_columns:
            data[c] = typed_column(vals) if rows else pd.array([], dtype="string")
        elif c in ("samples", "steps", "seed", "trial"):
            data[c] = pd.array([None if v is None else int(v) for v in vals], dtype="Int64")
        elif c in ("run_id", "status", "message", "run_dir", "scenario", "controller"):
            data[c] = pd.array(["" if v is None else str(v) for v in vals], dtype="string")
        elif c == "feasible":
            data[c] = pd.array(vals, dtype="boolean")
        else:
            data[c] = np.array([math.nan if v is None else float(v) for v in vals], dtype=np.float64)
    return pd.DataFrame(data, columns=cols)


__all__ = ["METRIC_ORDER", "base_row", "frame", "typed_column"]
