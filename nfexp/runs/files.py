"""Files that are either complete or absent under their final names.

Every file of a run folder is written under a temporary name (``<name>.partial``), flushed,
fsynced and renamed; a reader (or a crash, a SIGKILL, a full disk) never leaves a half-written file
under a final name.  JSON is written strictly (no NaN or Infinity: non-finite numbers become null).
"""
from __future__ import annotations

import errno
import json
import math
import os
import shutil
import stat
from pathlib import Path

import numpy as np

PARTIAL = ".partial"


def output_problem(path) -> str | None:
    """Why ``path`` cannot be a file that nfexp writes under a temporary name and renames into
    place, or None.  The target must be absent or a regular file: renaming onto a device, a fifo,
    a socket or a folder would replace (destroy) it.  Also refused: an empty path, a name that is
    not a file name, a name or path too long for the system (with the temporary suffix)."""
    text = str(path)
    if text == "":
        return "an empty path (give a file name)"
    p = Path(text)
    if p.name in ("", ".", "..") or text.endswith(os.sep):
        return "not a file name"
    if len(os.fsencode(p.name)) + len(PARTIAL) > 255:
        return f"the file name is too long ({len(os.fsencode(p.name))} bytes; at most {255 - len(PARTIAL)})"
    if len(os.fsencode(os.path.abspath(text))) + len(PARTIAL) >= 4096:
        return "the path is too long (4096 bytes at most)"
    try:
        st = os.stat(p)
    except FileNotFoundError:
        if os.path.islink(p):
            return "a dangling symbolic link (not replaced)"
        return None
    except OSError as ex:
        return f"cannot be checked ({ex.strerror or ex})"
    if stat.S_ISDIR(st.st_mode):
        return "is a folder (give a file name)"
    if not stat.S_ISREG(st.st_mode):
        return "not a regular file (a device, fifo or socket is never replaced)"
    return None


#: room left under a results folder for ``<name>/<run id>/<file>.partial`` (name <= 100 characters)
RUN_PATH_ROOM = 200


def base_problem(base) -> str | None:
    """Why runs cannot be written under the results folder ``base`` (None if they can); creates
    nothing.  Refused: an empty path, a folder name over 255 bytes, a path that leaves no room for
    the run's files within 4096 bytes, a path under a file, a folder that is not writable."""
    text = str(base)
    if text == "":
        return "an empty path"
    p = Path(text)
    long = [part for part in p.parts if len(os.fsencode(part)) > 255]
    if long:
        return f"a folder name is too long ({len(os.fsencode(long[0]))} bytes; at most 255)"
    if len(os.fsencode(os.path.abspath(text))) + RUN_PATH_ROOM >= 4096:
        return f"the path is too long (at most {4096 - RUN_PATH_ROOM} bytes, for the run's files under it)"
    probe = p
    try:
        while not probe.exists():
            if probe.parent == probe:
                return "no existing parent folder"
            probe = probe.parent
    except OSError as ex:
        return f"{probe} cannot be checked ({ex.strerror or ex})"
    if not probe.is_dir():
        return f"{probe} is not a folder" if probe != p else "not a folder"
    if not os.access(probe, os.W_OK | os.X_OK):
        return f"{probe} is not writable"
    return None


def check_output(path) -> None:
    """Raise ``OSError`` (EINVAL) naming the problem when :func:`output_problem` finds one."""
    why = output_problem(path)
    if why:
        raise OSError(errno.EINVAL, why, str(path))


def fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def finish(tmp: Path, final: Path) -> None:
    """fsync ``tmp``, rename it to ``final`` and fsync the folder."""
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, final)
    fsync_dir(final.parent)


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary name, fsync, rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + PARTIAL)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        _unlink(tmp)
        raise
    fsync_dir(path.parent)


def write_text(path: Path, text: str) -> None:
    write_bytes(path, text.encode())


