"""What runs in a worker (a local process or a Dask worker): one planned run to its run folder.

A task is a small dict: the run's resolved config (JSON), its id, where its folder goes, and whether
the files go back to the client.  :func:`execute` rebuilds the experiment, checks that it hashes to
the planned id, makes sure the compiled kernels of its loop are loaded in this process (once per
process, never once per run: :func:`warm`), and runs it with :func:`nfexp.review.run_to_folder`
(``output.rerun`` honoured) into the first free attempt folder ``<id>``, ``<id>-2``, ...  It returns
the metrics and the record, never the tables (they are in the run folder).

Kernels are compiled (or loaded from numba's on-disk cache) under a host-wide file lock, so that
several processes never compile the same function at once (numba's cache race, issue 4807).
"""
from __future__ import annotations

import fcntl
import os
import shutil
import tempfile
import threading
import time
from pathlib import Path

from ..metricdefs import KERNEL_WALL

_WARM: set = set()
_WARM_LOCK = threading.Lock()

#: the stop of a run in a local pool worker: set by :func:`init_local`
_LOCAL = {"event": None, "parent": None}


def attempt_name(run_id: str, k: int) -> str:
    """The folder of a run's k-th attempt: ``<id>``, then ``<id>-2``, ``<id>-3``, ..."""
    return run_id if k == 1 else f"{run_id}-{k}"


def attempt_of(folder_name: str, run_id: str) -> int | None:
    """k if ``folder_name`` is attempt k of ``run_id``, else None."""
    if folder_name == run_id:
        return 1
    if folder_name.startswith(run_id + "-"):
        tail = folder_name[len(run_id) + 1:]
        if tail.isdigit() and int(tail) >= 2:
            return int(tail)
    return None


def _compile_lock_path() -> Path:
    from ..jit import source_hash

    return Path(tempfile.gettempdir()) / f"nfexp-compile-{source_hash()[:12]}.lock"


def warm(configs: dict[str, str]) -> None:
    """Load (or compile) the loop kernels of each mode in ``configs`` (mode -> a resolved config as
    JSON) in this process, once; under a host-wide lock so that no two processes compile at once."""
    todo = {m: c for m, c in configs.items() if m not in _WARM and m != "ivp"}
    if not todo:
        return
    from ..config import Experiment
    from ..sim.engine import Simulation

    with _WARM_LOCK:
        with open(_compile_lock_path(), "a+") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                for mode, cfg in todo.items():
                    if mode not in _WARM:
                        Simulation(Experiment.model_validate_json(cfg)).warm_up()
                        _WARM.add(mode)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)


def preload() -> None:
    """Everything a run loads once per process besides the kernels (modules, the provenance asked
    of git and of the package metadata), so that forked workers inherit it instead of each paying."""
    import numpy as np
    import pandas  # noqa: F401  (pyarrow imports it on its first array)
    import pyarrow as pa
    import pyarrow.parquet  # noqa: F401
    import yaml  # noqa: F401

    pa.array(np.zeros(1))

    from ..review import run_to_folder  # noqa: F401  (and its recording hook)
    from ..runs.provenance import git_commit, package_versions

    git_commit()
    package_versions()


def init_local(event, parent: int) -> None:
    """Initialiser of a local pool worker: Ctrl-C is the parent's business (it stops the runs through
    ``event``); a run also stops when the parent is gone."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGHUP"):       # a closed terminal hangs up the whole group: the parent stops the runs
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    _LOCAL["event"], _LOCAL["parent"] = event, parent
    threading.Thread(target=_orphan_watch, args=(parent,), daemon=True, name="nfexp-parent-watch").start()


def _orphan_watch(parent: int) -> None:
    """Exit once the parent is gone (killed): the run in progress, if any, ends first (its stop
    says so at the next chunk); an idle worker would otherwise wait for work forever."""
    while os.getppid() == parent:
        time.sleep(0.5)
    while _LOCAL.get("busy"):
        time.sleep(0.05)
    os._exit(0)


def _local_stop() -> str | None:
    ev = _LOCAL["event"]
    if ev is not None and ev.is_set():
        return "the sweep was stopped"
    if _LOCAL["parent"] is not None and os.getppid() != _LOCAL["parent"]:
        return "the sweep process is gone"
    return None


def local_task(task: dict) -> dict:
    """A local pool's task (its workers are forks of the process that planned the run: the same
    code, so the config's id needs no second check)."""
    _LOCAL["busy"] = True
    try:
        return execute({**task, "check_id": False}, _local_stop)
    finally:
        _LOCAL["busy"] = False


