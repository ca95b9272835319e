"""Running many planned runs: executors (a local process pool, Dask), resume, failure policy, stop.

:class:`Campaign` is shared by sweeps, disturbance studies and tuning.  It looks each run up in the
study folder first (a finished run is never recomputed; one another process is still running is
watched until it ends or goes stale), sends the others to an executor, and records every finished
run as a row of the study's table, rewritten atomically as runs finish (at most every
``min_write_s``; the run folders themselves are written as they finish, so a crash loses nothing).

Executors:

* :class:`LocalPool`: a process pool (``--jobs``) whose workers are forked from the parent after it
  has loaded the compiled kernels (so no worker compiles, and no two processes race on numba's
  cache); workers ignore Ctrl-C, which the parent turns into a stop of every running run at its
  next chunk (its run.json says ``interrupted``); a worker whose parent is gone stops its run too.
* :class:`DaskPool`: the runs as Dask tasks on an existing scheduler (``tcp://host:8786``) or on a
  ``LocalCluster`` started here (``local``).  With ``files="shared"`` the workers write the run
  folders into the study folder (a filesystem every worker and the client see at the same path);
  with ``files="return"`` each worker runs into a temporary folder and sends the files back, and
  the client writes them (no shared filesystem needed).  Each worker loads the kernels once (the
  first task), under a host-wide lock.

Workers return metrics and the record, never the tables.  With a dataset (``keep: summary |
decimated``) they run lean (:func:`nfexp.studies.worker.execute_lean`: no run folder) and return
the decimated rows too; the campaign commits them a batch at a time.
"""
from __future__ import annotations

import math
import os
import signal
import time
import uuid
from collections import deque
from dataclasses import dataclass, field

from ..metricdefs import TABLE_ORDER
from .plan import RunSpec
from .store import FINISHED, STALE_AFTER, StudyFolder, now_utc, result_from_attempt, state_of, write_returned
from ..runs.stop import StopFlag


def task_of(spec: RunSpec, store: StudyFolder, return_files: bool = False) -> dict:
    return {"index": spec.index, "run_id": spec.run_id, "config": spec.config, "mode": spec.mode,
            "runs_dir": str(store.runs_dir.resolve()), "return_files": return_files}


def _failed(spec: RunSpec, message: str) -> dict:
    return {"index": spec.index, "run_id": spec.run_id, "status": "failed", "message": message, "metrics": {},
            "wall_s": None, "kernel_wall_s": None, "folder": None}


class WorkerDied(Exception):
    """A local worker process died (killed, out of memory): the pool cannot go on."""


# ----------------------------------------------------------------------------- executors


class LocalPool:
    """A local process pool, forked after the kernels are loaded in the parent."""

    kind = "local"

    def __init__(self, jobs: int, warm_configs: dict[str, str]):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        from .worker import init_local, preload, warm

        warm(warm_configs)                       # before any worker exists: they inherit the kernels
        preload()
        self.jobs = max(1, int(jobs))
        ctx = mp.get_context("fork")
        self.event = ctx.Event()
        self.pool = ProcessPoolExecutor(self.jobs, mp_context=ctx, initializer=init_local,
                                        initargs=(self.event, os.getpid()))
        # start every worker now, before the parent starts threads of its own (fork with threads is unsafe)
        for f in [self.pool.submit(os.getpid) for _ in range(self.jobs)]:
            f.result()
        self.return_files = False

    def submit(self, task: dict):
        from .worker import local_task

        return self.pool.submit(local_task, task)

    def wait(self, handles, timeout: float):
        from concurrent.futures import FIRST_COMPLETED, wait

        if not handles:
            time.sleep(timeout)
            return []
        done, _ = wait(list(handles), timeout=timeout, return_when=FIRST_COMPLETED)
        return list(done)

    def result(self, handle, spec: RunSpec) -> dict:
        from concurrent.futures import CancelledError
        from concurrent.futures.process import BrokenProcessPool

        try:
            return handle.result()
        except BrokenProcessPool as ex:
            raise WorkerDied(f"a worker process died ({ex})") from None
        except CancelledError:
            return {**_failed(spec, "cancelled"), "status": "cancelled"}
        except Exception as ex:  # noqa: BLE001 - the run's own error, recorded as a failed run
            return _failed(spec, f"{type(ex).__name__}: {ex}")

    def cancel(self, handles) -> None:
        for h in handles:
            h.cancel()

    def interrupt(self) -> None:
        self.event.set()

    def close(self, wait: bool = True) -> None:
        self.pool.shutdown(wait=wait, cancel_futures=True)
        self.event = None

    def describe(self) -> dict:
        return {"kind": "local", "jobs": self.jobs}