def jsonable(obj, nulls: dict | None = None, where: str = ""):
    """``obj`` with every non-finite float replaced by None (noted in ``nulls`` by its path)."""
    if isinstance(obj, dict):
        return {k: jsonable(v, nulls, f"{where}.{k}" if where else str(k)) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v, nulls, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if not math.isfinite(v):
            if nulls is not None:
                nulls.setdefault(where, f"non-finite ({v!r})")
            return None
        return v
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_json(path: Path, obj: dict) -> None:
    """Strict JSON, atomically; non-finite numbers are null and listed under ``"nulls"`` with why."""
    nulls: dict = dict(obj.get("nulls") or {})
    clean = jsonable({k: v for k, v in obj.items() if k != "nulls"}, nulls)
    if nulls:
        clean["nulls"] = nulls
    write_text(path, json.dumps(clean, indent=2, allow_nan=False, default=str) + "\n")


def _unlink(p: Path) -> None:
    try:
        os.unlink(p)
    except OSError:
        pass


#: a row group is also written when its oldest buffered row is this old (wall time; the default of
#: ``output.flush_seconds``): after a SIGKILL the rows up to the last few seconds are on disk,
#: whatever the run's speed
FLUSH_SECONDS = 5.0
#: a row group has at least this many rows whatever the table's width (memory permitting:
#: :data:`MAX_GROUP_BYTES`).  Each part is a Parquet file whose footer holds about 160 bytes a
#: column whatever its rows (16 MB for a 99 001-column rule base, measured), and writing and reading
#: it costs about 55 us a column: with groups bounded by bytes alone a 99 001-column table had
#: 21-row parts (16 MB of data, 16 MB of footer, ~5 s each) and a 0.3 s run took 175 s instead
#: of 18 s (benchmarks/bench_wide.py: the writer alone, 300 rows, 160 s / 389 s at 21 rows a
#: group, 85 s at 128, 50 s / 44 s at 169, two sessions on a loaded machine).  256, within MAX_GROUP_BYTES: 169 rows of that table.
MIN_GROUP_ROWS = 256
#: ... but a row group never holds more than this (a table wider than 131 072 columns gets fewer rows)
MAX_GROUP_BYTES = 128 * 2 ** 20
#: a table at least this wide is flushed by time (FLUSH_SECONDS) only once it holds MIN_GROUP_ROWS
#: rows (a part of it costs seconds: flushed every few seconds, a slow wide run would write
#: nothing but footers); a narrower one is flushed by time whatever its rows
WIDE_COLUMNS = 10_000

PARTS = ".parts"

#: a table of several parts up to this size is joined into one file at the end (at most about half a
#: second of work); a larger one stays a folder of its parts (joining would write it all again)
JOIN_BYTES = 16 * 2 ** 20


class ParquetStream:
    """Rows of float64 columns streamed to ``path`` in row groups, each committed as it is written.

    A row group is written when ``group_bytes`` are buffered (16 MB is 38 000 rows of the
    54-column signal table, 7 700 of the 271-column rule base) but never with fewer than
    ``min_rows`` rows (:data:`MIN_GROUP_ROWS`; a 99 001-column rule base, whose 16 MB would be
    21 rows, each part costing a footer of its width, gets 169), nor more than
    :data:`MAX_GROUP_BYTES` (128 MiB); or when its oldest row is ``flush_seconds`` old (``output.flush_seconds``,
    default :data:`FLUSH_SECONDS`; for a table of
    :data:`WIDE_COLUMNS` columns or more, once it holds ``min_rows`` rows).  Memory is bounded by a
    few groups whatever the width.  Each row group is written by one background thread while the
    caller goes on (the compiled loops release the GIL, so the two overlap) as a complete Parquet
    file ``<path>.parts/part-NNNNN.parquet`` (temporary name, fsync, rename): whatever happens to
    the process, the rows of every finished part are readable (``pandas.read_parquet`` of the
    folder).  At most one group is in flight; an error in it is raised at the next write or close.

    :meth:`close` gives the final name: one part is renamed to ``path`` (a file); several parts of
    at most :data:`JOIN_BYTES` in all are joined into one file (copied into ``<path>.partial``,
    checked, fsynced, renamed); a larger table keeps its parts: the folder is renamed to ``path``,
    a Parquet dataset (joining would write every row a second time: 2x the writing cost, measured).
    Either way what is under the final name is complete.  If that cannot be done (a full disk, a second interrupt),
    :meth:`abandon` keeps what was written: the parts folder is renamed to ``path`` -- a Parquet
    dataset of the complete parts, which ``pandas.read_parquet(path)`` and ``pyarrow.parquet.read_table``
    read as the file would be; only rows never completely written are lost.
    """

    def __init__(self, path: Path, columns: list[str], group_bytes: int = 16 * 2 ** 20,
                 min_rows: int | None = None, max_bytes: int | None = None, flush_seconds: float = FLUSH_SECONDS):
        import pyarrow as pa

        self.path = Path(path)
        self.tmp = self.path.with_name(self.path.name + PARTIAL)
        self.parts = self.path.with_name(self.path.name + PARTS)
        self.columns = list(columns)
        self.schema = pa.schema([(c, pa.float64()) for c in self.columns])
        min_rows = MIN_GROUP_ROWS if min_rows is None else min_rows
        max_bytes = MAX_GROUP_BYTES if max_bytes is None else max_bytes
        row_bytes = 8 * max(1, len(self.columns))
        self.group_rows = max(1, min(max(int(group_bytes) // row_bytes, int(min_rows)), int(max_bytes) // row_bytes))
        self.time_rows = min(self.group_rows, int(min_rows)) if len(self.columns) >= WIDE_COLUMNS else 1
        self.flush_seconds = float(flush_seconds)
        self._buf: list[np.ndarray] = []
        self._n_buf = 0
        self._t_buf = 0.0              # wall time of the oldest buffered row
        self.rows = 0
        self.written = 0               # rows in finished parts
        self.n_parts = 0
        self.broken = False            # a write failed: the stream is never joined into one file
        self.closed = False            # joined: the final file is complete
        self._pool = None
        self._pending = None

    def write(self, rows: np.ndarray) -> None:
        import time

        n = rows.shape[0]
        i = 0
        while i < n:                     # row groups bounded by bytes, whatever the chunk's size
            if not self._buf:
                self._t_buf = time.monotonic()
            take = min(n - i, self.group_rows - self._n_buf)
            self._buf.append(np.ascontiguousarray(rows[i:i + take]))
            self._n_buf += take
            self.rows += take
            i += take
            if self._n_buf >= self.group_rows:
                self.flush()
        if self._n_buf >= self.time_rows and time.monotonic() - self._t_buf >= self.flush_seconds:
            self.flush()

    def _wait(self) -> None:
        """Wait for the row group in flight; raise its error."""
        if self._pending is not None:
            pending, self._pending = self._pending, None
            try:
                pending.result()
            except BaseException:
                self.broken = True
                raise

    def _write_part(self, columns: np.ndarray, k: int) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        final = self.parts / f"part-{k:05d}.parquet"
        tmp = self.parts / f".part-{k:05d}.parquet{PARTIAL}"      # hidden: a dataset reader skips it
        try:
            # (typed: pa.array infers an untyped array's type value by value, 70x as slow)
            table = pa.Table.from_arrays([pa.array(c, type=f.type) for c, f in zip(columns, self.schema)],
                                         schema=self.schema)
            # no dictionary (float samples do not repeat) and statistics of t only: a row group of a
            # wide table costs per column (about 60 us each), whatever its rows
            pq.write_table(table, tmp, use_dictionary=False, write_statistics=["t"] if "t" in self.columns else False)
            del table
            finish(tmp, final)
        except BaseException:
            _unlink(tmp)
            raise
        finally:
            pa.default_memory_pool().release_unused()     # memory stays bounded by the groups in flight
        self.written += columns.shape[1]

    def flush(self) -> None:
        if self.broken:
            raise OSError(f"{self.parts.name}: an earlier write failed")
        self._wait()
        try:
            if not self._buf:
                return
            block = np.concatenate(self._buf) if len(self._buf) > 1 else self._buf[0]
            self._buf, self._n_buf = [], 0
            columns = np.ascontiguousarray(block.T)          # one contiguous array a column: no copy in arrow
            if self.n_parts == 0:
                self.parts.mkdir(exist_ok=True)
            if self._pool is None:
                from concurrent.futures import ThreadPoolExecutor

                self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="parquet")
            self._pending = self._pool.submit(self._write_part, columns, self.n_parts)
            self.n_parts += 1
        except BaseException:
            self.broken = True
            raise

    def _shutdown(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def close(self) -> Path:
        """Write what is left, join the parts into one file under the final name; returns it."""
        import pyarrow.parquet as pq

        if self.closed:
            return self.path
        try:
            if self.rows == 0:
                self.parts.mkdir(exist_ok=True)
                self._write_part(np.empty((len(self.columns), 0)), 0)       # an empty table, with its columns
                self.n_parts = 1
            self.flush()
            self._wait()
        finally:
            self._shutdown()
        names = [self.parts / f"part-{k:05d}.parquet" for k in range(self.n_parts)]
        if len(names) > 1 and self.rows * 8 * len(self.columns) > JOIN_BYTES:
            try:                          # a large table stays the dataset of its parts: no second copy
                os.replace(self.parts, self.path)
                fsync_dir(self.path.parent)
            except BaseException:
                self.broken = True
                raise
            self.closed = True
            return self.path
        try:
            if len(names) == 1:
                os.replace(names[0], self.tmp)
            else:
                import pyarrow as pa

                with pq.ParquetWriter(self.tmp, self.schema, use_dictionary=False,
                                      write_statistics=["t"] if "t" in self.columns else False) as w:
                    held, n_held = [], 0             # small (time-flushed) parts joined into full row groups
                    for n in names:
                        f = pq.ParquetFile(n)
                        for g in range(f.num_row_groups):
                            t = f.read_row_group(g)
                            held.append(t)
                            n_held += t.num_rows
                            if n_held >= self.group_rows:
                                w.write_table(pa.concat_tables(held))
                                held, n_held = [], 0
                    if held:
                        w.write_table(pa.concat_tables(held))
            if pq.read_metadata(self.tmp).num_rows != self.rows:
                raise OSError(f"{self.tmp.name}: the file does not hold the rows written")
            finish(self.tmp, self.path)
        except BaseException:
            self.broken = True
            if len(names) == 1 and self.tmp.exists() and not names[0].exists():
                os.replace(self.tmp, names[0])          # put the only part back: abandon keeps it
            raise
        self.closed = True
        shutil.rmtree(self.parts, ignore_errors=True)
        return self.path

    def abandon(self) -> int:
        """Give up joining: keep every complete part as the dataset folder ``path`` (rows never
        completely written are lost); remove temporary files.  Nothing written is deleted.
        Returns the rows kept under ``path``."""
        try:
            self._wait()
        except BaseException:  # noqa: BLE001 - it failed: that is why we give up
            pass
        self._shutdown()
        if self.closed or self.path.exists():
            return self.rows if self.closed else 0          # already joined: the final file is complete
        _unlink(self.tmp)
        if not self.parts.is_dir():
            return 0
        for p in self.parts.glob(".part-*"):
            _unlink(p)
        if any(self.parts.glob("part-*.parquet")):
            os.replace(self.parts, self.path)
            fsync_dir(self.path.parent)
            return self.written
        try:
            self.parts.rmdir()
        except OSError:
            pass
        return 0
