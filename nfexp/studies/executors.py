"""The executors that run a study's planned runs: a local process pool and Dask.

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

Workers return metrics and the record, never the tables (:mod:`.campaign` writes those).
"""
from __future__ import annotations

import os
import signal
import time
import uuid

from ..metricdefs import KERNEL_WALL
from .plan import RunSpec
from .store import StudyFolder


def task_of(spec: RunSpec, store: StudyFolder, return_files: bool = False) -> dict:
    return {"index": spec.index, "run_id": spec.run_id, "config": spec.config, "mode": spec.mode,
            "runs_dir": store.runs_dir_resolved, "return_files": return_files, "lean": spec.lean}


def _failed(spec: RunSpec, message: str) -> dict:
    return {"index": spec.index, "run_id": spec.run_id, "status": "failed", "message": message, "metrics": {},
            "wall_s": None, KERNEL_WALL: None, "folder": None}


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

        task = {k: v for k, v in task.items() if k != "lean"}    # (a worker may run another nfexp: it packs)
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


__all__ = ["DaskPool", "LocalPool", "WorkerDied", "dask_problem", "make_executor", "task_of"]
