"""The shipped experiments' metrics, pinned (tests/golden/metrics.json; make_golden.py metrics).

The acceptance thresholds (tests/test_experiments.py) sit 3-6x above the measured values, so a
regression could hide behind them; this pins every metric to 1e-12 relative, round-off included,
on the installation the goldens were recorded with (tests/golden/metrics.platform.json: numpy,
numba, llvmlite, the machine, the C library; make_golden.py writes it with the metrics).  Measured:
the lock (constraints.txt) and the newest versions the ranges allow give the same metrics bit for
bit here (both resolve to numpy 2.4.6, numba 0.68.1, llvmlite 0.50.0; only pymdown-extensions
differs), so CI's two passes both assert 1e-12.

Fall back, on any other installation: 1e-6 relative, and quantities at round-off (the constraint
drift h_max, the computed-torque errors) on an absolute floor.  Why 1e-12 cannot be asserted
there: the kernels are compiled by another LLVM (llvmlite), call another libm for sin/cos/exp, and
numpy's reductions may block their sums otherwise; each moves the last bits of a step, and the
adaptive closed loop carries a last-bit change on (the delayed headline-cosim loop turns it into
~4e-10 of its force error).  The floors are there because a tolerance relative to noise would
test the noise.  A change that moves these numbers on purpose regenerates the files (and says why
in its commit).
"""
from __future__ import annotations

import json
import platform
from pathlib import Path

import pytest

from conftest import EXPERIMENTS

GOLDEN = json.loads((Path(__file__).parent / "golden" / "metrics.json").read_text())
_RECORDED = Path(__file__).parent / "golden" / "metrics.platform.json"
RECORDED_ON = json.loads(_RECORDED.read_text()) if _RECORDED.exists() else {}
#: the tolerance on the installation the goldens were recorded with (every metric, relative)
REL_SAME = 1e-12
#: elsewhere (see the module docstring)
REL = 1e-6
#: absolute floors (in the metric's unit) below which a value is round-off (elsewhere only)
FLOOR = {"h_max": 1e-12, "e_rms": 1e-9, "e_max": 1e-8, "e_rms_last": 1e-9, "e_max_last": 1e-8,
         "tip_err_rms_last": 1e-9, "tip_err_max_last": 1e-8, "force_err_rms_pct": 1e-5, "force_err_max_pct": 1e-5}


def installation() -> dict:
    """What the metrics' last bits depend on: the numeric libraries, the machine, the C library."""
    import llvmlite
    import numba
    import numpy

    return {"numpy": numpy.__version__, "numba": numba.__version__, "llvmlite": llvmlite.__version__,
            "machine": platform.machine(), "system": platform.system(), "libc": " ".join(platform.libc_ver())}


SAME = installation() == RECORDED_ON


def test_every_shipped_experiment_is_pinned():
    assert set(GOLDEN) == {p.stem for p in EXPERIMENTS.glob("*.yaml")}


@pytest.fixture(scope="module")
def measured():
    from nfexp.prepare import resolve
    from nfexp.config import load_experiment
    from nfexp.runs.metrics import compute_metrics
    from nfexp.sim import simulate

    out = {}
    for name in GOLDEN:
        exp = resolve(load_experiment(EXPERIMENTS / f"{name}.yaml"))
        r = simulate(exp)
        out[name] = {"status": r.status, **compute_metrics(r.signals, exp.metrics.last_window, exp.metrics.force_from)}
    return out


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_metrics_equal_the_golden_ones(measured, name):
    got, want = measured[name], GOLDEN[name]
    assert set(got) == set(want)
    assert got["status"] == want["status"] == "ok"
    for key, w in want.items():
        g = got[key]
        if isinstance(w, str) or isinstance(w, int):
            assert g == w, key
            continue
        tol = REL_SAME * abs(w) if SAME else max(REL * abs(w), FLOOR.get(key, 0.0))
        assert abs(g - w) <= tol, (f"{name}.{key}: {g!r} against {w!r} (tolerance {tol:.3g}, "
                                   f"{'the recorded installation' if SAME else 'another installation'})")


def test_the_recorded_installation_is_known():
    """The goldens say what they were recorded with (so the 1e-12 comparison knows when it applies)."""
    assert set(RECORDED_ON) == set(installation()) and all(RECORDED_ON.values())
