"""Reading what nfexp wrote: run folders, sweep folders and study folders (never re-simulating).

A **run folder** (:mod:`nfexp.runs.folder`) holds ``config.resolved.yaml``, ``timeseries.parquet``
(columns :func:`nfexp.layout.signal_names`), ``rulebase.parquet`` (columns
:func:`nfexp.layout.rulebase_names`), ``metrics.json`` and ``run.json``.  The signals and the rule
base are all that the recording and the figures need; the metrics and the record are shown when
present.

A **sweep folder** holds ``sweep.json`` and ``summary.parquet`` (one row per run: one column per
swept parameter, every metric, ``status``, ``message``, the wall time and the run folder's path);
a **study folder** holds ``study.json`` and ``study.parquet`` (columns ``scenario``,
``controller``, the metrics, ``status`` and the run folder).  The run folders sit inside them.

Problems (a missing file, a table that is not nfexp's) raise :class:`ReviewError` with one line
per problem naming the file.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml

from ..layout import SIGNAL_TABLE, rulebase_names
from ..metricdefs import DRAWN_FIRST, KERNEL_WALL, METRICS, REALTIME_FACTOR
from .errors import ReviewError

RUN_FILES = ("config.resolved.yaml", "timeseries.parquet")
SWEEP_FILES = ("sweep.json", "summary.parquet")
STUDY_FILES = ("study.json", "study.parquet")

#: columns of a sweep summary / study table that are bookkeeping, not metrics or axes
BOOKKEEPING = {"status", "message", "wall_s", "run", "run_dir", "folder", "run_folder", "path", "run_id",
               "index", "scenario", "controller", "samples", "steps", "sim_s", REALTIME_FACTOR,
               KERNEL_WALL, "t_stop", "seed", "trial"}

#: metrics drawn for sweeps and studies, in this order, when present (the rest follow)
MAIN_METRICS = DRAWN_FIRST

#: metric -> SI unit of the stored value
METRIC_UNITS = {m.key: m.unit for m in METRICS}


def _read_json(path: Path) -> dict:
    if not path.exists():
        return {}
    try:
        obj = json.loads(path.read_text())
    except (OSError, ValueError) as ex:
        raise ReviewError(f"{path}: not readable JSON ({ex})")
    if not isinstance(obj, dict):
        raise ReviewError(f"{path}: expected a JSON object, got {type(obj).__name__}")
    return obj


def _read_parquet(path: Path):
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path).to_pandas()
    except FileNotFoundError:
        raise ReviewError(f"{path}: missing")
    except Exception as ex:  # pyarrow raises several types for a damaged or foreign file
        raise ReviewError(f"{path}: not a readable Parquet file ({type(ex).__name__}: {ex})")


def _signal_table(df, where):
    """``df`` if it has every column of the signal table (read from ``where``), else ReviewError."""
    missing = [n for n in SIGNAL_TABLE.names if n not in df.columns]
    if missing:
        raise ReviewError(f"{where}: not an nfexp signal table "
                          f"(missing columns {', '.join(missing[:6])}{' ...' if len(missing) > 6 else ''})")
    return df


def kind_of(path: Path) -> str:
    """``run``, ``sweep``, ``study`` or ``rrd`` (a recording file); raise :class:`ReviewError` otherwise."""
    p = Path(path)
    if p.is_file() and p.suffix == ".rrd":
        return "rrd"
    if not p.exists():
        raise ReviewError(f"{p}: no such file or folder")
    if not p.is_dir():
        raise ReviewError(f"{p}: not a run, sweep or study folder, nor an .rrd file")
    if (p / "timeseries.parquet").exists() or (p / "config.resolved.yaml").exists() \
            or (p / "timeseries.parquet.parts").is_dir():
        return "run"
    if (p / "summary.parquet").exists() or (p / "sweep.json").exists():
        return "sweep"
    if (p / "study.parquet").exists() or (p / "study.json").exists():
        return "study"
    raise ReviewError(f"{p}: not a run folder (no timeseries.parquet), sweep folder (no summary.parquet) "
                      f"or study folder (no study.parquet)")


def latest_run(places: list[Path]) -> Path:
    """The most recent run under the given places (default ``results``): a place is an experiment's
    results folder (its ``latest`` link) or a results folder holding several (each one's ``latest``);
    the newest by the record's start time (the folder's time when it has none)."""
    found = []
    for place in places or [Path("results")]:
        place = Path(place)
        links = [place / "latest"] if (place / "latest").exists() else sorted(place.glob("*/latest"))
        found += [q.resolve() for q in links if (q / "config.resolved.yaml").exists()]
    if not found:
        where = ", ".join(str(p) for p in places) or "results"
        raise ReviewError(f"--last: no run found in {where} (no latest link to a run folder; nfexp run makes one)")

    def started(q: Path):
        rec = _read_json(q / "run.json") if (q / "run.json").exists() else {}
        return (str(rec.get("started_utc") or ""), q.stat().st_mtime)

    return max(found, key=started)


# ----------------------------------------------------------------------------- runs


@dataclass
class RunFolder:
    """One run folder, read lazily: ``config`` (the resolved experiment as a dict), ``signals`` and
    ``rulebase`` (pandas), ``metrics`` and ``record`` (dicts; empty when the file is absent)."""

    path: Path
    label: str = ""

    def __post_init__(self):
        self.path = Path(self.path)
        missing = [f for f in RUN_FILES if not self.file(f).exists()]
        if missing:
            raise ReviewError([f"{self.path / f}: missing (not a complete run folder)" for f in missing])
        if not self.label:
            self.label = self.name

    def file(self, name: str) -> Path:
        """``name`` in the folder, or, when only its parts are there (a run killed before it joined
        them: ``<name>.parts``, complete Parquet parts), that folder."""
        f = self.path / name
        parts = self.path / (name + ".parts")
        return parts if not f.exists() and parts.is_dir() else f

    @property
    def stale(self) -> str | None:
        """What to tell about a run whose record says running but whose process is gone, or None."""
        from ..runs.folder import stale_reason

        why = stale_reason(self.record)
        if why is None:
            return None
        f = self.file("timeseries.parquet")
        return (f"{self.path}: {why}; " + (f"the rows written before are read from {f.name}" if f.exists()
                                            else "no rows were written"))

    @property
    def run_id(self) -> str:
        """The run's id: its folder name (``<UTC time>-<random>``)."""
        return self.path.name

    @cached_property
    def config(self) -> dict:
        f = self.path / "config.resolved.yaml"
        try:
            cfg = yaml.safe_load(f.read_text())
        except (OSError, yaml.YAMLError) as ex:
            raise ReviewError(f"{f}: not readable YAML ({ex})".replace("\n", " "))
        except RecursionError:
            raise ReviewError(f"{f}: not readable YAML (nested too deeply: not a file nfexp wrote)") from None
        if not isinstance(cfg, dict):
            raise ReviewError(f"{f}: expected a mapping, got {type(cfg).__name__}")
        return cfg

    @property
    def name(self) -> str:
        return str(self.config.get("name") or self.path.name)

    @property
    def config_text(self) -> str:
        """The resolved config as the run stored it (YAML)."""
        return (self.path / "config.resolved.yaml").read_text()

    @cached_property
    def metrics(self) -> dict:
        return _read_json(self.path / "metrics.json")

    @cached_property
    def record(self) -> dict:
        return _read_json(self.path / "run.json")

    @property
    def status(self) -> str:
        return str(self.record.get("status", "unknown"))

    @cached_property
    def signals(self):
        return _signal_table(_read_parquet(self.file("timeseries.parquet")), self.file("timeseries.parquet"))

    @cached_property
    def rulebase(self):
        """The rule-base table, or None when the run has none (no file, or no rules)."""
        f = self.file("rulebase.parquet")
        if not f.exists():
            return None
        df = _read_parquet(f)
        if f.is_dir() and df.shape[1] == 0:   # a killed run's parts folder before its first part
            return None
        sizes = self.rule_sizes_of(list(df.columns), f)
        return df if sizes else None

    @staticmethod
    def rule_sizes_of(columns: list[str], where="rulebase.parquet") -> list[int]:
        """Rules per subsystem, read from the ``W_k_j`` columns and checked against
        :func:`nfexp.layout.rulebase_names` (so the table is exactly the controller state's order)."""
        sizes: dict[int, int] = {}
        for c in columns:
            m = re.fullmatch(r"W_(\d+)_(\d+)", c)
            if m:
                k, j = int(m.group(1)), int(m.group(2))
                sizes[k] = max(sizes.get(k, 0), j)
        out = [sizes[k] for k in sorted(sizes)]
        if sorted(sizes) != list(range(1, len(out) + 1)) or list(columns) != rulebase_names(out):
            raise ReviewError(f"{where}: columns are not nfexp's rule-base layout (t, W_k_j, c_k_j_1, c_k_j_2, "
                              f"r_k_j_1, r_k_j_2)")
        return out

    @property
    def rule_sizes(self) -> list[int]:
        rb = self.rulebase
        return [] if rb is None else self.rule_sizes_of(list(rb.columns))

    @property
    def n_sub(self) -> int:
        """Number of neuro-fuzzy subsystems (from the ghat_k columns of the signal table)."""
        return sum(1 for c in self.signals.columns if re.fullmatch(r"ghat_\d+", c))

    # -- geometry and rule-base description from the resolved config

    def geometry(self) -> tuple[float, float, float]:
        """(l1, l2, R) [m]: the plant's link lengths and the constraint radius."""
        p, c = self.config.get("plant") or {}, self.config.get("constraint") or {}
        try:
            return float(p["l1"]), float(p["l2"]), float(c["radius"])
        except (KeyError, TypeError, ValueError):
            raise ReviewError(f"{self.path / 'config.resolved.yaml'}: plant.l1, plant.l2 or constraint.radius missing")

    def subsystems(self) -> list[dict]:
        """Per subsystem: ``target`` (g_k) and the two input signal names, from the resolved config
        (empty dicts when the config has none, e.g. a compensator other than neuro_fuzzy)."""
        comp = ((self.config.get("controller") or {}).get("compensator") or {})
        subs = comp.get("subsystems") or []
        out = []
        for k in range(max(self.n_sub, len(self.rule_sizes))):
            s = subs[k] if k < len(subs) and isinstance(subs[k], dict) else {}
            ins = s.get("inputs") or [{}, {}]
            out.append({"target": str(s.get("target", f"g{k + 1}")),
                        "inputs": [str((i or {}).get("signal", f"x{n + 1}")) for n, i in enumerate(ins[:2])]})
        return out

    def compensator(self) -> str:
        return str(((self.config.get("controller") or {}).get("compensator") or {}).get("type", ""))


