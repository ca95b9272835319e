"""The shipped experiments' metrics, pinned (tests/golden/metrics.json; make_golden.py metrics).

The acceptance thresholds (tests/test_experiments.py) sit 3-6x above the measured values, so a
regression could hide behind them; this pins every metric to 1e-6 relative.  Quantities at
round-off (the constraint drift h_max, the computed-torque errors) are compared on an absolute
floor instead: they are noise, and a tolerance relative to noise would test the noise.
A change that moves these numbers on purpose regenerates the file (and says why in its commit).
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import EXPERIMENTS

GOLDEN = json.loads((Path(__file__).parent / "golden" / "metrics.json").read_text())
REL = 1e-6
#: absolute floors (in the metric's unit) below which a value is round-off
FLOOR = {"h_max": 1e-12, "e_rms": 1e-9, "e_max": 1e-8, "e_rms_last": 1e-9, "e_max_last": 1e-8,
         "tip_err_rms_last": 1e-9, "tip_err_max_last": 1e-8, "force_err_rms_pct": 1e-5, "force_err_max_pct": 1e-5}


def test_every_shipped_experiment_is_pinned():
    assert set(GOLDEN) == {p.stem for p in EXPERIMENTS.glob("*.yaml")}


@pytest.fixture(scope="module")
def measured():
    from nfexp.build import resolve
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
        tol = max(REL * abs(w), FLOOR.get(key, 0.0))
        assert abs(g - w) <= tol, f"{name}.{key}: {g!r} against {w!r} (tolerance {tol:.3g})"
