"""A study's results as one columnar dataset, written in batches (``keep: summary | decimated``).

::

    <folder>/summary/part-NNNNNN.parquet      one row per run of batch N (the run id, every swept
                                               value, every metric, status, message, times)
    <folder>/timeseries/part-NNNNNN.parquet   the signal table of every run of batch N, decimated
                                               to ``decimate_hz``; column ``run_id`` first, the
                                               runs one after the other (keep: decimated only)
    <folder>/configs/part-NNNNNN.parquet      ``run_id, config``: each run's resolved config (JSON),
                                               so that any run can be re-run in full

``pandas.read_parquet(folder / "summary")`` is the whole table; ``pandas.read_parquet(folder /
"timeseries", filters=[("run_id", "==", ID)])`` one run's signals (a batch's runs are one table,
one after the other: the parts of other batches are skipped by their run_id statistics).  The number of files grows with the batches, not with the runs.

**Commit.**  A batch is written as its timeseries part, its configs part, then its summary part,
each under a hidden temporary name, fsynced and renamed (one fsync per file, three per batch, not
five per run).  The summary part is the commit: a run is finished exactly when its row is in a
summary part.  A study killed mid-batch (``kill -9``) leaves at most a timeseries or configs part
without its summary part: :meth:`Dataset.recover` deletes those (and any temporary file) when the
study is resumed, so every run is in the dataset exactly once.  A run that failed for its
surroundings (a full disk, memory: :data:`nfexp.studies.store.ENVIRONMENTAL`) is not committed: it
is run again on resume, and its reason is in the study's description meanwhile.

Nothing here assumes a POSIX path: every read and write goes through an fsspec filesystem
(a local folder, ``memory://``, an object store).
"""
from __future__ import annotations

import json
import math
import re
import time
import uuid

import numpy as np

from ..metricdefs import KERNEL_WALL, TABLE_ORDER

KEEPS = ("summary", "decimated", "full")
PARTS = ("summary", "timeseries", "configs")
PART_RE = re.compile(r"^part-(\d{6})\.parquet$")
#: the columns of every summary part besides the swept values, in order
BASE_COLUMNS = (["run_id", "seed"] + list(TABLE_ORDER) + ["status", "message", "wall_s", KERNEL_WALL, "run_dir",
                                                          "batch"])
INT_COLUMNS = ("samples", "steps", "seed", "batch")
TEXT_COLUMNS = ("run_id", "status", "message", "run_dir")


def decimation(decimate_hz: float, dt: float, every: int) -> int:
    """Keep every k-th logged row: the rows are ``dt * every`` apart; k = round(rate / decimate_hz),
    at least 1 (a rate at or above the log's keeps every row)."""
    rate = 1.0 / (float(dt) * max(1, int(every)))
    return max(1, int(round(rate / float(decimate_hz))))


def value_kind(values: list) -> str:
    """bool | int | float | str | json: the one Parquet type of a swept column over the whole plan
    (so that every batch's part has the same schema)."""
    vals = list(values)
    if vals and all(isinstance(v, bool) for v in vals):
        return "bool"
    if vals and all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
        return "int"
    if vals and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return "float"
    if all(isinstance(v, str) for v in vals):
        return "str"
    return "json"


def _fs(root: str):
    """(fsspec filesystem, its path) of ``root`` (a local path or a URL such as memory://x)."""
    from fsspec.core import url_to_fs

    return url_to_fs(str(root))


