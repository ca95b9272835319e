"""Running many planned runs: resume, failure policy, stop (the executors: :mod:`.executors`).

:class:`Campaign` is shared by sweeps, disturbance studies and tuning.  It looks each run up in the
study folder first (a finished run is never recomputed; one another process is still running is
watched until it ends or goes stale), sends the others to an executor, and records every finished
run as a row of the study's table, rewritten atomically as runs finish (at most every
``min_write_s``; the run folders themselves are written as they finish, so a crash loses nothing).

Workers return metrics and the record, never the tables.  With a dataset (``keep: summary |
decimated``) they run lean (:func:`nfexp.studies.worker.execute_lean`: no run folder) and return
the decimated rows too; the campaign commits them a batch at a time.
"""
from __future__ import annotations

import os
import time
from collections import deque
from dataclasses import dataclass, field

from .executors import WorkerDied, task_of
from .plan import RunSpec
from .store import FINISHED, STALE_AFTER, StudyFolder, now_utc, result_from_attempt, write_returned
from ..runs.stop import StopFlag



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
                 dataset=None, lean: dict | None = None, retry_failed: bool = False, row_of_committed=None):
        """``executor``: an executor, or a function of the specs to run that makes one (called
        only when a run has to be started: a finished study starts no pool).  ``dataset``: a
        :class:`nfexp.studies.dataset.Dataset` (``keep: summary | decimated``): the finished runs
        are its committed rows, a result goes into its batch (no run folder), and the table and
        description are written when a batch is committed; ``lean`` goes into every task (keep,
        decimate).  ``retry_failed``: a run found failed in the folder is run again
        (``--retry-failed``; by default only a run that failed for its surroundings is, see
        :data:`.store.ENVIRONMENTAL`; not with a dataset, whose rows are committed once).
        ``row_of_committed(spec, row)``: the table row of a spec whose run is committed in the
        dataset (default: the committed row itself; a tuning study makes its trial's row from it).
        A run is added to the dataset once, by run id, however many keys (trials) share it."""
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
        self.row_of_committed = row_of_committed or (lambda spec, row: row)
        self._added: set[str] = set()                  # run ids added to the dataset this session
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
            self.rows[key] = self.row_of_committed(spec, row)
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
        if (self.dataset is not None and spec.run_id and spec.run_id not in self.committed
                and spec.run_id not in self._added):        # (no run id: a config refused, no run)
            self._added.add(spec.run_id)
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


def info_common(kind: str, name: str, counts: Counts, state: str, executor, extra: dict) -> dict:
    """The description fields every study folder has."""
    import platform

    from ..runs.provenance import git_commit, package_versions

    return {"kind": kind, "format": 1, "name": name, **extra,
            "state": state, "progress": counts.as_dict(), "updated_utc": now_utc(),
            "host": platform.node(), "pid": os.getpid(),
            "executor": executor.describe() if executor is not None else None,
            "versions": {**package_versions(), "git_commit": git_commit()}}


__all__ = ["Campaign", "Counts", "Outcome", "Signals", "info_common"]
