"""A simulation that advances in chunks: the one protocol ``nfexp run``'s loops
(:class:`nfexp.sim.engine.Simulation`) and the co-simulation master
(:class:`nfexp.fmu.cosim.CosimSimulation`) both implement, declared by subclassing it, so a run
folder (:func:`nfexp.runs.run_to_folder`) streams either the same way; and running one to the end in
memory (:func:`run_to_end`, :func:`result_of`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..prepare.pack import Packed
from .result import SimResult


@dataclass
class Chunk:
    """The rows one call of :meth:`ChunkedSimulation.advance` produced (arrays; columns as the tables')."""

    signals: np.ndarray
    rulebase: np.ndarray
    t_reached: float          # the last simulated time whose row exists [s]


@runtime_checkable
class ChunkedSimulation(Protocol):
    """One run of a resolved experiment, advanced chunk by chunk.

    ``status`` is "running" until the run ends: "ok", "diverged" (``reason``, ``diverged_on``) or
    "failed"; ``wall_s`` sums the time spent advancing [s]; ``t_stop`` is the simulated time
    reached [s]; ``last_step`` the last step (communication point) processed, -1 before the first;
    ``n_states`` the number of the two models' states.
    """

    pk: Packed
    columns: list[str]            # the signal table's columns (nfexp.layout.signal_names)
    rb_columns: list[str]         # the rule-base table's columns (nfexp.layout.rulebase_names)
    status: str
    reason: str
    diverged_on: str
    wall_s: float
    t_reached: float
    last_step: int

    @property
    def n_steps(self) -> int: ...

    @property
    def t_stop(self) -> float: ...

    @property
    def n_states(self) -> int:
        return int(self.pk.plant.xp0.shape[0] + self.pk.controller.z0.shape[0])

    @property
    def done(self) -> bool:
        return self.status != "running"

    def advance(self, max_steps: int) -> Chunk:
        """Run up to ``max_steps`` more steps; their rows.  Sets ``status`` when the run ends."""
        ...

    def steps_for(self, seconds: float) -> int:
        """How many steps take about ``seconds`` of wall time, judged from the chunks so far."""
        ...

    def close(self) -> None:
        """Release what it holds (also when stopped early); idempotent."""


def paced_steps(seconds: float, steps_done: int, wall_s: float) -> int:
    """Steps for about ``seconds`` of wall time at the pace so far (2000 before any is measured)."""
    if steps_done == 0 or wall_s <= 0:
        return 2000
    return int(min(200_000, max(200, seconds * steps_done / wall_s)))


def empty_chunk(sim: ChunkedSimulation) -> Chunk:
    """No rows (what advance gives once the run has ended)."""
    return Chunk(np.zeros((0, len(sim.columns))), np.zeros((0, len(sim.rb_columns))), sim.t_reached)


def run_to_end(sim: ChunkedSimulation, chunk_seconds: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Advance ``sim`` to its end, keeping every row: (signals array, rulebase array); closes it."""
    sigs, rbs = [], []
    try:
        while not sim.done:
            c = sim.advance(sim.steps_for(chunk_seconds))
            sigs.append(c.signals)
            rbs.append(c.rulebase)
    finally:
        sim.close()
    sig = np.concatenate(sigs) if sigs else np.zeros((0, len(sim.columns)))
    rb = np.concatenate(rbs) if rbs else np.zeros((0, len(sim.rb_columns)))
    return sig, rb


def result_of(sim: ChunkedSimulation, sig: np.ndarray, rb: np.ndarray) -> SimResult:
    """The :class:`SimResult` (pandas tables) of a finished simulation and its rows."""
    import pandas as pd

    return SimResult(pd.DataFrame(sig, columns=sim.columns), pd.DataFrame(rb, columns=sim.rb_columns), sim.status,
                     sim.reason, sim.t_stop, sim.wall_s, max(sim.last_step, 0), sim.pk)