class Dataset:
    """The batches of one study under ``root`` (a folder or an fsspec URL)."""

    def __init__(self, root, label_columns: list[str], kinds: dict[str, str], keep: str = "decimated",
                 batch_runs: int = 64, batch_seconds: float = 10.0):
        self.fs, self.root = _fs(root)
        self.label_columns = list(label_columns)
        self.kinds = dict(kinds)
        self.keep = keep
        self.batch_runs, self.batch_seconds = max(1, int(batch_runs)), float(batch_seconds)
        self._rows: list[dict] = []
        self._series: list[tuple[str, list[str], np.ndarray]] = []
        self._configs: list[tuple[str, str]] = []
        self._t_first = None
        self.next_batch = 1
        self.batches_written = 0
        self.write_s = 0.0

    # -- paths

    def part(self, what: str, k: int) -> str:
        return f"{self.root}/{what}/part-{k:06d}.parquet"

    def _parts(self, what: str) -> dict[int, str]:
        d = f"{self.root}/{what}"
        try:
            names = self.fs.ls(d, detail=False)
        except FileNotFoundError:
            return {}
        out = {}
        for p in names:
            m = PART_RE.match(p.rstrip("/").rsplit("/", 1)[-1])
            if m:
                out[int(m.group(1))] = p
        return out

    def _temporaries(self) -> list[str]:
        out = []
        for what in PARTS:
            try:
                names = self.fs.ls(f"{self.root}/{what}", detail=False)
            except FileNotFoundError:
                continue
            out += [p for p in names if p.rstrip("/").rsplit("/", 1)[-1].startswith(".")]
        return out

    # -- resume

    def recover(self) -> dict[str, dict]:
        """Delete what a killed study left half-done (parts of a batch without its summary part,
        temporary files); return the committed rows by run id."""
        for p in self._temporaries():
            self.fs.rm(p)
        committed = self._parts("summary")
        for what in ("timeseries", "configs"):
            for k, p in self._parts(what).items():
                if k not in committed:
                    self.fs.rm(p)
        rows: dict[str, dict] = {}
        for k in sorted(committed):
            for r in _read_part(self.fs, committed[k]).to_dict("records"):
                rows[str(r["run_id"])] = r
        known = set(committed) | set(self._parts("timeseries")) | set(self._parts("configs"))
        self.next_batch = max(known) + 1 if known else 1
        return rows

    # -- writing

    def add(self, row: dict, series: tuple[list[str], np.ndarray] | None, config: str | None) -> None:
        if self._t_first is None:
            self._t_first = time.monotonic()
        self._rows.append(row)
        if series is not None and self.keep == "decimated":
            self._series.append((row["run_id"], series[0], series[1]))
        if config is not None:
            self._configs.append((row["run_id"], config))

    @property
    def pending(self) -> int:
        return len(self._rows)

    def due(self) -> bool:
        return bool(self._rows) and (len(self._rows) >= self.batch_runs
                                     or time.monotonic() - (self._t_first or 0.0) >= self.batch_seconds)

    def commit(self) -> None:
        """Write the buffered runs as one batch (timeseries, configs, then the summary part)."""
        if not self._rows:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        t0 = time.perf_counter()
        k = self.next_batch
        for r in self._rows:
            r["batch"] = k
        if self._series:
            tab = series_table(self._series)
            self._put("timeseries", k, lambda f: pq.write_table(tab, f, use_dictionary=["run_id"],
                                                                write_statistics=["run_id", "t"]))
        if self._configs:
            ctab = pa.table({"run_id": pa.array([c[0] for c in self._configs], pa.string()),
                             "config": pa.array([c[1] for c in self._configs], pa.string())})
            self._put("configs", k, lambda f: pq.write_table(ctab, f, compression="zstd"))
        stab = self.table(self._rows)
        self._put("summary", k, lambda f: pq.write_table(stab, f))
        self._rows, self._series, self._configs, self._t_first = [], [], [], None
        self.next_batch = k + 1
        self.batches_written += 1
        self.write_s += time.perf_counter() - t0

    def _put(self, what: str, k: int, write) -> None:
        """Write a part under a hidden temporary name, fsync it, rename it into place."""
        d = f"{self.root}/{what}"
        self.fs.makedirs(d, exist_ok=True)
        final = self.part(what, k)
        tmp = f"{d}/.part-{k:06d}-{uuid.uuid4().hex[:8]}.parquet.partial"
        try:
            with self.fs.open(tmp, "wb") as f:
                write(f)
                f.flush()
                fileno = getattr(f, "fileno", None)
                if fileno is not None:
                    try:
                        import os

                        os.fsync(fileno())
                    except (OSError, ValueError, AttributeError):
                        pass
            self.fs.mv(tmp, final)
            _fsync_dir(self.fs, d)
        except BaseException:
            try:
                self.fs.rm(tmp)
            except (OSError, FileNotFoundError):
                pass
            raise

    def table(self, rows: list[dict]):
        """A batch's rows as an Arrow table of the study's one schema."""
        import pyarrow as pa

        arrays, names = [], []
        for c in self.label_columns:
            vals = [r.get(c) for r in rows]
            arrays.append(_typed(vals, self.kinds.get(c, "json")))
            names.append(c)
        for c in BASE_COLUMNS:
            vals = [r.get(c) for r in rows]
            if c in INT_COLUMNS:
                arrays.append(pa.array([None if v is None or (isinstance(v, float) and not math.isfinite(v))
                                        else int(v) for v in vals], pa.int64()))
            elif c in TEXT_COLUMNS:
                arrays.append(pa.array(["" if v is None else str(v) for v in vals], pa.string()))
            else:
                arrays.append(pa.array([math.nan if v is None else float(v) for v in vals], pa.float64()))
            names.append(c)
        return pa.Table.from_arrays(arrays, names=names)