class _DaskStop:
    """Asks the study's Dask event whether to stop, at most every ``every`` seconds."""

    def __init__(self, name: str, every: float = 0.5):
        self.name, self.every, self.last, self.value = name, every, 0.0, None

    def __call__(self) -> str | None:
        now = time.monotonic()
        if self.value is None and now - self.last >= self.every:
            self.last = now
            try:
                from distributed import Event

                if Event(self.name).is_set():
                    self.value = "the sweep was stopped"
            except Exception:  # noqa: BLE001 - no scheduler to ask: keep running
                pass
        return self.value


def dask_task(task: dict, event_name: str) -> dict:
    """A Dask worker's task (the same run; stopped through a Dask event)."""
    if not _LOCAL.get("preloaded"):
        preload()
        _LOCAL["preloaded"] = True
    return execute(task, _DaskStop(event_name))


def execute(task: dict, stop=None) -> dict:
    """Run one planned task; returns its result (metrics and record, no tables; a task with
    ``keep`` other than ``full`` runs :func:`execute_lean`: no folder)."""
    if task.get("keep", "full") != "full":
        return execute_lean(task, stop)
    from ..config import Experiment
    from .plan import run_id as id_of

    t0 = time.perf_counter()
    rid = task["run_id"]
    base = {"index": task["index"], "run_id": rid, "host": _host(), "pid": os.getpid()}
    why = stop() if stop is not None else None
    if why:                          # queued before the stop: never started, no folder
        return {**base, "status": "cancelled", "message": why, "metrics": {}, "folder": None,
                "wall_s": 0.0, KERNEL_WALL: None}
    try:
        exp = Experiment.model_validate_json(task["config"])
        if task.get("check_id", True) and id_of(exp) != rid:
            raise RuntimeError(f"the config does not hash to its planned id {rid} (another nfexp version on this worker?)")
        warm({task["mode"]: task["config"]})
    except Exception as ex:  # noqa: BLE001 - reported as a failed run with no folder
        return {**base, "status": "failed", "message": f"{type(ex).__name__}: {ex}", "metrics": {}, "folder": None,
                "wall_s": time.perf_counter() - t0, KERNEL_WALL: None}
    from ..review import run_to_folder

    ret = task.get("return_files", False)
    runs_dir = Path(tempfile.mkdtemp(prefix="nfexp-run-")) if ret else Path(task["runs_dir"])
    try:
        run = None
        for _ in range(1000):
            k = next_attempt(runs_dir / exp.name, rid)
            try:
                run = run_to_folder(exp, runs_dir, stop=stop, run_id=attempt_name(rid, k))
                break
            except FileExistsError:        # another worker took that attempt: take the next
                continue
        if run is None:
            raise RuntimeError(f"no free attempt folder for {rid} under {runs_dir / exp.name}")
        out = {**base, "status": run.status, "message": run.message,
               "metrics": {k: v for k, v in run.metrics.items() if k != "nulls"},
               "wall_s": run.record.get("wall_s"), KERNEL_WALL: run.metrics.get("wall_s"),
               "folder": str(run.folder), "name": exp.name}
        if ret:
            out["files"] = returned_files(run.folder)
            out["folder"] = None
        return out
    finally:
        if ret:
            shutil.rmtree(runs_dir, ignore_errors=True)


