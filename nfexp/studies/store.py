"""A study's folder: its description (JSON), its table (Parquet), its run folders and its lock.

::

    <folder>/sweep.json | study.json     definition, versions, progress (rewritten atomically)
    <folder>/summary.parquet | study.parquet
                                          one row per finished run (rewritten atomically)
    <folder>/runs/<name>/<run id>[-k]/    the run folders, as nfexp run makes them (attempt k >= 2
                                          when an earlier attempt was interrupted or went stale)
    <folder>/.lock                        held (flock) by the process running the study
    <folder>/summary/, timeseries/, configs/
                                          instead of summary.parquet and runs/, a sweep of keep summary
                                          or decimated: one dataset written in batches
                                          (:mod:`nfexp.studies.dataset`; its committed summary parts
                                          are the truth there, :meth:`StudyFolder.read_table` reads them)

The run folders are the truth: a run is *finished* when one of its attempts' ``run.json`` says
``ok``, ``diverged`` or ``failed`` (it is never recomputed); ``interrupted`` means it must be run
again, in a fresh attempt folder (nothing is overwritten).  ``running`` is *live* while the process
that writes it exists (same host: its pid is alive and started before the run; another host: the
run started less than ``stale_after`` seconds ago, default one hour) and *stale* otherwise (killed:
run it again).  The table is rebuilt from the finished runs, so each appears exactly once.
"""
from __future__ import annotations

import errno
import fcntl
import functools
import json
import os
import platform
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from ..metricdefs import KERNEL_WALL
from ..runs.files import write_bytes, write_json
from .worker import attempt_of

FINISHED = ("ok", "diverged", "failed")
#: seconds after which a run another host says is running is taken as stale
STALE_AFTER = 3600.0

KINDS = {"sweep": ("sweep.json", "summary.parquet"), "tune": ("sweep.json", "summary.parquet"),
         "study": ("study.json", "study.parquet")}


class Busy(Exception):
    """The folder is being run by another process."""


def now_utc() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class DamagedFile(ValueError):
    """A study folder's file cannot be read (truncated, foreign); the message says the way out."""


def _read_json(p: Path) -> dict | None:
    try:
        obj = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    return obj if isinstance(obj, dict) else None


def _proc_state(pid: int) -> str | None:
    """The state letter of process ``pid`` (R, S, Z for a zombie, ...) from /proc; None if unknown."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return None


def _proc_start(pid: int) -> float | None:
    """The start time of process ``pid`` (seconds since the epoch), from /proc; None if unknown."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        ticks = int(stat.rsplit(")", 1)[1].split()[19])
        btime = next(int(ln.split()[1]) for ln in Path("/proc/stat").read_text().splitlines() if ln.startswith("btime"))
        return btime + ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, StopIteration):
        return None


def pid_alive(pid: int, started_utc: str | None = None) -> bool:
    """Whether ``pid`` runs on this host and is the process that started at ``started_utc``
    (a zombie is dead; a process started later is another one that reused the pid)."""
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    except (OSError, ValueError, TypeError):
        return False
    if _proc_state(int(pid)) in ("Z", "X"):        # killed, not yet reaped
        return False
    if started_utc:
        start = _proc_start(int(pid))
        try:
            t = datetime.fromisoformat(started_utc).timestamp()
        except ValueError:
            return True
        if start is not None and start > t + 2.0:
            return False
    return True


@dataclass
class Attempt:
    folder: Path
    k: int
    record: dict | None

    @property
    def status(self) -> str:
        return str((self.record or {}).get("status", "incomplete"))


#: what a failed run's message says when it failed for its surroundings, not for its input (a resume
#: retries these: a full disk, memory, a killed worker)
ENVIRONMENTAL = ("No space left on device", "[Errno 28]", "Disk quota exceeded", "[Errno 122]", "MemoryError",
                 "Cannot allocate memory", "[Errno 12]", "KilledWorker", "worker died", "BrokenProcessPool",
                 "process died without writing its status")


def environmental(record: dict | None) -> bool:
    """A failed run's record that blames its surroundings (see :data:`ENVIRONMENTAL`)."""
    rec = record or {}
    return rec.get("status") == "failed" and any(w in str(rec.get("message", "")) for w in ENVIRONMENTAL)


def state_of(att: Attempt, stale_after: float = STALE_AFTER, retry_failed: bool = False) -> str:
    """finished | live | stale | interrupted | retry (failed for its surroundings: a full disk,
    memory, a killed worker; with ``retry_failed`` every failed run) | incomplete (a folder without
    its record)."""
    st = att.status
    if st == "failed" and (retry_failed or environmental(att.record)):
        return "retry"
    if st in FINISHED:
        return "finished"
    if st == "interrupted":
        return "interrupted"
    if st != "running":
        return "incomplete"
    rec = att.record or {}
    if rec.get("host") == platform.node():
        return "live" if pid_alive(rec.get("pid", -1), rec.get("started_utc")) else "stale"
    try:
        t0 = datetime.fromisoformat(str(rec.get("started_utc"))).timestamp()
    except ValueError:
        t0 = 0.0
    try:
        t0 = max(t0, max(p.stat().st_mtime for p in att.folder.iterdir()))
    except (OSError, ValueError):
        pass
    return "live" if time.time() - t0 < stale_after else "stale"