class DatasetRun(RunFolder):
    """One run of a study's dataset (``keep: summary | decimated``: no run folder), read as a run
    folder is: ``signals`` are its decimated time series (``timeseries/``, the row group of its
    id), ``config`` its stored resolved config (``configs/``), ``metrics`` and ``record`` (status,
    message, times) its row of the summary (``summary/``); it has no rule-base table."""

    def __init__(self, folder, run_id: str, label: str = ""):
        self.path = Path(folder)
        if not (self.path / "summary").is_dir():
            raise ReviewError(f"{self.path}: no dataset (summary/): --run needs a sweep of keep summary or decimated")
        table = _read_parquet(self.path / "summary")
        ids = sorted({str(i) for i in table.get("run_id", [])})
        hits = [i for i in ids if run_id and i.startswith(run_id)]
        if len(hits) != 1:
            raise ReviewError(f"{self.path}: {'no run' if not hits else 'several runs'} {run_id!r} in summary/"
                              + (f" ({', '.join(hits[:3])} ...)" if len(hits) > 1 else "")
                              + " (give a run_id of the summary, or a unique prefix)")
        self._id = hits[0]
        self._row = table[table["run_id"].astype(str) == self._id].iloc[0].to_dict()
        self.label = label or self._id[:8]

    def file(self, name: str) -> Path:
        return self.path / {"timeseries.parquet": "timeseries", "config.resolved.yaml": "configs"}.get(name, name)

    @property
    def stale(self) -> str | None:
        return None

    @property
    def run_id(self) -> str:
        return self._id

    def _part(self, what: str):
        """This run's rows of the dataset's ``what`` folder (pandas)."""
        import pyarrow.parquet as pq

        k = self._row.get("batch")
        f = self.path / what / f"part-{int(k):06d}.parquet" if k is not None and k == k else None
        if f is None or not f.exists():
            raise ReviewError(f"{self.path / what}: no part of run {self._id} (keep: summary stores no time series)"
                              if what == "timeseries" else f"{self.path / what}: no part of run {self._id}")
        try:
            return pq.read_table(f, filters=[("run_id", "==", self._id)]).to_pandas()
        except Exception as ex:  # noqa: BLE001 - a damaged or foreign part
            raise ReviewError(f"{f}: not a readable Parquet file ({type(ex).__name__}: {ex})")

    @cached_property
    def config(self) -> dict:
        rows = self._part("configs")
        try:
            cfg = json.loads(str(rows["config"].iloc[0]))
        except (ValueError, KeyError, IndexError) as ex:
            raise ReviewError(f"{self.path / 'configs'}: no readable config of run {self._id} ({ex})")
        if not isinstance(cfg, dict):
            raise ReviewError(f"{self.path / 'configs'}: the config of run {self._id} is not a mapping")
        return cfg

    @property
    def config_text(self) -> str:
        from ..config.loader import yaml_text

        return yaml_text(self.config)

    @cached_property
    def metrics(self) -> dict:
        out = {}
        for k in METRIC_UNITS:
            v = self._row.get(k)
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v)):
                out[k] = float(v)
        return out

    @cached_property
    def record(self) -> dict:
        return {k: self._row.get(k) for k in ("status", "message", "wall_s", KERNEL_WALL) if k in self._row}

    @cached_property
    def signals(self):
        return _signal_table(self._part("timeseries").drop(columns=["run_id"]), self.path / "timeseries")

    @cached_property
    def rulebase(self):
        return None


