"""Run folders: ``<output.dir>/<name>/<run-id>/`` with the resolved config, tables and records.

Files of a run:

* ``config.resolved.yaml`` - the experiment with every default filled in (loading it again
  reproduces the run: a run is a pure function of this file);
* ``timeseries.parquet``  - the signal table, one row per output sample (docs/runs.md: results files);
* ``rulebase.parquet``    - t, then every weight, centre and width, every ``output.rulebase_every`` steps;
* ``metrics.json``        - :func:`nfexp.runs.metrics.compute_metrics`, plus timing;
* ``run.json``            - the record: status, message, versions, provenance, pid and host, limits.

The simulation advances in chunks and each chunk is streamed to the Parquet files, so memory is
bounded whatever ``t_end``.  Every file is written under a temporary name and renamed when complete
(:mod:`nfexp.runs.files`).  ``run.json`` says ``running`` (with the pid and host, so a run killed
with SIGKILL can be told stale) until the run ends as ``ok``, ``diverged``, ``interrupted`` (a
stop was asked for: the rows so far are kept) or ``failed`` (with the error: a full disk, a bug).
A run folder is created exclusively, never reused.
"""
from __future__ import annotations

import json
import os
import platform
import secrets
import shlex
import shutil
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Mapping, Optional

from ..build.resolve import resolve
from ..config.loader import dump_yaml
from ..layout import LIMITS
from ..sim.engine import Simulation
from ..version import __version__
from .files import ParquetStream, jsonable, write_json, write_text
from .metrics import MetricsAccumulator
from .provenance import git_commit, package_versions

STATUSES = ("running", "ok", "diverged", "failed", "interrupted")


#: what a step after the simulation (a hook of ``after``) returns: a dict for run.json, or None
AfterHook = Callable[[Path, object], Optional[dict]]


@dataclass
class Run:
    folder: Path
    status: str
    message: str
    metrics: dict
    record: dict


def new_run_folder(base: Path, name: str, run_id: str | None = None) -> Path:
    """Create ``base/name/<UTC stamp>-<random>`` (or ``base/name/<run_id>``) exclusively and return it.

    With ``run_id`` an existing folder of that name raises :class:`FileExistsError` (never reused).
    """
    parent = Path(base) / name
    parent.mkdir(parents=True, exist_ok=True)
    if run_id is not None:
        if not run_id or "/" in run_id or run_id in (".", ".."):
            raise ValueError(f"run_id {run_id!r}: not a folder name")
        folder = parent / run_id
        folder.mkdir()
        return folder
    for _ in range(100):
        rid = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ") + "-" + secrets.token_hex(3)
        folder = parent / rid
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        point_latest(parent, rid)
        return folder
    raise RuntimeError(f"could not create a new run folder under {parent}")


LATEST = "latest"


def point_latest(parent: Path, rid: str) -> None:
    """Make ``parent/latest`` a relative symlink to the run ``rid`` (atomically: a new link renamed
    over the old one).  A ``latest`` that is not a symlink (a user's file or folder) is left alone,
    and a filesystem without symlinks gets none; the run goes on either way."""
    link = parent / LATEST
    if link.exists() and not link.is_symlink():
        return
    tmp = parent / f".{LATEST}-{secrets.token_hex(4)}"
    try:
        tmp.symlink_to(rid, target_is_directory=True)
        tmp.replace(link)
    except OSError:
        try:
            tmp.unlink()
        except OSError:
            pass


def _named_a(a) -> dict:
    return {f"a{i + 1}": float(v) for i, v in enumerate(a)}