class StudyFolder:
    """The folder of a sweep, tuning or disturbance study."""

    def __init__(self, path: Path, kind: str):
        self.path = Path(path)
        self.kind = kind
        jname, tname = KINDS[kind]
        self.info_path = self.path / jname
        self.table_path = self.path / tname
        self.runs_dir = self.path / "runs"
        self._lock = None

    @functools.cached_property
    def runs_dir_resolved(self) -> str:
        """:attr:`runs_dir` as an absolute path, resolved once (a system call per path component),
        for the workers' tasks."""
        return str(self.runs_dir.resolve())

    # -- lock

    def lock(self) -> None:
        """Create the folder and hold its lock; :class:`Busy` if another process holds it."""
        self.path.mkdir(parents=True, exist_ok=True)
        f = open(self.path / ".lock", "a+")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as ex:
            f.close()
            if ex.errno in (errno.EAGAIN, errno.EACCES):
                holder = _read_json(self.info_path) or {}
                raise Busy(f"{self.path}: being run by another process (pid {holder.get('pid', '?')} on "
                           f"{holder.get('host', '?')}); see nfexp sweep --status {self.path}") from None
            raise
        self._lock = f

    def unlock(self) -> None:
        if self._lock is not None:
            try:
                fcntl.flock(self._lock, fcntl.LOCK_UN)
            finally:
                self._lock.close()
                self._lock = None

    def is_busy(self) -> bool:
        """Whether a process holds the lock now (for --status)."""
        p = self.path / ".lock"
        if not p.exists():
            return False
        with open(p, "a+") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except OSError:
                return True
            fcntl.flock(f, fcntl.LOCK_UN)
        return False

    # -- description

    def info(self) -> dict | None:
        return _read_json(self.info_path)

    def write_info(self, info: dict) -> None:
        write_json(self.info_path, info)

    def other_content(self) -> list[str]:
        """What the folder holds besides a study (a non-empty folder that is not one is refused)."""
        if not self.path.exists():
            return []
        if not self.path.is_dir():
            return [self.path.name]
        return sorted(p.name for p in self.path.iterdir() if p.name != ".lock")

    # -- runs

    def attempts(self, name: str, run_id: str) -> list[Attempt]:
        parent = self.runs_dir / name
        try:
            names = os.listdir(parent)
        except (FileNotFoundError, NotADirectoryError):
            return []
        out = []
        for n in names:
            k = attempt_of(n, run_id)
            if k is not None:
                out.append(Attempt(parent / n, k, _read_json(parent / n / "run.json")))
        return sorted(out, key=lambda a: a.k)

    def finished(self, name: str, run_id: str, stale_after: float = STALE_AFTER,
                 retry_failed: bool = False) -> tuple[Attempt | None, list[str]]:
        """The finished attempt of a run (the last one if several), and the states of the others
        (``retry_failed``: a failed attempt is not taken as finished, so the run is done again)."""
        atts = self.attempts(name, run_id)
        states = [state_of(a, stale_after, retry_failed) for a in atts]
        done = [a for a, s in zip(atts, states) if s == "finished"]
        return (done[-1] if done else None), states

    def rel(self, folder: Path) -> str:
        try:
            return str(Path(folder).resolve().relative_to(self.path.resolve()))
        except ValueError:
            return str(folder)

    # -- the table

    def write_table(self, df) -> None:
        """Write the table atomically (Parquet to memory, then tmp + fsync + rename)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        sink = pa.BufferOutputStream()
        pq.write_table(pa.Table.from_pandas(df, preserve_index=False), sink)
        write_bytes(self.table_path, sink.getvalue().to_pybytes())

    def read_table(self):
        import pandas as pd

        # keep: summary | decimated: the dataset's batches (a tuning study's table is its trials, each naming its run)
        if (self.path / "summary").is_dir() and self.kind != "tune":
            from .dataset import read_summary

            try:
                return read_summary(self.path)
            except Exception as ex:  # noqa: BLE001 - a damaged part
                why = f"{type(ex).__name__}: {ex}".replace("\n", " ")
                raise DamagedFile(f"{self.path / 'summary'}: a part is not readable Parquet ({why})") from None
        if not self.table_path.exists():
            return pd.DataFrame()
        try:
            return pd.read_parquet(self.table_path)
        except Exception as ex:  # noqa: BLE001 - pyarrow raises several types for a damaged file
            why = f"{type(ex).__name__}: {ex}".replace("\n", " ")
            how = (f"nfexp sweep --resume {self.path}" if self.kind == "sweep" else "the same command again")
            raise DamagedFile(f"{self.table_path}: not a readable Parquet file ({why}); the run folders are kept: "
                              f"resume with {how} to write it again from them") from None


def result_from_attempt(att: Attempt, store: StudyFolder) -> dict:
    """A finished run's result (as a worker returns it) from its folder's files."""
    rec = att.record or {}
    metrics = _read_json(att.folder / "metrics.json") or {}
    metrics.pop("nulls", None)
    return {"run_id": None, "status": rec.get("status"), "message": rec.get("message", ""),
            "metrics": metrics, "wall_s": rec.get("wall_s"), KERNEL_WALL: metrics.get("wall_s"),
            "folder": str(att.folder), "host": rec.get("host"), "pid": rec.get("pid")}


def write_returned(store: StudyFolder, name: str, run_id: str, files: dict) -> Path:
    """Write a run folder a worker sent back (results returned to the client): each file
    atomically, run.json last, in the first free attempt folder."""
    from .worker import attempt_name, next_attempt

    parent = store.runs_dir / name
    parent.mkdir(parents=True, exist_ok=True)
    for _ in range(1000):
        folder = parent / attempt_name(run_id, next_attempt(parent, run_id))
        try:
            folder.mkdir()
            break
        except FileExistsError:
            continue
    for fname, data in sorted(files.items(), key=lambda kv: kv[0] == "run.json"):
        parts = fname.split("/")
        if len(parts) > 2 or any(q in ("", ".", "..") or "\\" in q for q in parts):
            continue                 # a file and a file in a sub-folder (a run's kept parts), nothing else
        if len(parts) == 2:
            (folder / parts[0]).mkdir(exist_ok=True)
        write_bytes(folder.joinpath(*parts), data)
    return folder