def dask_problem(address: str, timeout: float = 3.0) -> str | None:
    """Why ``address`` is not a Dask scheduler, found in a few seconds (None if it answers as one,
    or for a scheme other than tcp://, which is left to distributed).  A scheduler sends its
    handshake as soon as it accepts a connection: an 8-byte little-endian frame length.  Nothing
    listening, nothing sent (an HTTP server waits for a request) or a length no handshake has
    (a server speaking another protocol) are refused here, before distributed would wait 20 s or
    read "HTTP/1.1" as a 3 EiB frame."""
    import re
    import socket
    import struct

    m = re.fullmatch(r"(?:tcp://)?\[?([^\]/]+?)\]?:(\d+)/?", address.strip())
    if address == "local" or "://" in address and not address.startswith("tcp://"):
        return None
    if m is None:
        return f"no Dask scheduler at {address} (expected tcp://HOST:PORT)"
    host, port = m.group(1), int(m.group(2))
    if not 0 < port < 65536:
        return f"no Dask scheduler at {address} (port {port} is out of range)"
    try:
        with socket.create_connection((host, port), timeout=timeout) as sk:
            sk.settimeout(timeout)
            head = b""
            while len(head) < 8:
                got = sk.recv(8 - len(head))
                if not got:
                    break
                head += got
    except socket.timeout:
        return f"no Dask scheduler at {address} (something listens there but says nothing within {timeout:g} s)"
    except OSError as ex:
        return f"no Dask scheduler at {address} ({ex.strerror or ex})"
    if len(head) < 8 or not 0 < struct.unpack("<Q", head)[0] < 2 ** 26:
        return f"no Dask scheduler at {address} (something answers there, but not as a Dask scheduler)"
    return None


