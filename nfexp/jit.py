"""The one switch between compiled and plain-Python kernels.

Every per-step function (plant, constraint, reference, rule base, controller, loops) is written
once, as readable Python on scalars and flat arrays (so a C port can mirror it one to one), and
decorated with :func:`jit`.  With the environment variable ``NFEXP_JIT=0`` set before import the
decorator is the identity: the same functions run uncompiled, for debugging and stepping through.
Compiled code is cached on disk by numba (``cache=True``), so only the first run compiles.
"""
import os

ENABLED = os.environ.get("NFEXP_JIT", "1") != "0"

if ENABLED:
    from numba import njit as _njit

    def jit(func):
        return _njit(cache=True, nogil=True, error_model="numpy")(func)
else:  # pragma: no cover - exercised in a subprocess by the tests
    def jit(func):
        return func