def execute_lean(task: dict, stop=None, chunk_seconds: float = 0.1) -> dict:
    """Run one planned task of a study that keeps no run folders (``keep: summary | decimated``):
    the kernel and the metrics only, nothing written.  Returns the metrics (as
    :func:`nfexp.runs.run_to_folder` computes them, from every logged row), the status and, with
    ``keep: decimated``, every k-th logged row (k from ``decimate_hz``: :func:`nfexp.studies.dataset.decimation`) as ``series`` = (columns, array).

    Nothing done for the plan already is done again: the config was validated, resolved and packed
    when the study was planned; a local pool's task (its workers are forks of the planning process:
    the same code) carries ``lean`` (:func:`nfexp.studies.plan.lean_blob`: the packed blocks and the
    sections the run reads), run as they are, so the config JSON is not even validated again; a task without it
    (e.g. a Dask worker's, which may run another nfexp and checks the id) validates the config and
    packs it.  The rule base is not logged (a study's dataset has no rule-base table).
    """
    import numpy as np

    from ..config import Experiment
    from ..runs.metrics import MetricsAccumulator, add_run_metrics
    from ..sim.engine import Simulation
    from .dataset import decimation
    from .plan import lean_view, run_id as id_of

    t0 = time.perf_counter()
    rid = task["run_id"]
    base = {"index": task["index"], "run_id": rid, "host": _host(), "pid": os.getpid(), "folder": None}
    why = stop() if stop is not None else None
    if why:
        return {**base, "status": "cancelled", "message": why, "metrics": {}, "wall_s": 0.0, KERNEL_WALL: None}
    sim = None
    try:
        lean = task.get("lean") if not task.get("check_id", True) else None
        if lean is not None:                         # a fork of the planning process: the plan's own numbers
            exp, pk = lean_view(lean)
        else:
            exp, pk = Experiment.model_validate_json(task["config"]), None
            if task.get("check_id", True) and id_of(exp) != rid:
                raise RuntimeError(f"the config does not hash to its planned id {rid} (another nfexp version on this worker?)")
        warm({task["mode"]: task["config"]})
        res = exp                                    # resolved by the plan: resolving again changes nothing
        sim = Simulation(res, pk)
        sim.rb_every = sim.n_steps + 2              # no rule-base rows: nobody reads them here
        acc = MetricsAccumulator(res.metrics.last_window, res.metrics.force_from)
        hz = task.get("decimate_hz") if task.get("keep") == "decimated" else None
        k = decimation(hz, res.simulation.dt, res.output.every) if hz else None
        kept, seen = [], 0
        status = message = None
        while not sim.done:
            why = stop() if stop is not None else None
            if why:
                status, message = "interrupted", f"interrupted ({why}) at t = {sim.t_stop:.6g} s"
                break
            chunk = sim.advance(sim.steps_for(chunk_seconds))
            acc.update(chunk.signals)
            if k:
                n = chunk.signals.shape[0]
                first = (-seen) % k                  # the global row index is a multiple of k
                kept.append(chunk.signals[first::k])
                seen += n
        if status is None:
            status, message = sim.status, sim.reason
        metrics = acc.result()
        metrics.pop("nulls", None)
        add_run_metrics(metrics, sim.wall_s, max(sim.last_step, 0))
        out = {**base, "status": status, "message": message, "metrics": metrics,
               "wall_s": time.perf_counter() - t0, KERNEL_WALL: sim.wall_s, "name": exp.name}
        if k:
            out["series"] = (list(sim.columns),
                             np.concatenate(kept) if kept else np.zeros((0, len(sim.columns))))
        return out
    except Exception as ex:  # noqa: BLE001 - reported as a failed run (its reason kept)
        import re

        msg = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", f"{type(ex).__name__}: {ex}").replace("\n", " ")
        return {**base, "status": "failed", "message": msg, "metrics": {},
                "wall_s": time.perf_counter() - t0, KERNEL_WALL: sim.wall_s if sim is not None else None}


def returned_files(folder: Path) -> dict[str, bytes]:
    """A run folder's files to send back (``--dask-files return``): every regular file, and the
    files of its sub-folders as ``sub/name`` (the ``timeseries.parquet.parts`` of a failed or
    interrupted run: the rows it kept)."""
    out = {}
    for p in sorted(folder.iterdir()):
        if p.is_symlink():
            continue
        if p.is_file():
            out[p.name] = p.read_bytes()
        elif p.is_dir():
            for q in sorted(p.iterdir()):
                if q.is_file() and not q.is_symlink():
                    out[f"{p.name}/{q.name}"] = q.read_bytes()
    return out


def next_attempt(parent: Path, run_id: str) -> int:
    """The next free attempt number of ``run_id`` under ``parent``."""
    try:
        names = os.listdir(parent)
    except FileNotFoundError:
        return 1
    ks = [k for k in (attempt_of(n, run_id) for n in names) if k is not None]
    return max(ks) + 1 if ks else 1


def _host() -> str:
    import platform

    return platform.node()