def series_table(series: list[tuple[str, list[str], np.ndarray]]):
    """A batch's decimated series as one Arrow table: ``run_id``, then the signal columns, the
    runs one after the other (written as one table: a row group per run costs ~20x as much)."""
    import pyarrow as pa

    cols = list(dict.fromkeys(c for _, cs, _ in series for c in cs))     # (runs of other rule bases: NaN elsewhere)
    blocks = []
    for _, cs, a in series:
        if list(cs) != cols:
            b = np.full((a.shape[0], len(cols)), np.nan)
            b[:, [cols.index(c) for c in cs]] = a
            a = b
        blocks.append(a)
    arr = np.concatenate(blocks)
    counts = np.array([a.shape[0] for _, _, a in series])
    ids = pa.DictionaryArray.from_arrays(pa.array(np.repeat(np.arange(len(series), dtype=np.int32), counts)),
                                         pa.array([rid for rid, _, _ in series], pa.string()))
    arr_t = np.ascontiguousarray(arr.T)
    # (typed: pa.array infers the type of an untyped array value by value, 70x as slow)
    return pa.Table.from_arrays([ids.cast(pa.string())] + [pa.array(arr_t[j], type=pa.float64()) for j in range(arr_t.shape[0])],
                                names=["run_id"] + list(cols))


def _typed(vals: list, kind: str):
    import pyarrow as pa

    if kind == "bool":
        return pa.array(vals, pa.bool_())
    if kind == "int":
        return pa.array([int(v) for v in vals], pa.int64())
    if kind == "float":
        return pa.array([float(v) for v in vals], pa.float64())
    if kind == "str":
        return pa.array([str(v) for v in vals], pa.string())
    return pa.array([json.dumps(v) for v in vals], pa.string())


def _fsync_dir(fs, d: str) -> None:
    """fsync a local folder after a rename (other filesystems have no such thing)."""
    from ..runs.files import fsync_dir

    proto = fs.protocol if isinstance(fs.protocol, (tuple, list)) else (fs.protocol,)
    if "file" in proto:
        fsync_dir(d)


def _read_part(fs, path: str):
    import pyarrow.parquet as pq

    with fs.open(path, "rb") as f:
        return pq.read_table(f).to_pandas()


# ----------------------------------------------------------------------------- reading


def has_dataset(root) -> bool:
    fs, r = _fs(root)
    return fs.exists(f"{r}/summary")


def read_summary(root):
    """The summary of every committed batch, in run order (an empty frame if none)."""
    import pandas as pd

    fs, r = _fs(root)
    try:
        names = sorted(p for p in fs.ls(f"{r}/summary", detail=False) if PART_RE.match(p.rsplit("/", 1)[-1]))
    except FileNotFoundError:
        names = []
    if not names:
        return pd.DataFrame()
    return pd.concat([_read_part(fs, p) for p in names], ignore_index=True)


def _batch_of(root, run_id: str) -> int | None:
    t = read_summary(root)
    if not len(t) or "run_id" not in t.columns:
        return None
    hit = t[t["run_id"].astype(str) == str(run_id)]
    return int(hit["batch"].iloc[0]) if len(hit) else None


def _run_part(root, run_id: str, kind: str):
    """(filesystem, path) of the ``kind`` part (timeseries, configs) of the batch that holds run_id,
    or None when the run or that part is not in the dataset."""
    fs, r = _fs(root)
    k = _batch_of(root, run_id)
    if k is None:
        return None
    p = f"{r}/{kind}/part-{k:06d}.parquet"
    return (fs, p) if fs.exists(p) else None


def read_series(root, run_id: str):
    """One run's decimated signal table (pandas; without the run_id column), or None."""
    import pyarrow.parquet as pq

    part = _run_part(root, run_id, "timeseries")
    if part is None:
        return None
    fs, p = part
    with fs.open(p, "rb") as f:
        tab = pq.read_table(f, filters=[("run_id", "==", str(run_id))]).to_pandas()
    return tab.drop(columns=["run_id"]) if len(tab) else None


def read_config(root, run_id: str) -> str | None:
    """The stored resolved config (JSON) of a run, or None."""
    part = _run_part(root, run_id, "configs")
    if part is None:
        return None
    t = _read_part(*part)
    hit = t[t["run_id"].astype(str) == str(run_id)]
    return str(hit["config"].iloc[0]) if len(hit) else None
