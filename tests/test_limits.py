"""The divergence limits (nfexp.layout.LIMITS) are checked by one set of functions in every Python
place: nfexp run's loops (sim/loops.divergence) and the co-simulation's Python sides
(fmu/sides.py) call state_, force_ and control_divergence.  Checked against the limits' definition
written out here (|x| above the limit, or not a number), and on the sides by their behaviour."""
from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import experiment
from nfexp.layout import CO, CO_N, DIVERGENCE, LIMITS, LM


def _expected(xp, lam, yc, lim) -> str:
    """The definition, in the loops' order: state, force, control, rule base."""
    if not all(math.isfinite(v) for v in xp[:4]):
        return "non_finite"
    if max(abs(xp[2]), abs(xp[3])) > lim["speed"]:
        return "speed"
    if math.isnan(lam) or abs(lam) > lim["force"]:
        return "force"
    u = (yc[CO.u1], yc[CO.u2])
    if any(math.isnan(v) or abs(v) > lim["control"] for v in u):
        return "control"
    if math.isnan(yc[CO.W_norm]) or yc[CO.W_norm] > lim["weights"]:
        return "rule_base"
    return "none"


def test_divergence_is_the_definition_on_every_edge():
    """divergence() over values at, below and above each limit, NaN and inf in each place."""
    from nfexp.sim.loops import divergence

    lim = {"speed": 3.0, "force": 5.0, "control": 7.0, "weights": 11.0}
    LIM = np.array([lim[n] for n in LIMITS.names])
    assert [LM[n] for n in lim] == list(range(4))
    rng = np.random.default_rng(0)
    edge = [0.0, 1.0, 2.999, 3.0, 3.001, 5.0, 5.5, 7.0, 7.5, 11.0, 12.0, math.inf, -math.inf, math.nan]
    seen = set()
    for _ in range(1000):
        xp = rng.choice(edge, 4) * rng.choice([1, -1], 4)
        lam = float(rng.choice(edge)) * float(rng.choice([1, -1]))
        yc = np.zeros(CO_N)
        yc[CO.u1], yc[CO.u2], yc[CO.W_norm] = rng.choice(edge, 3)
        if rng.random() < 0.6:          # most draws with a calm state, so the later checks are reached
            xp = np.array([0.1, 0.2, 0.5, -0.5])
        want = _expected(xp, lam, yc, lim)
        seen.add(want)
        assert DIVERGENCE.names[divergence(xp, lam, yc, LIM)] == want, (xp, lam, yc[[CO.u1, CO.u2, CO.W_norm]])
    assert seen == set(DIVERGENCE.names)


@pytest.fixture(scope="module")
def pk():
    from nfexp.prepare import pack

    return pack(experiment("headline", ["simulation.controller=sampled"]))


def _limits(**kw):
    from nfexp.config.schema import Limits

    return Limits(**kw)


def test_the_python_controller_stops_at_the_control_and_weights_limits(pk):
    from nfexp.fmu.sides import CosimError, PyController

    def side(limits, W=0.0):
        pc = PyController(pk, limits=limits)
        pc.z[:pk.controller.n_rules] = W
        pc.alias_inputs(np.array([0.6, 0.1, 0.3, -0.2, 4.0]))
        pc.put()
        return pc

    side(_limits()).initialize()                                     # calm: no error
    with pytest.raises(CosimError, match=r"\|u\| = .* exceeds simulation\.limits\.control"):
        side(_limits(control=1e-6)).initialize()
    pc = side(_limits(), W=1.0)
    pc.initialize()
    W_norm = pc.y[CO.W_norm]
    assert W_norm > 0
    side(_limits(weights=W_norm * 1.001), W=1.0).initialize()         # just under: no error
    with pytest.raises(CosimError, match=r"\|\|W\|\| = .* exceeds simulation\.limits\.weights"):
        side(_limits(weights=W_norm * 0.999), W=1.0).initialize()


def test_the_python_plant_stops_at_the_force_and_speed_limits(pk):
    from nfexp.fmu.sides import CosimError, PyPlant

    p = PyPlant(pk, _limits())
    p.get()
    lam = abs(p.out[p.read.index("lam")])
    assert lam > 0
    PyPlant(pk, _limits(force=lam * 1.001)).get()
    with pytest.raises(CosimError, match=r"\|lam\| = .* exceeds simulation\.limits\.force"):
        PyPlant(pk, _limits(force=lam * 0.999)).get()
    p = PyPlant(pk, _limits())
    p.inp[:2] = 50.0                                                  # a large torque: the arm speeds up
    p.put()
    p.step(0.0, pk.dt, pk.dt)
    speed = max(abs(p.xp[2]), abs(p.xp[3]))
    assert speed > 0
    q = PyPlant(pk, _limits(speed=speed * 1.001))
    q.inp[:2] = 50.0
    q.put()
    q.step(0.0, pk.dt, pk.dt)
    q = PyPlant(pk, _limits(speed=speed * 0.999))
    q.inp[:2] = 50.0
    q.put()
    with pytest.raises(CosimError, match=r"simulation\.limits\.speed"):
        q.step(0.0, pk.dt, pk.dt)


def _reads_a_limit(tree) -> list[int]:
    """Lines of ``tree`` that read ``<x>.limits.<name>`` of a declared limit."""
    return [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Attribute) and n.attr in LIMITS.names
            and isinstance(n.value, ast.Attribute) and n.value.attr == "limits"]


def test_no_module_reads_a_limit_but_through_the_limit_array():
    """No code outside limit_array reads simulation.limits.<name> (a comparison written again
    would be a second definition); messages name the field as text."""
    pkg = Path(__file__).resolve().parents[1] / "nfexp"
    bad = [f"{p.relative_to(pkg.parent)}:{line}" for p in sorted(pkg.rglob("*.py"))
           for line in _reads_a_limit(ast.parse(p.read_text()))]
    assert not bad, bad
    assert _reads_a_limit(ast.parse("if lam > self.limits.force: pass")) == [1]    # the walk sees one
