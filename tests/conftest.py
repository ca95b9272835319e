"""Shared helpers of the test suite (paths, loading and running experiments)."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "experiments"
TESTS = Path(__file__).resolve().parent
if str(TESTS) not in sys.path:          # so that the tests can import the independent model _arm
    sys.path.insert(0, str(TESTS))


def experiment(name: str, sets=(), text: str | None = None):
    """Load and resolve experiments/<name>.yaml (or YAML text) with --set style overrides."""
    from nfexp.config import load_experiment, resolve

    if text is not None:
        return resolve(load_experiment(text=text, sets=list(sets)))
    return resolve(load_experiment(EXPERIMENTS / f"{name}.yaml", sets=list(sets)))


def run(name: str, sets=(), text: str | None = None):
    """Simulate in memory; fails the test if the run did not finish."""
    from nfexp.simulate import simulate

    r = simulate(experiment(name, sets, text))
    assert r.status == "ok", r.message
    return r


@pytest.fixture
def tmp_results(tmp_path):
    d = tmp_path / "results"
    d.mkdir()
    return d
