"""The chunked-simulation protocol (nfexp.sim.chunked): nfexp run's Simulation and the
co-simulation both implement it, so one loop (run_to_end) runs either; it closes what it runs, and
the co-simulation of the Python models in chunks equals it in one chunk."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import experiment
from nfexp.sim.chunked import Chunk, ChunkedSimulation, empty_chunk, paced_steps, run_to_end

SHORT = ["simulation.controller=sampled", "simulation.t_end=0.2"]


def test_both_simulations_implement_the_protocol():
    from nfexp.prepare import resolve
    from nfexp.fmu.cosim import CosimSimulation
    from nfexp.sim import Simulation

    res = resolve(experiment("headline", SHORT))
    s = Simulation(res)
    c = CosimSimulation(res, "python", "python")
    try:
        for sim in (s, c):
            assert isinstance(sim, ChunkedSimulation)
            # the states of the two models: the plant's q, dq and the controller's rule base
            assert sim.n_states == 4 + 5 * sim.pk.controller.n_rules
            assert not sim.done and sim.last_step == -1
    finally:
        c.close()
    assert s.n_states == s.x.shape[0]


def test_a_cosimulation_in_chunks_equals_one_in_a_single_chunk():
    from nfexp.prepare import resolve
    from nfexp.fmu.cosim import CosimSimulation

    res = resolve(experiment("headline", SHORT))
    whole = CosimSimulation(res, "python", "python")
    one = whole.advance(10 ** 6)
    assert whole.done and whole.status == "ok"
    parts = CosimSimulation(res, "python", "python")
    sigs = []
    while not parts.done:
        sigs.append(parts.advance(7).signals)
    np.testing.assert_array_equal(np.concatenate(sigs), one.signals)
    assert empty_chunk(parts).signals.shape == (0, len(parts.columns))


class _Failing(ChunkedSimulation):
    """Advances twice, then raises; records whether it was closed."""

    def __init__(self):
        self.columns, self.rb_columns = ["t"], ["t"]
        self.status, self.reason, self.diverged_on = "running", "", ""
        self.wall_s, self.t_reached, self.last_step = 0.0, 0.0, -1
        self.calls, self.closed = 0, False

    @property
    def n_steps(self) -> int:
        return 10

    @property
    def t_stop(self) -> float:
        return float(max(self.last_step, 0))

    def advance(self, max_steps: int) -> Chunk:
        self.calls += 1
        if self.calls > 2:
            raise RuntimeError("a side failed")
        self.last_step += 1
        return Chunk(np.array([[float(self.last_step)]]), np.zeros((0, 1)), float(self.last_step))

    def steps_for(self, seconds: float) -> int:
        return 1

    def close(self) -> None:
        self.closed = True


def test_run_to_end_closes_what_it_runs_even_when_it_fails():
    sim = _Failing()
    with pytest.raises(RuntimeError):
        run_to_end(sim)
    assert sim.closed and sim.calls == 3


def test_paced_steps():
    assert paced_steps(0.1, 0, 0.0) == 2000                 # nothing measured yet
    assert paced_steps(0.1, 1000, 1.0) == 200               # slow: at least 200
    assert paced_steps(0.1, 10 ** 6, 0.01) == 200_000       # fast: at most 200 000
    assert paced_steps(0.1, 10_000, 1.0) == 1000            # 10 000 steps/s for 0.1 s
