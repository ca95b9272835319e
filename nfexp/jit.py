"""The one switch between compiled and plain-Python kernels.

Every per-step function (models, loops) is written once, as readable Python on scalars and flat
arrays (so the C FMU mirrors it one to one), and decorated with :func:`jit`.  With the environment
variable ``NFEXP_JIT=0`` set before import the decorator is the identity: the same functions run
uncompiled, for debugging and stepping through.

Compiled kernels are cached on disk by numba (``cache=True``).  Two choices here:

* ``_nrt=False``: no kernel allocates; every array comes from Python (see
  :func:`nfexp.sim.loops.workspace`).  Without numba's reference counting the calls between kernels
  carry no atomic increments (measured: the PD loop 36 -> 12 ms for 10 s).
* The cache is stamped with a hash of every module that holds kernels, not each file's time
  stamp: numba's own stamp misses a change in a callee in another file (numba issue 6845), which
  would leave a cached loop running an old model.
"""
from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

ENABLED = os.environ.get("NFEXP_JIT", "1") != "0"
PACKAGE = Path(__file__).resolve().parent


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """sha256 of every module that holds kernels (or the constants they compile in), with numba's
    version: the kernels' cache stamp.  Editing the CLI or the docs does not recompile anything."""
    import numba

    h = hashlib.sha256(numba.__version__.encode())
    for p in sorted(PACKAGE.rglob("*.py")):
        src = p.read_bytes()
        if p.name in ("jit.py", "layout.py") or b"@jit" in src:
            h.update(str(p.relative_to(PACKAGE)).encode())
            h.update(src)
    return h.hexdigest()


if ENABLED:
    from numba import njit as _njit
    from numba.core import caching as _caching

    def _ours(py_file) -> bool:
        try:
            return Path(py_file).resolve().is_relative_to(PACKAGE)
        except (OSError, ValueError):
            return False

    class _InTreeStamped(_caching.InTreeCacheLocator):
        def get_source_stamp(self):
            return source_hash()

        @classmethod
        def from_function(cls, py_func, py_file):
            return super().from_function(py_func, py_file) if _ours(py_file) else None

    class _UserWideStamped(_caching.UserWideCacheLocator):
        def get_source_stamp(self):
            return source_hash()

        @classmethod
        def from_function(cls, py_func, py_file):
            return super().from_function(py_func, py_file) if _ours(py_file) else None

    for _cls in (_UserWideStamped, _InTreeStamped):
        if _cls not in _caching.CacheImpl._locator_classes:
            _caching.CacheImpl._locator_classes.insert(0, _cls)

    def jit(func=None, *, inline: bool = False):
        """numba.njit(cache, nogil, error_model='numpy', no reference counting)."""
        def wrap(f):
            return _njit(cache=True, nogil=True, error_model="numpy", _nrt=False,
                         inline="always" if inline else "never")(f)
        return wrap(func) if func is not None else wrap
else:  # pragma: no cover - exercised in a subprocess by the tests
    def jit(func=None, *, inline: bool = False):
        return func if func is not None else (lambda f: f)


def uncached(*kernels) -> list:
    """The compiled kernels among ``kernels`` that numba's disk cache cannot serve yet (never
    compiled here, or compiled from other sources or another numba): calling them compiles first.
    Plain functions (``NFEXP_JIT=0``) are never listed."""
    out = []
    for k in kernels:
        cache = getattr(k, "_cache", None)
        try:
            index = cache._cache_file._load_index()      # {} when missing, stale (stamp) or another numba
        except Exception:  # noqa: BLE001 - numba internals moved: assume cached, say nothing
            continue
        if not index:
            out.append(k)
    return out
