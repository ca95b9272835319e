"""A content-addressed cache of the FMUs' compiled binaries, so that exporting the same model again
(the same sources, generated headers, compiler and flags) copies the binary instead of compiling it.

An export compiles up to four binaries (gcc for this machine, zig for Windows and both macOS), about
1 s of CPU each; ``nfexp cosim`` builds its two FMUs at every call.  The key of a binary is the
sha256 of everything that decides its bytes:

* every file of the build's ``sources/`` folder (the C files, the headers, the generated
  ``config.h`` and ``nfexp_layout.h``), by name and content;
* fmpy's FMI headers (the ``-isystem`` folder), by name and content;
* the compile command with the build's own folders written as placeholders (the compiler's path,
  the flags, the target, the output's file name stay), and the compiler's own ``--version``
  (``zig version``) output;
* the environment variables gcc and clang read include paths from (``CPATH``, ``C_INCLUDE_PATH``,
  ``LIBRARY_PATH``).

Sound because a build's binary depends on nothing else: an export is byte-reproducible whatever
folder it is built in (tests/test_fmu_portable.py).  What the key does not see is the C library's
and the system's headers: after upgrading those without upgrading the compiler, clear the cache
(delete the folder) or set ``NFEXP_FMU_CACHE=off``.  ccache would do the same job but is not on
PyPI, hashes the temporary build folder's paths unless configured, and does not know zig.

Where: ``NFEXP_FMU_CACHE`` (a folder, or ``off``/``0`` for none), else
``$XDG_CACHE_HOME/nfexp/fmu-binaries``, else ``~/.cache/nfexp/fmu-binaries``.  Its size is kept
under ``NFEXP_FMU_CACHE_MB`` megabytes (default :data:`DEFAULT_MB`) by deleting the least recently
used binaries after each store.  An entry is written to a temporary name and renamed, so parallel
exports (a sweep's workers, xdist) never see half a binary; a cache that cannot be read or written
is passed over silently (the build compiles as without one).
"""
from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import time
from pathlib import Path

#: the cache's size bound when NFEXP_FMU_CACHE_MB is not set, in megabytes (a binary is 60-150 kB)
DEFAULT_MB = 256
#: bumped when the key's definition changes, so that old entries are never taken
KEY_VERSION = b"nfexp-fmu-binary-1"
#: environment variables the C compilers read include or library paths from
COMPILER_ENV = ("CPATH", "C_INCLUDE_PATH", "LIBRARY_PATH")


def cache_dir() -> Path | None:
    """The cache folder, or None when ``NFEXP_FMU_CACHE`` is ``off``/``0``/``no``/``false``."""
    env = os.environ.get("NFEXP_FMU_CACHE", "")
    if env.strip().lower() in ("off", "0", "no", "false", "none"):
        return None
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "nfexp" / "fmu-binaries"


def limit_bytes() -> int:
    """The size bound: NFEXP_FMU_CACHE_MB megabytes (a bad value: the default)."""
    try:
        mb = float(os.environ.get("NFEXP_FMU_CACHE_MB", DEFAULT_MB))
    except ValueError:
        mb = DEFAULT_MB
    return max(0, int(mb * 1e6))


@functools.lru_cache(maxsize=16)
def _compiler_identity(exe: str, stat: tuple[int, int], zig: bool) -> bytes | None:
    try:
        cmd = [exe, "version"] if zig else [exe, "--version"]
        out = subprocess.run(cmd, capture_output=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout + out.stderr if out.returncode == 0 else None


def compiler_identity(cmd: list[str]) -> bytes | None:
    """The compiler's own version text (memoised per executable, its size and modification time), or
    None when it cannot say (then nothing is cached)."""
    exe = shutil.which(cmd[0]) or cmd[0]
    try:
        st = os.stat(exe)
    except OSError:
        return None
    return _compiler_identity(os.path.realpath(exe), (st.st_size, st.st_mtime_ns),
                              len(cmd) > 1 and cmd[1] == "cc" and Path(exe).name.startswith("zig"))


def _hash_folder(h, folder: Path, pattern: str = "*") -> None:
    for p in sorted(folder.glob(pattern)):
        if p.is_file():
            data = p.read_bytes()
            h.update(f"{p.name}\0{len(data)}\0".encode())
            h.update(data)


@functools.lru_cache(maxsize=4)
def _headers_digest(folder: str, stamp: tuple) -> bytes:
    h = hashlib.sha256()
    _hash_folder(h, Path(folder), "*.h")
    return h.digest()


def headers_digest(folder: Path) -> bytes:
    """The sha256 of the ``*.h`` files of ``folder`` (memoised on their names, sizes and times)."""
    stamp = tuple((p.name, st.st_size, st.st_mtime_ns) for p in sorted(Path(folder).glob("*.h")) for st in [p.stat()])
    return _headers_digest(str(folder), stamp)


def key(cmd: list[str], sources: Path, out: Path, fmi_headers: Path) -> str | None:
    """The binary's key (hex sha256), or None when the compiler cannot identify itself."""
    ident = compiler_identity(cmd)
    if ident is None:
        return None
    h = hashlib.sha256(KEY_VERSION)
    h.update(ident)
    subs = [(str(Path(sources)), "<sources>"), (str(Path(out).parent), "<out>"), (str(Path(fmi_headers)), "<fmi>")]
    for arg in cmd:
        for real, placeholder in subs:
            arg = arg.replace(real, placeholder)
        h.update(arg.encode() + b"\0")
    for var in COMPILER_ENV:
        h.update(f"{var}={os.environ.get(var, '')}\0".encode())
    _hash_folder(h, Path(sources))
    h.update(headers_digest(fmi_headers))
    return h.hexdigest()


def fetch(k: str, out: Path) -> bool:
    """Copy the cached binary ``k`` to ``out``; False when there is none (or it cannot be read)."""
    d = cache_dir()
    if d is None:
        return False
    entry = d / (k + Path(out).suffix)
    try:
        if entry.stat().st_size == 0:
            return False
        shutil.copyfile(entry, out)
        os.utime(entry)                       # recently used: the last to be trimmed
        return True
    except OSError:
        return False


def store(k: str, out: Path) -> None:
    """Keep the binary ``out`` as ``k`` (atomically), then trim the cache to its size bound."""
    d = cache_dir()
    if d is None:
        return
    entry = d / (k + Path(out).suffix)
    tmp = d / f".{k}.{os.getpid()}.part"
    try:
        d.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out, tmp)
        os.replace(tmp, entry)
    except OSError:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        return
    trim(d, limit_bytes())


def trim(d: Path, limit: int) -> None:
    """Delete the least recently used binaries of ``d`` until their total size is at most ``limit``
    (and temporary files older than an hour)."""
    try:
        scan = [(e, e.stat()) for e in os.scandir(d) if e.is_file()]
    except OSError:
        return
    entries = [(st.st_mtime_ns, st.st_size, e.path) for e, st in scan if not e.name.startswith(".")]
    stale = [e.path for e, st in scan if e.name.endswith(".part") and st.st_mtime < time.time() - 3600]
    for path in stale:                        # left by an export that was killed while storing
        try:
            os.unlink(path)
        except OSError:
            pass
    total = sum(size for _, size, _ in entries)
    for _, size, path in sorted(entries):
        if total <= limit:
            break
        try:
            os.unlink(path)
            total -= size
        except OSError:
            pass
