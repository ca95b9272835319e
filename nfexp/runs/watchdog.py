"""A run's watchdog: the record of a run whose process died without writing it says so.

A run's process can die where no Python code of it runs any more: SIGKILL (the out-of-memory
killer, ``kill -9``) or an abort inside native code (pyarrow's ``std::bad_alloc`` or glibc's
"cannot allocate memory for thread-local data" under a memory cap, ``ulimit -v``).  Its
``run.json`` would say ``running`` for ever.  So each run starts a small separate process
(``python -I -S``: no site, no nfexp, a few MB) holding the read end of a pipe whose write end only
the run holds.  When the run ends normally it writes its record and closes the pipe; the watchdog
then finds the record finished and exits.  When the run's process dies, the pipe closes too; the
watchdog waits until the process is gone (or a zombie), and if ``run.json`` still says ``running``
with that pid it rewrites it (atomically: tmp, fsync, rename) as ``failed`` with the reason.

The watchdog ignores SIGINT, SIGTERM and SIGHUP (a Ctrl-C reaches the whole process group: the
run handles it and writes its record; the watchdog must outlive it).  A SIGKILL of the whole group
(or a power cut) kills both: the record then stays ``running`` and is told stale by a later
command (:func:`nfexp.runs.folder.stale_reason`).  If the watchdog cannot be started (no memory
for a process), the run goes on without it.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

#: what the rewritten record's message says (a study's resume retries such a run: see
#: nfexp.studies.store.ENVIRONMENTAL)
DIED = "the run's process died without writing its status"

_CODE = r'''
import json, os, signal, sys, time
for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
    signal.signal(s, signal.SIG_IGN)
path, pid, fd, died = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
try:
    while os.read(fd, 4096):
        pass
except OSError:
    pass

def gone():
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except OSError:
        pass
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:
        return False
    return not os.path.isdir("/proc/self")   # no /proc: assume alive unless kill says otherwise

deadline = time.monotonic() + 5.0
while not gone():
    if time.monotonic() > deadline:
        sys.exit(0)                  # the process lives on: it closed the pipe itself
    time.sleep(0.05)
try:
    with open(path) as f:
        rec = json.load(f)
except Exception:
    sys.exit(0)
if rec.get("status") != "running" or rec.get("pid") != pid:
    sys.exit(0)
parts = os.path.join(os.path.dirname(path), "timeseries.parquet.parts")
kept = ("the rows of its completed parts are kept (timeseries.parquet.parts)" if os.path.isdir(parts)
        else "no rows had been written")
rec["status"] = "failed"
rec["message"] = (f"{died} (pid {pid}): killed (SIGKILL, the out-of-memory killer) or aborted in native "
                  f"code (e.g. out of memory under a memory cap); {kept}")
rec["finished_utc"] = time.strftime("%Y-%m-%dT%H:%M:%S+00:00", time.gmtime())
tmp = path + ".watchdog"
try:
    with open(tmp, "w") as f:
        json.dump(rec, f, indent=2)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
except OSError:                      # a full disk, a folder removed: the record stays as it was
    try:
        os.unlink(tmp)
    except OSError:
        pass
'''


_pending: list = []          # watchdogs released but maybe not exited yet (reaped at the next start)


def _reap() -> None:
    _pending[:] = [p for p in _pending if p.poll() is None]


class Watchdog:
    """The run's side of the watchdog: :meth:`release` once the final record is written."""

    def __init__(self, fd: int | None, proc):
        self._fd, self._proc = fd, proc

    def release(self) -> None:
        if self._fd is not None:
            try:
                os.close(self._fd)
            except OSError:
                pass
            self._fd = None
        if self._proc is not None:   # not waited for: it exits by itself once it has read the record
            _pending.append(self._proc)
            self._proc = None

    def __del__(self):
        self.release()


def start(run_json: Path) -> Watchdog:
    """Start the watchdog of the run whose record is ``run_json`` (this process's run)."""
    _reap()
    try:
        r, w = os.pipe()
    except OSError:
        return Watchdog(None, None)
    try:
        proc = subprocess.Popen([sys.executable, "-I", "-S", "-c", _CODE, str(Path(run_json).resolve()),
                                 str(os.getpid()), str(r), DIED], pass_fds=(r,), stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except (OSError, MemoryError, ValueError):
        os.close(r)
        os.close(w)
        return Watchdog(None, None)
    os.close(r)
    return Watchdog(w, proc)