class DaskPool:
    """Runs as Dask tasks: an existing scheduler's address, or ``local`` for a LocalCluster."""

    kind = "dask"

    def __init__(self, address: str, jobs: int, files: str = "shared"):
        from distributed import Client, LocalCluster

        self.address = address
        self.cluster = None
        if address == "local":
            import logging

            # the cluster's processes inherit an ignored SIGINT: Ctrl-C is this process's to handle
            # (it stops the runs through the study's event), not a signal that kills the workers
            try:
                old = signal.signal(signal.SIGINT, signal.SIG_IGN)
            except ValueError:                # not the main thread
                old = None
            try:
                self.cluster = LocalCluster(n_workers=max(1, int(jobs)), threads_per_worker=1, processes=True,
                                            host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR)
            finally:
                if old is not None:
                    signal.signal(signal.SIGINT, old)
            self.client = Client(self.cluster)
        else:
            self.client = Client(address, timeout="20s")
        self.jobs = sum(w.get("nthreads", 1) for w in self.client.scheduler_info().get("workers", {}).values()) or 1
        self.event_name = f"nfexp-stop-{uuid.uuid4().hex}"
        self.return_files = files == "return"

    def submit(self, task: dict):
        from .worker import dask_task

        return self.client.submit(dask_task, task, self.event_name, pure=False, retries=0,
                                  key=f"nfexp-run-{task['run_id']}-{uuid.uuid4().hex[:8]}")

    def wait(self, handles, timeout: float):
        from distributed import wait

        if not handles:
            time.sleep(timeout)
            return []
        gone = [h for h in handles if h.cancelled()]
        if gone:                                   # (wait refuses cancelled futures)
            return gone
        try:
            done, _ = wait(list(handles), timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return []
        except Exception:  # noqa: BLE001 - futures cancelled meanwhile (e.g. by the scheduler)
            return [h for h in handles if h.done() or h.cancelled()]
        return list(done)

    def result(self, handle, spec: RunSpec) -> dict:
        if handle.cancelled():
            return {**_failed(spec, "cancelled"), "status": "cancelled"}
        try:
            return handle.result()
        except Exception as ex:  # noqa: BLE001 - e.g. KilledWorker
            return _failed(spec, f"{type(ex).__name__}: {ex}")

    def cancel(self, handles) -> None:
        """Cancel the tasks not started yet (a running one is stopped through the event instead,
        and waited for: it may finish)."""
        if not handles:
            return
        try:
            busy = {k for ks in self.client.processing().values() for k in ks}
        except Exception:  # noqa: BLE001 - no scheduler: cancel everything
            busy = set()
        todo = [h for h in handles if h.key not in busy]
        if todo:
            self.client.cancel(todo)

    def interrupt(self) -> None:
        from distributed import Event

        try:
            Event(self.event_name, client=self.client).set()
        except Exception:  # noqa: BLE001 - the scheduler is gone: nothing runs anyway
            pass

    def close(self, wait: bool = True) -> None:
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()

    def describe(self) -> dict:
        return {"kind": "dask", "address": self.address, "workers": self.jobs,
                "files": "return" if self.return_files else "shared"}


# ----------------------------------------------------------------------------- stop on signals


#: SIGINT / SIGTERM / SIGHUP ask the campaign to stop (finished runs kept, the rest not started); a second
#: SIGINT aborts at once: the same flag as a single run's
Signals = StopFlag


# ----------------------------------------------------------------------------- the campaign


@dataclass
class Counts:
    total: int = 0
    ok: int = 0
    diverged: int = 0
    failed: int = 0
    running: int = 0
    elsewhere: int = 0
    reused: int = 0

    @property
    def finished(self) -> int:
        return self.ok + self.diverged + self.failed

    def as_dict(self) -> dict:
        return {"total": self.total, "finished": self.finished, "ok": self.ok, "diverged": self.diverged,
                "failed": self.failed, "running": self.running, "running_elsewhere": self.elsewhere,
                "not_started": max(0, self.total - self.finished - self.running - self.elsewhere),
                "reused": self.reused}


@dataclass
class Outcome:
    state: str                      # complete | interrupted | fail-fast | worker-died
    reason: str = ""
    counts: Counts = field(default_factory=Counts)


class Campaign:
    """Runs planned runs into a study folder; ``row_of(spec, result)`` makes a table row and
    ``write(rows)`` rewrites the table and the description (rows in order)."""

    def __init__(self, store: StudyFolder, executor, row_of, write, *, fail_fast: bool = False,
                 stale_after: float = STALE_AFTER, min_write_s: float = 0.2, on_event=None, key_of=None,
                 dataset=None, lean: dict | None = None, retry_failed: bool = False):
        """``executor``: an executor, or a function of the specs to run that makes one (called
        only when a run has to be started: a finished study starts no pool).  ``dataset``: a
        :class:`nfexp.studies.dataset.Dataset` (``keep: summary | decimated``): the finished runs
        are its committed rows, a result goes into its batch (no run folder), and the table and
        description are written when a batch is committed; ``lean`` goes into every task (keep,
        decimate).  ``retry_failed``: a run found failed in the folder is run again
        (``--retry-failed``; by default only a run that failed for its surroundings is, see
        :data:`.store.ENVIRONMENTAL`; not with a dataset, whose rows are committed once)."""
        self.store = store
        self._make = executor if callable(executor) and not hasattr(executor, "submit") else None
        self._ex = None if self._make is not None else executor
        self.row_of, self.write_cb = row_of, write
        self.fail_fast, self.stale_after, self.min_write_s = fail_fast, stale_after, min_write_s
        self.retry_failed = retry_failed
        self.on_event = on_event or (lambda kind, spec, result: None)
        self.key_of = key_of or (lambda spec: spec.run_id)      # a table row per key (tuning: per trial)
        self.rows: dict = {}                         # key -> table row
        self.order: dict = {}                        # key -> sort position
        self.inflight: dict = {}                     # handle -> spec
        self.watch: dict[str, RunSpec] = {}          # run id -> spec, running elsewhere
        self.counts = Counts()
        self._dirty = False
        self._last_write = 0.0
        self._last_watch = 0.0
        self.stopping: str | None = None
        self._pending_specs: list[RunSpec] = []        # what the executor is made for (its kernels, its size)
        self.dataset, self.lean = dataset, dict(lean or {})
        self.committed: dict[str, dict] = dataset.recover() if dataset is not None else {}
        self.retry: dict[str, str] = {}                # run id -> why it failed (environmental; not committed)
        self.queue: deque[RunSpec] = deque()           # to run, not submitted yet (run_all's window)

    @property
    def ex(self):
        if self._ex is None:
            self._ex = self._make(self._pending_specs)
        return self._ex

    @property
    def started(self) -> bool:
        return self._ex is not None

    # -- primitives

    def lookup(self, spec: RunSpec) -> str:
        """Look a run up in the folder: ``finished`` (recorded now), ``live`` (watched) or ``todo``."""
        if self.dataset is not None:
            row = self.committed.get(spec.run_id)
            if row is None:
                return "todo"
            st = str(row.get("status"))
            key = self.key_of(spec)
            if st in FINISHED and key not in self.rows:
                setattr(self.counts, st, getattr(self.counts, st) + 1)
            self.rows[key] = row
            self.order.setdefault(key, float(spec.index))
            self.counts.reused += 1
            return "finished"
        att, states = self.store.finished(spec.name, spec.run_id, self.stale_after, self.retry_failed)
        if att is not None:
            res = result_from_attempt(att, self.store)
            res.update(index=spec.index, run_id=spec.run_id)
            self.counts.reused += 1
            self._record(spec, res)
            return "finished"
        if "live" in states:
            self.watch[spec.run_id] = spec
            self.counts.elsewhere = len(self.watch)
            return "live"
        return "todo"

    def submit(self, spec: RunSpec) -> None:
        task = task_of(spec, self.store, self.ex.return_files)
        task.update(self.lean)
        self.inflight[self.ex.submit(task)] = spec
        self.counts.running = len(self.inflight)

    def window(self) -> int:
        """How many runs are submitted at a time: enough to keep every worker busy (and the next
        ones queued), few enough that waiting on them costs nothing (waiting on every run of a
        10 000-run study at each result is quadratic)."""
        return max(16, 4 * int(getattr(self.ex, "jobs", 1) or 1))

    def fill(self) -> None:
        """Submit queued runs up to :meth:`window` in flight (none once stopping)."""
        if self.stopping is not None:
            self.queue.clear()
            return
        n = self.window() if self.queue else 0
        while self.queue and len(self.inflight) < n:
            self.submit(self.queue.popleft())

    def _record(self, spec: RunSpec, res: dict) -> None:
        st = res.get("status")
        if st not in FINISHED:
            return
        key = self.key_of(spec)
        if self.dataset is not None:
            from .store import environmental

            if environmental(res):                  # not committed: a resume runs it again
                self.retry[spec.run_id] = str(res.get("message", ""))
                return
            if key in self.rows:                    # committed already (a cancel that finished)
                return
        if key not in self.rows:
            setattr(self.counts, st, getattr(self.counts, st) + 1)
        self.rows[key] = self.row_of(spec, res)
        if self.dataset is not None:
            self.dataset.add(dict(self.rows[key]), res.get("series"), spec.config)
        self.order.setdefault(key, float(spec.index))
        self._dirty = True

    def record(self, spec: RunSpec, res: dict) -> None:
        """Record a result obtained otherwise (e.g. a run shared by two trials)."""
        self._record(spec, res)

    def flush(self, force: bool = False) -> None:
        if self.dataset is not None:                # a batch at a time: its parts, then the description
            if self.dataset.due() or (force and (self.dataset.pending or self._dirty or force)):
                self.dataset.commit()
                rows = [self.rows[k] for k in sorted(self.rows, key=lambda k: self.order[k])]
                self.write_cb(rows, self.counts)
                self._dirty = False
            return
        if (self._dirty or force) and (force or time.monotonic() - self._last_write >= self.min_write_s):
            rows = [self.rows[k] for k in sorted(self.rows, key=lambda k: self.order[k])]
            self.write_cb(rows, self.counts)
            self._dirty = False
            self._last_write = time.monotonic()

    def poll(self, timeout: float = 0.2) -> list[tuple[RunSpec, dict]]:
        """Wait up to ``timeout`` for runs to end; record the finished ones; returns every ended
        run's (spec, result), finished or not (interrupted, failed without a folder)."""
        out = []
        if not self.inflight and not self.started:
            time.sleep(timeout)
            ready = []
        else:
            ready = self.ex.wait(self.inflight.keys(), timeout)
        for h in ready:
            spec = self.inflight.pop(h)
            res = self.ex.result(h, spec)
            if res.get("files") is not None:
                folder = write_returned(self.store, res.get("name") or spec.name, spec.run_id, res.pop("files"))
                res["folder"] = str(folder)
            if res.get("status") == "cancelled" and self.dataset is None:   # cancelled here, but it may have run to the end there
                att, _ = self.store.finished(spec.name, spec.run_id, self.stale_after)
                if att is not None:
                    res = {**result_from_attempt(att, self.store), "index": spec.index, "run_id": spec.run_id}
            self._record(spec, res)
            self.on_event("ended", spec, res)
            out.append((spec, res))
        if self.watch and time.monotonic() - self._last_watch >= 1.0:
            self._last_watch = time.monotonic()
            for rid, spec in list(self.watch.items()):
                att, states = self.store.finished(spec.name, spec.run_id, self.stale_after)
                if att is not None:
                    del self.watch[rid]
                    res = result_from_attempt(att, self.store)
                    res.update(index=spec.index, run_id=spec.run_id)
                    self._record(spec, res)
                    out.append((spec, res))
                elif "live" not in states:
                    del self.watch[rid]          # it went stale: run it here
                    if self.stopping is None:
                        self.submit(spec)
        self.counts.running = len(self.inflight)
        self.counts.elsewhere = len(self.watch)
        self.flush()
        return out

    def stop(self, reason: str, timeout: float = 60.0) -> None:
        """Start no more runs, stop the running ones at their next chunk, keep what finished."""
        self.stopping = reason
        self.watch.clear()
        self.queue.clear()
        if not self.started:
            self.flush(force=True)
            return
        self.ex.interrupt()
        pending = dict(self.inflight)
        self.ex.cancel(list(self.inflight))
        t0 = time.monotonic()
        while self.inflight and time.monotonic() - t0 < timeout:
            try:
                self.poll(0.2)
            except WorkerDied:
                break
        # a run cancelled as it started may have finished meanwhile: its folder says so
        for spec in pending.values() if self.dataset is None else ():   # (a dataset run leaves no folder)
            if self.key_of(spec) not in self.rows:
                att, _ = self.store.finished(spec.name, spec.run_id, self.stale_after)
                if att is not None:
                    self._record(spec, {**result_from_attempt(att, self.store), "index": spec.index,
                                        "run_id": spec.run_id})
        self.counts.running = len(self.inflight)
        self.flush(force=True)

    # -- the whole list

    def run_all(self, specs: list[RunSpec], stop=None, progress=None) -> Outcome:
        """Run every spec not finished yet, honouring ``stop()`` (a reason string) and the failure policy."""
        self.counts.total = len(specs)
        todo = [s for s in specs if self.lookup(s) == "todo"]
        self._pending_specs = todo + list(self.watch.values())
        self.queue.extend(todo)
        self.fill()                      # the runs start first; the table is written while they run
        self.flush(force=True)
        outcome = Outcome("complete")
        try:
            while self.inflight or self.watch or self.queue:
                why = stop() if stop is not None else None
                if why:
                    self.stop(why)
                    outcome = Outcome("interrupted", why)
                    break
                ended = self.poll(0.2)
                self.fill()
                if progress is not None:
                    progress(self.counts)
                if self.fail_fast:
                    bad = next(((s, r) for s, r in ended if r.get("status") in ("failed", "diverged")), None)
                    if bad is not None:
                        self.stop("fail-fast")
                        outcome = Outcome("fail-fast", f"run {bad[0].run_id} {bad[1]['status']}: {bad[1].get('message', '')}")
                        break
        except WorkerDied as ex:
            if self.started:
                self.ex.cancel(list(self.inflight))
            self.inflight.clear()
            self.queue.clear()
            outcome = Outcome("worker-died", str(ex))
        self.counts.running = len(self.inflight)
        self.flush(force=True)
        outcome.counts = self.counts
        return outcome

    def close(self) -> None:
        if self._ex is not None:
            self._ex.close()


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
               kernel_wall_s=res.get("kernel_wall_s"),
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


def make_executor(jobs: int | None, dask: str | None, files: str = "shared", ready=None):
    """A function of the specs to run that makes the executor of the options: a LocalPool
    (``jobs`` workers, default the cores, at most one per run) or a DaskPool (``ready``: one
    connected already)."""
    def make(specs: list[RunSpec]):
        if ready is not None:
            return ready
        if dask:
            return DaskPool(dask, jobs or (os.cpu_count() or 1), files)
        warm_configs: dict[str, str] = {}
        for s in specs:
            warm_configs.setdefault(s.mode, s.config)
        n = jobs or (os.cpu_count() or 1)
        return LocalPool(max(1, min(n, len(specs))) if specs else n, warm_configs)
    return make


def info_common(kind: str, name: str, counts: Counts, state: str, executor, extra: dict) -> dict:
    """The description fields every study folder has."""
    import platform

    from ..runs.provenance import git_commit, package_versions

    return {"kind": kind, "format": 1, "name": name, **extra,
            "state": state, "progress": counts.as_dict(), "updated_utc": now_utc(),
            "host": platform.node(), "pid": os.getpid(),
            "executor": executor.describe() if executor is not None else None,
            "versions": {**package_versions(), "git_commit": git_commit()}}


__all__ = ["Campaign", "Counts", "DaskPool", "LocalPool", "Outcome", "Signals", "WorkerDied", "base_row", "frame",
           "info_common", "make_executor", "state_of", "task_of", "typed_column"]