def estimate(exp) -> dict:
    """What a resolved experiment's run will cost: steps, rows, columns, disk, time (rough)."""
    from ..layout import SG_N

    sim, out = exp.simulation, exp.output
    n_steps = int(round(sim.t_end / sim.dt))
    subs = exp.controller.compensator.subsystems or []
    n_sub = len(subs)
    NR = sum(s.inputs[0].n * s.inputs[1].n for s in subs)
    cols = SG_N + 2 * n_sub
    rows = n_steps // out.every + 1
    rb_rows = n_steps // out.rulebase_every + 1
    rb_cols = 1 + 5 * NR
    # measured on the 2-core reference machine (docs/experiments.md: Speed); the rule base scales with NR
    nf = exp.controller.compensator.type in ("neuro_fuzzy", "rbf")       # the Gaussian basis of every rule
    per_step = {"continuous": 1.2e-6 + (3.1e-6 * NR / 54 if nf else 0.0),
                "sampled": 0.9e-6 + (0.7e-6 * NR / 54 if nf else 0.0)}.get(sim.controller, 1.2e-6)
    if sim.integrator == "solve_ivp":
        per_step = 1.5e-3
    per_step += 0.15e-6 * cols / max(out.every, 1)          # logging and writing a row
    return {"steps": n_steps, "rows": rows, "columns": cols, "rulebase_rows": rb_rows, "rulebase_columns": rb_cols,
            "disk_bytes": 8 * (rows * cols + rb_rows * rb_cols), "seconds": n_steps * per_step + 1.0}


