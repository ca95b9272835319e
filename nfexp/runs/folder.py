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

from ..prepare.resolve import resolve
from ..config.loader import dump_yaml
from ..layout import LIMITS
from ..metricdefs import KERNEL_WALL
from ..sim.chunked import ChunkedSimulation
from ..sim.engine import Simulation
from ..version import __version__
from .files import ParquetStream, jsonable, write_json, write_text
from . import watchdog
from .stop import protected
from .metrics import MetricsAccumulator, add_run_metrics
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
                  progress: Optional[Callable[[ChunkedSimulation], None]] = None,
                  chunk_seconds: float = 0.1,
                  simulation: Optional[Callable[[object, Path], ChunkedSimulation]] = None, extra: dict | None = None,
                  run_id: str | None = None, after: Mapping[str, AfterHook] | None = None) -> Run:
    """Resolve, simulate and write a run, streaming; returns :class:`Run`.

    ``exp`` must be validated (:func:`nfexp.config.load_experiment`); it is resolved here.
    ``command`` is the command line the user typed (the CLI passes it); from Python it is absent.
    ``stop`` is asked between chunks (about every ``chunk_seconds`` of wall time): a string (the
    reason, e.g. "SIGINT") ends the run as ``interrupted``.  ``progress`` is called after each chunk.
    ``simulation(resolved, folder)`` replaces :class:`nfexp.sim.Simulation` with another
    :class:`~nfexp.sim.chunked.ChunkedSimulation` (the co-simulation, :mod:`nfexp.fmu.cosim`); what is in ``extra`` when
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
    base_dir = Path(base if base is not None else res.output.dir)
    made = [d for d in (base_dir / res.name, base_dir) if not d.exists()]      # ours to remove again
    folder = new_run_folder(base_dir, res.name, run_id)
    try:
        write_text(folder / "config.resolved.yaml", dump_yaml(res))
    except BaseException:          # cannot even start (a full disk, a path too long): leave nothing
        _remove_new(folder, made)
        raise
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
    try:
        write_json(folder / "run.json", record)
    except BaseException:
        _remove_new(folder, made)
        raise
    dog = watchdog.start(folder / "run.json")    # a process death that skips the code below is recorded too
    sim = ts = rb = None
    metrics: dict = {}
    try:
        sim = Simulation(res) if simulation is None else simulation(res, folder)
        ts = ParquetStream(folder / "timeseries.parquet", sim.columns, flush_seconds=res.output.flush_seconds)
        rb = ParquetStream(folder / "rulebase.parquet", sim.rb_columns, flush_seconds=res.output.flush_seconds)
        acc = MetricsAccumulator(res.metrics.last_window, res.metrics.force_from)
        cap = chunk_steps_cap(len(sim.columns), res.output.every, len(sim.rb_columns), res.output.rulebase_every)
        status, message = None, ""
        while not sim.done:
            why = stop() if stop is not None else None
            if why:
                status = "interrupted"
                message = (f"interrupted ({why}) at t = {sim.t_stop:.6g} s of {res.simulation.t_end:g} s; "
                           f"the rows up to there are kept")
                break
            chunk = sim.advance(min(sim.steps_for(chunk_seconds), cap))
            ts.write(chunk.signals)
            rb.write(chunk.rulebase)
            acc.update(chunk.signals)
            if progress is not None:
                progress(sim)
        with protected():            # a second Ctrl-C from here on does not abort the final write
            _close(sim)                  # a co-simulation's FMUs freed and unzipped copies removed
            if status is None:
                status, message = sim.status, sim.reason
            ts.close()
            rb.close()
            metrics = add_run_metrics(acc.result(), sim.wall_s, max(sim.last_step, 0))
            write_json(folder / "metrics.json", metrics)
            record.update(status=status, message=message, t_stop=sim.t_stop, rows=ts.rows, rulebase_rows=rb.rows,
                          **{KERNEL_WALL: sim.wall_s}, n_rules=int(sim.pk.controller.n_rules),
                          n_states=sim.n_states, lumped=_named_a(res.plant.lumped()),
                          nominal_lumped=_named_a(res.controller.model.lumped()))
            if status == "diverged":
                record["diverged_on"] = sim.diverged_on
    except BaseException as ex:  # noqa: BLE001 - a failed run keeps its record (and its rows) and says why
        with protected():
            _close(sim)
            rows = _keep_rows(ts, rb)
            interrupted = isinstance(ex, KeyboardInterrupt)
            record.update(status="interrupted" if interrupted else "failed",
                          message=(f"aborted at once (a second interrupt); {rows}"
                                   if interrupted else f"{type(ex).__name__}: {_plain(str(ex))}; {rows}"),
                          t_stop=sim.t_stop if sim is not None else 0.0)
            record.update(extra or {})
            record["wall_s"] = time.perf_counter() - t_wall
            record["finished_utc"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
            _write_record_even_if_full(folder, record)
            dog.release()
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
    with protected():
        try:
            write_json(folder / "run.json", record)
        finally:
            dog.release()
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
#: a chunk's rows are bounded by bytes too (a wide rule base logged every step: 99 001 columns)
CHUNK_BYTES = 32 * 2 ** 20


def chunk_steps_cap(n_cols: int, every: int, rb_cols: int, rb_every: int) -> int:
    """The most steps a chunk may take so that neither table's rows of it exceed CHUNK_BYTES."""
    def cap(cols, ev):
        return max(1, CHUNK_BYTES // (8 * max(1, cols))) * max(1, int(ev))
    return max(1, min(cap(n_cols, every), cap(rb_cols, rb_every)))


def _keep_rows(ts, rb) -> str:
    """Finish each stream as a complete file if possible, else keep its complete parts (a folder of
    the same name); what the message says about the rows."""
    kept = []
    for stream in (ts, rb):
        if stream is None:
            continue
        try:
            stream.close()              # what was computed, as one complete file
            kept.append((stream, stream.rows, True))
        except BaseException:           # noqa: BLE001 - e.g. the disk is full: keep the complete parts
            kept.append((stream, stream.abandon(), False))
    if ts is None:
        return "the tables could not be completed"
    if all(whole for _, _, whole in kept):
        return "the rows up to there are kept"
    parts = [f"{s.path.name}: {n} of {s.rows} rows kept" + (" (a folder of complete parts)" if not whole and n else "")
             for s, n, whole in kept]
    return "; ".join(parts)


def _close(sim) -> None:
    """Release what a simulation holds (the co-simulation master's FMUs and their unzipped copies),
    also when it stopped early (interrupted, failed); the numba loop holds nothing."""
    if sim is not None:
        try:
            sim.close()
        except Exception:  # noqa: BLE001 - releasing must not hide why the run ended
            pass


def _remove_new(folder: Path, made: list[Path]) -> None:
    """Remove a run folder that could not be started (only the files this run wrote) and the parent
    folders this run created, when they are empty."""
    for name in ("config.resolved.yaml", "config.resolved.yaml.partial", "run.json", "run.json.partial"):
        try:
            (folder / name).unlink()
        except OSError:
            pass
    link = folder.parent / LATEST                 # the latest link made for this run goes with it
    try:
        if link.is_symlink() and Path(os.readlink(link)).name == folder.name:
            link.unlink()
    except OSError:
        pass
    for d in [folder] + made:
        try:
            d.rmdir()
        except OSError:
            break


def stale_reason(record: dict) -> str | None:
    """Why a record that says ``running`` is stale (its process, on this host, is gone or is another
    process now: the run was killed, e.g. SIGKILL or a power cut), or None (finished, alive, or
    another host's: that cannot be told from here)."""
    if record.get("status") != "running":
        return None
    host, pid = record.get("host"), record.get("pid")
    if host != platform.node() or not isinstance(pid, int) or pid <= 0:
        return None
    gone = f"run.json says running, but its process (pid {pid} on {host}) is gone: the run was killed"
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return gone
    except OSError:
        return None
    try:                                    # the pid may have been reused since: compare start times
        started = datetime.fromisoformat(str(record.get("started_utc"))).timestamp()
        ticks = os.sysconf("SC_CLK_TCK")
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        btime = next(int(ln.split()[1]) for ln in Path("/proc/stat").read_text().splitlines()
                     if ln.startswith("btime"))
        if btime + int(stat[19]) / ticks > started + 5:
            return gone
    except (OSError, ValueError, IndexError, StopIteration):
        pass
    return None


def _plain(text: str) -> str:
    """An error's text for run.json: terminal colour sequences dropped (numba's errors carry them),
    other control characters as visible escapes, one line."""
    import re

    from ..config.errors import escape

    return escape(re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", text).replace("\n", " "))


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