def unique_labels(runs: list[RunFolder]) -> None:
    """Make run labels unique: the experiment name, then ``name (run id)`` where names repeat."""
    names = [r.name for r in runs]
    for r in runs:
        if not r.label or r.label == r.name:
            r.label = r.name if names.count(r.name) == 1 else f"{r.name} ({r.run_id})"


# ----------------------------------------------------------------------------- sweeps and studies


@dataclass
class TableFolder:
    """A sweep or a study: its JSON description, its table (pandas) and where its runs are."""

    path: Path
    kind: str                      # "sweep" | "study"
    info: dict = field(default_factory=dict)
    table: object = None

    @classmethod
    def read(cls, path) -> "TableFolder":
        path = Path(path)
        kind = kind_of(path)
        if kind not in ("sweep", "study"):
            raise ReviewError(f"{path}: not a sweep or study folder")
        jname, tname = SWEEP_FILES if kind == "sweep" else STUDY_FILES
        info = _read_json(path / jname)
        # keep: summary | decimated: the dataset (a tuning study's table stays its trials, each naming its run)
        if kind == "sweep" and (path / "summary").is_dir() and info.get("kind") != "tune":
            tname = "summary"
        if not (path / tname).exists():
            raise ReviewError(f"{path / tname}: missing")
        table = _read_parquet(path / tname)
        tf = cls(path, kind, info, table)
        if kind == "study":
            miss = [c for c in ("scenario", "controller") if c not in table.columns]
            if miss:
                raise ReviewError(f"{path / tname}: no column {', '.join(miss)}")
        elif not tf.axes:
            raise ReviewError(f"{path / tname}: no swept-parameter column found (sweep.json axes, or a column "
                              f"that is neither a metric nor bookkeeping)")
        return tf

    @property
    def name(self) -> str:
        return str(self.info.get("name") or self.path.name)

    @property
    def axes(self) -> list[str]:
        """The swept parameters (sweep): ``sweep.json``'s ``axes`` (names, or objects with a ``path``
        or ``name``) when it lists them, else every column that is neither a metric nor bookkeeping."""
        if self.kind != "sweep":
            return []
        cols = list(self.table.columns)
        listed = self.info.get("axes")
        names = []
        if isinstance(listed, dict):
            names = list(listed)
        elif isinstance(listed, list):
            for a in listed:
                n = a if isinstance(a, str) else (a.get("path") or a.get("name") if isinstance(a, dict) else None)
                if n:
                    names.append(str(n))
        if names:
            return [n for n in names if n in cols]
        known = set(METRIC_UNITS) | BOOKKEEPING
        return [c for c in cols if c not in known and not c.startswith("Unnamed")]

    @property
    def metrics(self) -> list[str]:
        """Metric columns: numeric, not an axis, not bookkeeping; the main ones first."""
        cols = [c for c in self.table.columns
                if c not in BOOKKEEPING and c not in self.axes and _numeric(self.table[c])]
        main = [m for m in MAIN_METRICS if m in cols]
        return main + [c for c in cols if c not in main]

    def run_paths(self) -> list[Path]:
        """Run folders of the table's rows, existing ones only.  A path read from the table is resolved
        inside this folder (a relative one from here, never from the current folder; an absolute one
        that leaves the folder falls back to its last part here); one that still leaves the folder
        (``..``, a symbolic link out) is refused with :class:`ReviewError`."""
        col = next((c for c in ("run_dir", "run_folder", "folder", "run", "path") if c in self.table.columns), None)
        root = self.path.resolve()
        tname = (SWEEP_FILES if self.kind == "sweep" else STUDY_FILES)[1]
        out, problems = [], []
        if col is not None:
            for v in self.table[col]:
                if not (isinstance(v, str) and v):
                    continue
                p = Path(v)
                cands = [p, self.path / p.name] if p.is_absolute() else [self.path / p]
                inside = [c for c in cands if _within(c, root)]
                if not inside:
                    problems.append(f"{self.path / tname}: {col} {v!r} leaves the folder {self.path} (refused)")
                    continue
                for cand in inside:
                    if (cand / "timeseries.parquet").exists():
                        out.append(cand)
                        break
        if problems:
            raise ReviewError(problems[:5] + ([f"{self.path / tname}: ... and {len(problems) - 5} more"]
                                              if len(problems) > 5 else []))
        if not out:
            out = sorted(q.parent for q in self.path.rglob("timeseries.parquet")
                         if _within(q.parent, root))
        return out


def _within(path: Path, root: Path) -> bool:
    """``path`` (symbolic links resolved) is ``root`` or inside it."""
    try:
        rp = Path(path).resolve()
    except (OSError, RuntimeError):
        return False
    return rp == root or root in rp.parents


def _numeric(col) -> bool:
    return np.issubdtype(np.asarray(col).dtype, np.number) and not np.issubdtype(np.asarray(col).dtype, np.bool_)


def finite(x) -> float:
    """float(x), NaN for anything that is not a finite number (None, a failed run's metric)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan
