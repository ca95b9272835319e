"""The stability map of the sampled force loop (issue 18 §3): the linearised discrete-time model
(nfexp.models.forceloop, derived in docs/model.md) against closed forms and against simulation,
and the force filter (controller.force_filter) that extends the stable region.
"""
from __future__ import annotations

import math

import pytest

from conftest import EXPERIMENTS
from nfexp.studies import forcemap as fm

H = EXPERIMENTS / "headline.yaml"


def _exp(k, K_F, delay, ff=0.0):
    return fm.experiment(H, fm.map_sets(k, K_F, delay, ff))


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("ff", [0.0, 50.0, 100.0])
def test_stiff_limit_is_the_closed_form(delay, ff):
    """As k -> inf the contact settles within a period: lam_k+1 = -K_F f_k-d, so with the filter
    f_k = b f_k-1 + (1 - b) lam_k the poles solve z^(1+d) - b z^d + (1 - b) K_F = 0 (b = 0: no
    filter).  Stable up to K_F = (1 + b) / (1 - b) (delay 0; 1 without filter) or 1 / (1 - b) (delay 1)."""
    b = math.exp(-2 * math.pi * ff * 1e-3) if ff > 0 else 0.0
    want = (1 + b) / (1 - b) if delay == 0 else 1 / (1 - b)
    got = fm.predicted_limit(_exp(1e9, 1.0, delay, ff))
    assert got == pytest.approx(want, rel=2e-3)


@pytest.mark.parametrize("k,delay", [(1e6, 0), (3e6, 0), (3e5, 1)])
def test_derived_limit_against_simulation(k, delay):
    """Just inside the derived limit the loop keeps contact with a stationary ripple; just outside
    (15 % above) it rings off the surface or diverges."""
    K = fm.predicted_limit(_exp(k, 1.0, delay))
    assert 0.3 < K < 1.5                      # a limit the map's K_F range resolves
    inside, info_in = fm.verdict(_exp(k, 0.85 * K, delay))
    outside, info_out = fm.verdict(_exp(k, 1.15 * K, delay))
    assert inside, info_in
    assert not outside, info_out


def test_force_filter_extends_the_limit_everywhere_it_binds():
    """On the map's range of k the filtered law's limit is above the plain law's wherever that one is
    below 2 (the map's K_F range), for delay 0 and 1."""
    for delay in (0, 1):
        for k in (1e5, 3e5, 1e6, 3e6, 1e7, 1e8):
            plain = fm.predicted_limit(_exp(k, 1.0, delay))
            filt = fm.predicted_limit(_exp(k, 1.0, delay, 50.0))
            if plain < 2.0:
                assert filt > 1.3 * plain, (k, delay, plain, filt)


@pytest.mark.parametrize("delay,K_F", [(0, 1.5), (1, 1.2)])
def test_force_filter_stabilises_in_simulation(delay, K_F):
    """k = 1e6 N/m: K_F beyond the plain law's limit (0.97 at delay 0, 0.67 at delay 1) diverges; with a
    50 Hz filter (limits 6.2 and 2.7) the same K_F holds contact with a stationary ripple."""
    assert fm.predicted_limit(_exp(1e6, K_F, delay)) < K_F < fm.predicted_limit(_exp(1e6, K_F, delay, 50.0))
    assert not fm.verdict(_exp(1e6, K_F, delay))[0]
    ok, info = fm.verdict(_exp(1e6, K_F, delay, 50.0))
    assert ok, info


def test_force_filter_is_what_the_law_reads():
    """The logged lam_meas with the filter is the discrete low-pass of the unfiltered run's lam_meas
    at the ticks, while both runs stay identical until the filter first differs (t = 0: it starts
    settled)."""
    import numpy as np
    import pandas as pd

    from nfexp.sim.engine import run_in_memory

    def run(ff):
        e = fm.experiment(H, ["simulation.controller=sampled", "simulation.t_end=0.05",
                              f"controller.force_filter={ff}"])
        s, sig, _ = run_in_memory(e)
        return pd.DataFrame(sig, columns=s.columns)

    a, b = run(0.0), run(50.0)
    assert a.lam_meas.iloc[0] == b.lam_meas.iloc[0]
    # one tick: f_1 = beta f_0 + (1 - beta) lam_1, both lam read from the same state (same u over step 0)
    beta = math.exp(-2 * math.pi * 50 * 1e-3)
    want = beta * a.lam_meas.iloc[0] + (1 - beta) * a.lam_meas.iloc[1]
    assert b.lam_meas.iloc[1] == pytest.approx(want, rel=1e-12, abs=1e-12)
    assert np.max(np.abs(b.lam_meas.to_numpy() - a.lam_meas.to_numpy())) > 1e-3


@pytest.mark.parametrize("setting,message", [
    ("controller.force_filter=-1", "controller.force_filter"),
    ("controller.force_filter=50", "needs simulation.controller: sampled"),
    ("simulation.controller=sampled\ncontroller.force_filter=500", "Nyquist"),
])
def test_bad_force_filter_is_located(setting, message):
    from typer.testing import CliRunner

    from nfexp.cli import app

    sets = [a for s_ in setting.split("\n") for a in ("--set", s_)]
    res = CliRunner().invoke(app, ["validate", str(H), *sets])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in res.output


def test_the_controller_fmu_carries_the_force_filter_and_checks_its_range(tmp_path):
    """The filter is the controller FMU's (issue 18 §4; cosim = run bit for bit: tests/test_cosim_grid.py):
    the export carries controller.force_filter as the parameter force_filter, and an importer that sets it
    at or above the controller's Nyquist frequency (500 Hz at 1 ms) gets an error at initialisation."""
    from fmpy import read_model_description
    from typer.testing import CliRunner

    from conftest import fmu2_initialises
    from nfexp.cli import app

    out = tmp_path / "c.fmu"
    res = CliRunner().invoke(app, ["fmu", "export", "controller", str(H), "--set", "simulation.controller=sampled",
                                   "--set", "controller.force_filter=50", "-o", str(out)])
    assert res.exit_code == 0, res.output
    md = read_model_description(str(out))
    assert float({v.name: v.start for v in md.modelVariables}["force_filter"]) == 50.0
    for value, ok in ((499.0, True), (500.0, False)):
        assert fmu2_initialises(out, "force_filter", value) == ok, value


def test_the_force_loop_warning_knows_the_filter():
    """nfexp run (sampled) warns near the stiff limit: K_F >= 0.95 without the filter, 0.95 of
    (1 + b) / (1 - b) (delay 0) or 1 / (1 - b) (delay 1) with it (6.42 and 3.71 at 50 Hz, 1 kHz)."""
    from conftest import experiment
    from nfexp.fmu.scheme import force_loop_warnings

    def warns(kf, delay, ff):
        return force_loop_warnings(experiment("headline", ["simulation.controller=sampled", f"simulation.delay={delay}",
                                                           f"controller.gains.K_F={kf}", f"controller.force_filter={ff}"]))

    assert warns(1.0, 0, 0) and not warns(0.9, 0, 0)
    assert not warns(1.5, 0, 50) and not warns(6.0, 0, 50) and warns(6.2, 0, 50)
    assert not warns(3.5, 1, 50) and warns(3.6, 1, 50)
    w = warns(7.0, 0, 50)[0]
    b = math.exp(-2 * math.pi * 50 * 1e-3)
    assert "controller.force_filter = 50" in w and f"|z| = {abs(b - (1 - b) * 7.0):.3g}" in w   # z = b - (1 - b) K_F
