"""Run folders: ``<output.dir>/<name>/<run-id>/`` with the resolved config, tables and records.

Files of a run:

* ``config.resolved.yaml`` - the experiment with every default filled in (loading it again
  reproduces the run: a run is a pure function of this file);
* ``timeseries.parquet``  - the signal table, one row per output sample (README: results files);
* ``rulebase.parquet``    - t, then every weight, centre and width, every ``output.rulebase_every`` steps;
* ``metrics.json``        - :func:`nfexp.runs.metrics.compute_metrics` plus timing;
* ``run.json``            - status, message, versions, git commit, seed, start time, wall time.

A run folder is created exclusively (never reused); a failed or diverged run still writes what
it computed and says so in ``run.json``.
"""
from __future__ import annotations

import json
import os
import platform
import secrets
import shlex
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from ..build.resolve import resolve
from ..config.loader import dump_yaml
from ..sim import simulate
from ..version import __version__
from .metrics import compute_metrics
from .provenance import git_commit, package_versions


#: hooks run once a run's files are written: ``key -> hook(folder, resolved experiment)``, whose
#: result (a dict, or None) goes into run.json under ``key``.  Packages above runs register here
#: (nfexp.review: "recording", the run.rrd of output.rerun), so runs imports nothing above itself.
AFTER_WRITE: dict = {}


@dataclass
class Run:
    folder: Path
    status: str
    message: str
    metrics: dict
    record: dict


def new_run_folder(base: Path, name: str) -> Path:
    """Create ``base/name/<UTC stamp>-<random>`` exclusively and return it."""
    parent = Path(base) / name
    parent.mkdir(parents=True, exist_ok=True)
    for _ in range(100):
        rid = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ") + "-" + secrets.token_hex(3)
        folder = parent / rid
        try:
            folder.mkdir()
            return folder
        except FileExistsError:
            continue
    raise RuntimeError(f"could not create a new run folder under {parent}")


def run_to_folder(exp, base: str | Path | None = None, command: list[str] | None = None) -> Run:
    """Resolve, simulate and write a run; returns :class:`Run`.

    ``exp`` must be validated (:func:`nfexp.config.load_experiment`); it is resolved here.
    ``command`` is the command line the user typed (the CLI passes it); from Python it is absent.
    """
    started = datetime.now(timezone.utc)
    t_wall = time.perf_counter()
    res = resolve(exp)
    folder = new_run_folder(Path(base if base is not None else res.output.dir), res.name)
    (folder / "config.resolved.yaml").write_text(dump_yaml(res))
    record = {
        "status": "running",
        "nfexp_version": __version__,
        "git_commit": git_commit(),
        "seed": res.seed,
        "name": res.name,
        "started_utc": started.isoformat(timespec="seconds"),
        "command": shlex.join(command) if command is not None else None,
        "host": platform.node(),
        "packages": package_versions(),
        "jit": os.environ.get("NFEXP_JIT", "1") != "0",
    }
    _write_json(folder / "run.json", record)
    try:
        sim = simulate(res)
        sim.signals.to_parquet(folder / "timeseries.parquet", index=False)
        sim.rulebase.to_parquet(folder / "rulebase.parquet", index=False)
        m = compute_metrics(sim.signals, res.metrics.last_window, res.metrics.force_from)
        m["wall_s"] = sim.wall_s
        m["realtime_factor"] = (m.get("sim_s") or 0.0) / sim.wall_s if sim.wall_s > 0 else None
        m["steps"] = sim.n_steps
        _write_json(folder / "metrics.json", m)
    except Exception as ex:  # a failed run keeps its record (and whatever it wrote) and says why
        record.update(status="failed", message=f"{type(ex).__name__}: {ex}",
                      wall_s=time.perf_counter() - t_wall)
        _write_json(folder / "run.json", record)
        return Run(folder, "failed", record["message"], {}, record)
    record.update(status=sim.status, message=sim.message, t_stop=sim.t_stop,
                  wall_s=time.perf_counter() - t_wall, kernel_wall_s=sim.wall_s,
                  n_rules=int(sim.packed.controller.n_rules),
                  n_states=4 + int(sim.packed.controller.z0.shape[0]),
                  lumped=_named_a(res.plant.lumped()), nominal_lumped=_named_a(res.controller.model.lumped()))
    for key, hook in AFTER_WRITE.items():  # e.g. the Rerun recording (nfexp.review)
        out = hook(folder, res)
        if out is not None:
            record[key] = out
    if res.output.rerun and "recording" not in AFTER_WRITE:
        record["recording"] = {"status": "skipped", "message": "output.rerun: nfexp.review is not loaded"}
    _write_json(folder / "run.json", record)
    return Run(folder, sim.status, sim.message, m, record)


def _named_a(a) -> dict:
    return {f"a{i + 1}": float(v) for i, v in enumerate(a)}


def _write_json(path: Path, obj) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=str) + "\n")
    tmp.replace(path)
