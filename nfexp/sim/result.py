"""What a simulation returns."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class SimResult:
    """A simulation's tables (pandas), status and timing.

    ``signals``: one row per output sample, columns :func:`nfexp.layout.signal_names`;
    ``rulebase``: t, then every W, c, r (:func:`nfexp.layout.rulebase_names`).
    """

    signals: "object"
    rulebase: "object"
    status: str                  # "ok" | "diverged"
    message: str
    t_stop: float                # last simulated time reached [s]
    wall_s: float                # wall time of the integration loop (compile excluded) [s]
    n_steps: int
    packed: object = field(repr=False, default=None)
