"""Simulating a resolved experiment: the loops (:mod:`.loops`, :mod:`.ivp`), the chunked driver
(:mod:`.engine`) and :func:`simulate`, which keeps every row in memory (run folders stream instead)."""
from __future__ import annotations

from ..build.pack import Packed
from .engine import Chunk, Simulation, run_in_memory
from .result import SimResult

__all__ = ["Chunk", "SimResult", "Simulation", "simulate"]


def simulate(exp, packed: Packed | None = None) -> SimResult:
    """Simulate a *resolved* experiment in memory; returns :class:`SimResult`."""
    import pandas as pd

    s, sig, rb = run_in_memory(exp, packed)
    return SimResult(pd.DataFrame(sig, columns=s.columns), pd.DataFrame(rb, columns=s.rb_columns), s.status,
                     s.reason, s.t_stop, s.wall_s, max(s.last_step, 0), s.pk)
