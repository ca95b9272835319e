"""controller.delay_compensation: predictor (issue 18 §3, "Beyond the limit"; docs/model.md).

The predictor against the plant it predicts (one period of the real arm under the held control), the
delayed loop with it against the undelayed loop (with an exact model the predicted inputs are the
measured ones of delay 0, to integrator accuracy), and its bad input.  The C controller's twin is
checked bit for bit in tests/test_cosim_grid.py.
"""
from __future__ import annotations

import numpy as np
import pytest

from conftest import experiment, packed, run

SAMPLED_200 = ["simulation.controller=sampled", "simulation.controller_dt=0.005", "simulation.t_end=1.0",
               "controller.compensator.type=exact"]


def test_the_predictor_advances_the_measured_state_as_the_plant_moves():
    """One period T = 5 ms of the plant (RK4 at dt = 1 ms, Baumgarte, its true a) under a held u from a
    state on the circle: the predicted q, dq and lam (the plant's lam under u at the new state) agree to
    the integrators' accuracy; lam measured under another control v is corrected for it, an offset in it kept."""
    from nfexp.layout import PC
    from nfexp.models.controller import predict_inputs
    from nfexp.models.plant import plant_rk4_step, plant_segment, plant_solve

    pk = packed("headline", ["simulation.controller=sampled", "simulation.initial.dtheta=0.8"])
    Pc, pl = pk.controller.P, pk.plant
    xp = pl.xp0.copy()
    a = np.zeros(7)
    plant_segment(0.0, pl.SEG, a)
    u, v = (1.3, -0.4), (0.9, 0.2)
    lam0 = plant_solve(a, pl.P, *xp, *v, 0.0, 0.0, 0.0, 0.0)[2]
    T, dt = 0.005, 0.001
    x = np.zeros(5)
    predict_inputs(Pc, T, *xp, lam0, *u, *v, x)
    work, td = np.zeros((5, 4)), np.zeros((3, 2))
    for i in range(5):
        plant_rk4_step(i * dt, dt, xp, *u, td, pl.P, pl.SEG, a, work)
    lam1 = plant_solve(a, pl.P, *xp, *u, 0.0, 0.0, 0.0, 0.0)[2]
    assert np.abs(x[:2] - xp[:2]).max() < 1e-9 and np.abs(x[2:4] - xp[2:4]).max() < 1e-7, (x[:4], xp)
    assert abs(x[4] - lam1) < 1e-6 * abs(lam1) and abs(lam1 - lam0) > 0.1, (x[4], lam1, lam0)
    # what the model does not explain in the measurement (a sensor offset here) is carried over, the
    # state is predicted from q, dq alone
    xb = np.zeros(5)
    predict_inputs(Pc, T, *pl.xp0, lam0 + 0.5, *u, *v, xb)
    assert abs(xb[4] - (x[4] + 0.5)) < 1e-12 and np.array_equal(xb[:4], x[:4])
    assert Pc[PC.delay_compensation] == 0.0       # off by default


def test_with_an_exact_model_the_delayed_loop_with_the_predictor_is_the_undelayed_loop():
    """At 200 Hz with the exact compensator (nothing adapts): delay 1 with the predictor follows delay 0's
    trajectory to the predictor's accuracy, while delay 1 without it is another run."""
    d0 = run("headline", SAMPLED_200 + ["simulation.delay=0"]).signals
    d1 = run("headline", SAMPLED_200 + ["simulation.delay=1"]).signals
    p1 = run("headline", SAMPLED_200 + ["simulation.delay=1", "controller.delay_compensation=predictor"]).signals
    for col, tol in (("q1", 1e-10), ("lam", 1e-8)):       # measured: 3e-13 rad, 6e-12 N/m
        assert np.abs(p1[col] - d0[col]).max() < tol, col
    assert np.abs(d1["lam"] - d0["lam"]).max() > 1.0                          # measured: 7.3 N/m


@pytest.mark.parametrize("sets, needs", [
    (["simulation.controller=sampled"], "simulation.delay: 1"),
    ([], "simulation.controller: sampled"),
    (["simulation.controller=sampled", "simulation.delay=1", "constraint.contact=compliant",
      "simulation.initial.gap=0.005"], "approach phase"),
])
def test_the_predictor_is_refused_where_it_has_no_meaning(sets, needs):
    from nfexp.config.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        experiment("headline", sets + ["controller.delay_compensation=predictor"])
    msg = str(e.value)
    assert "controller.delay_compensation" in msg and "'predictor'" in msg and needs in msg, msg


def test_bad_input_exits_2_one_located_line_each():
    from typer.testing import CliRunner

    from conftest import EXPERIMENTS
    from nfexp.cli import app

    r = CliRunner().invoke(app, ["validate", str(EXPERIMENTS / "headline.yaml"), "--set",
                                 "controller.delay_compensation=smith", "--set", "simulation.controller=sampled"])
    assert r.exit_code == 2 and "Traceback" not in r.output, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error")]
    assert len(lines) == 1 and "controller.delay_compensation" in lines[0] and "smith" in lines[0], r.stderr


def test_a_controller_fmu_without_delay_refuses_the_predictor(tmp_path):
    """The controller FMU carries delay_compensation (code 0 none, 1 predictor); exported with delay 0
    (its outputs depend on the inputs at once: nothing to predict) it refuses 1 at initialisation, and
    any FMU refuses a value that is not a code."""
    from typer.testing import CliRunner

    from conftest import EXPERIMENTS, fmu2_initialises
    from nfexp.cli import app

    out = tmp_path / "c.fmu"
    res = CliRunner().invoke(app, ["fmu", "export", "controller", str(EXPERIMENTS / "headline.yaml"), "--set",
                                   "simulation.controller=sampled", "-o", str(out)])
    assert res.exit_code == 0, res.output
    for value, ok in ((0.0, True), (1.0, False), (2.0, False)):
        assert fmu2_initialises(out, "delay_compensation", value) == ok, value
