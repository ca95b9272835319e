"""Simulating a resolved experiment: the loops (:mod:`.loops`, :mod:`.ivp`), the chunked driver
(:mod:`.engine`) and :func:`simulate`, which keeps every row in memory (run folders stream instead)."""
from __future__ import annotations

from ..prepare.pack import Packed
from .chunked import Chunk, ChunkedSimulation, result_of
from .engine import Simulation, run_in_memory
from .result import SimResult

__all__ = ["Chunk", "ChunkedSimulation", "SimResult", "Simulation", "simulate"]


def simulate(exp, packed: Packed | None = None) -> SimResult:
    """Simulate a *resolved* experiment in memory; returns :class:`SimResult`."""
    s, sig, rb = run_in_memory(exp, packed)
    return result_of(s, sig, rb)
