"""The shipped experiments reach what the issue asks of them (full 10 s runs at 1 kHz).

The thresholds are the issue's acceptance figures; the paper-gain behaviour (sag, ~50 % force
error) is what an independent simulation of the same set-up showed.
"""
from pathlib import Path

import pytest

from nfexp import load_experiment, resolve
from nfexp.runs.metrics import compute_metrics
from nfexp.sim import simulate

EXP = Path(__file__).resolve().parents[1] / "experiments"
_cache: dict = {}


def metrics(name: str) -> dict:
    if name not in _cache:
        exp = resolve(load_experiment(EXP / f"{name}.yaml"))
        r = simulate(exp)
        assert r.status == "ok", r.message
        _cache[name] = compute_metrics(r.signals, exp.metrics.last_window, exp.metrics.force_from)
    return _cache[name]


def test_headline_targets():
    m = metrics("headline")
    assert m["force_err_rms_pct"] <= 0.5
    assert m["e_rms_last"] <= 2e-3
    assert m["h_max"] <= 1e-9


def test_headline_cosim_targets():
    """The headline recipe with one period of delay (what a Jacobi master gives) at 1 kHz."""
    m = metrics("headline-cosim")
    assert m["force_err_rms_pct"] <= 0.5
    assert m["e_rms_last"] <= 2e-3
    assert m["h_max"] <= 1e-9


def test_headline_disturbed_targets():
    m = metrics("headline-disturbed")
    assert m["force_err_rms_pct"] <= 1.0
    assert m["h_max"] <= 1e-9


def test_neuro_fuzzy_beats_pd_baseline():
    nf, pd = metrics("headline"), metrics("baseline-pd")
    assert nf["e_rms_last"] < 0.1 * pd["e_rms_last"]
    assert nf["force_err_rms_pct"] < 0.1 * pd["force_err_rms_pct"]


def test_paper_gains_sag_and_miss_the_force():
    """The paper's gains on this plant: the arm sags (~2 rad) and the force error is near 50 %."""
    m = metrics("paper")
    assert m["e_max"] > 1.0
    assert 30.0 < m["force_err_rms_pct"] < 70.0


def test_pretrained_paper_gains():
    """With the rule base fitted offline: about a milliradian and a few per cent."""
    m = metrics("paper-pretrained")
    assert m["e_rms_last"] < 5e-3
    assert m["force_err_rms_pct"] < 10.0
    assert m["force_err_rms_pct"] < 0.2 * metrics("paper")["force_err_rms_pct"]


@pytest.mark.parametrize("name", ["paper", "paper-pretrained", "baseline-pd", "computed-torque",
                                  "headline", "headline-disturbed"])
def test_constraint_drift(name):
    assert metrics(name)["h_max"] <= 1e-9