def run_to_folder(exp, base: str | Path | None = None, command: list[str] | None = None,
                  stop: Optional[Callable[[], Optional[str]]] = None,
                  progress: Optional[Callable[[Simulation], None]] = None,
                  chunk_seconds: float = 0.1, simulation=None, extra: dict | None = None,
                  run_id: str | None = None, after: Mapping[str, AfterHook] | None = None) -> Run:
    """Resolve, simulate and write a run, streaming; returns :class:`Run`.

    ``exp`` must be validated (:func:`nfexp.config.load_experiment`); it is resolved here.
    ``command`` is the command line the user typed (the CLI passes it); from Python it is absent.
    ``stop`` is asked between chunks (about every ``chunk_seconds`` of wall time): a string (the
    reason, e.g. "SIGINT") ends the run as ``interrupted``.  ``progress`` is called after each chunk.
    ``simulation(resolved, folder)`` replaces :class:`nfexp.sim.Simulation` with an object of the
    same interface (the co-simulation master, :mod:`nfexp.fmu.master`); what is in ``extra`` when
    the run ends goes into ``run.json``.  ``run_id`` names the run folder instead of the time stamp
    (a sweep's content-hash id); the folder must not exist yet (:class:`FileExistsError`, before
    anything is written).  ``after`` holds the steps run once the files are written, ``key ->
    hook(folder, resolved experiment)`` (nfexp.review's ``after_hooks()``: ``recording``, the run.rrd
    of ``output.rerun``); what a hook returns goes into run.json under its key.  A hook that raises
    never changes the run's status: run.json records ``{"status": "failed", "error": type,
    "message": ...}`` under its key.
    """
    started = datetime.now(timezone.utc)
    t_wall = time.perf_counter()
    res = resolve(exp)
    folder = new_run_folder(Path(base if base is not None else res.output.dir), res.name, run_id)
    write_text(folder / "config.resolved.yaml", dump_yaml(res))
    record = {
        "status": "running",
        "message": "",
        "name": res.name,
        "nfexp_version": __version__,
        "git_commit": git_commit(),
        "seed": res.seed,
        "started_utc": started.isoformat(timespec="seconds"),
        "command": shlex.join(command) if command is not None else None,
        "host": platform.node(),
        "pid": os.getpid(),
        "packages": package_versions(),
        "jit": os.environ.get("NFEXP_JIT", "1") != "0",
        "limits": {v.name: float(getattr(res.simulation.limits, v.name)) for v in LIMITS},
    }
    write_json(folder / "run.json", record)
    sim = ts = rb = None
    metrics: dict = {}
    try:
        sim = Simulation(res) if simulation is None else simulation(res, folder)
        ts = ParquetStream(folder / "timeseries.parquet", sim.columns)
        rb = ParquetStream(folder / "rulebase.parquet", sim.rb_columns)
        acc = MetricsAccumulator(res.metrics.last_window, res.metrics.force_from)
        status, message = None, ""
        while not sim.done:
            why = stop() if stop is not None else None
            if why:
                status = "interrupted"
                message = (f"interrupted ({why}) at t = {sim.t_stop:.6g} s of {res.simulation.t_end:g} s; "
                           f"the rows up to there are kept")
                break
            chunk = sim.advance(sim.steps_for(chunk_seconds))
            ts.write(chunk.signals)
            rb.write(chunk.rulebase)
            acc.update(chunk.signals)
            if progress is not None:
                progress(sim)
        if status is None:
            status, message = sim.status, sim.reason
        ts.close()
        rb.close()
        metrics = acc.result()
        metrics.update(wall_s=sim.wall_s, steps=max(sim.last_step, 0),
                       realtime_factor=(metrics.get("sim_s") or 0.0) / sim.wall_s if sim.wall_s > 0 else None)
        write_json(folder / "metrics.json", metrics)
        record.update(status=status, message=message, t_stop=sim.t_stop, rows=ts.rows, rulebase_rows=rb.rows,
                      kernel_wall_s=sim.wall_s, n_rules=int(sim.pk.controller.n_rules),
                      n_states=int(sim.x.shape[0]), lumped=_named_a(res.plant.lumped()),
                      nominal_lumped=_named_a(res.controller.model.lumped()))
        if status == "diverged":
            record["diverged_on"] = sim.diverged_on
    except BaseException as ex:  # noqa: BLE001 - a failed run keeps its record (and its rows) and says why
        kept = True
        for stream in (ts, rb):
            if stream is not None:
                try:
                    stream.close()          # what was computed, as a complete file
                except BaseException:       # noqa: BLE001 - e.g. the disk is full: nothing half-written stays
                    stream.abandon()
                    kept = False
        interrupted = isinstance(ex, KeyboardInterrupt)
        rows = "the rows up to there are kept" if kept and ts is not None else "the tables could not be completed"
        record.update(status="interrupted" if interrupted else "failed",
                      message=(f"aborted at once (a second interrupt); {rows}"
                               if interrupted else f"{type(ex).__name__}: {ex}; {rows}"),
                      t_stop=sim.t_stop if sim is not None else 0.0)
        record.update(extra or {})
        record["wall_s"] = time.perf_counter() - t_wall
        record["finished_utc"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
        _write_record_even_if_full(folder, record)
        if interrupted:
            raise
        return Run(folder, "failed", record["message"], {}, record)
    for key, hook in (after or {}).items():  # e.g. the Rerun recording (nfexp.review.after_hooks)
        out = run_after_hook(hook, folder, res)
        if out is not None:
            record[key] = out
    if res.output.rerun and "recording" not in (after or {}):
        record["recording"] = {"status": "skipped",
                               "message": "output.rerun: no recording step was given (nfexp.review.after_hooks)"}
    record.update(extra or {})
    record["wall_s"] = time.perf_counter() - t_wall
    record["finished_utc"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    write_json(folder / "run.json", record)
    return Run(folder, record["status"], record["message"], metrics, record)


def run_after_hook(hook: AfterHook, folder: Path, res) -> dict | None:
    """One step after the simulation; whatever it raises is caught and described, never propagated:
    the run is complete, so its status stays what the simulation earned (a Ctrl-C here stops only
    this step, recorded as ``interrupted``)."""
    t0 = time.perf_counter()
    try:
        return hook(folder, res)
    except KeyboardInterrupt:
        return {"status": "interrupted", "message": "interrupted while this step ran",
                "wall_s": time.perf_counter() - t0}
    except Exception as ex:  # noqa: BLE001 - a step after the run never fails the run
        return {"status": "failed", "error": type(ex).__name__,
                "message": f"{type(ex).__name__}: {ex}".replace("\n", " ")[:2000],
                "wall_s": time.perf_counter() - t0}


def _write_record_even_if_full(folder: Path, record: dict) -> None:
    """Write the final run.json; on a full disk, free the run's partial files and retry, and as a
    last resort rewrite it in place (its blocks are already allocated)."""
    try:
        write_json(folder / "run.json", record)
        return
    except OSError:
        for p in folder.glob("*.partial"):
            try:
                p.unlink()
            except OSError:
                pass
    try:
        write_json(folder / "run.json", record)
    except OSError:
        text = json.dumps(jsonable(record), allow_nan=False, default=str).encode()
        with open(folder / "run.json", "r+b") as f:
            f.seek(0)
            f.write(text)
            f.truncate()
            f.flush()
            os.fsync(f.fileno())


def free_bytes(path: Path) -> int | None:
    """Free space where a run would be written (the nearest existing parent), or None."""
    p = Path(path).resolve()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None
