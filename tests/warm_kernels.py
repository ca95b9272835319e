"""Compile (or load from numba's disk cache) every simulation kernel once, before the workers start.

tests/conftest.py calls :func:`warm` in pytest's controller process: on a fresh clone (CI) the
kernels are then compiled once instead of once per worker, and no test that reads a command's
stderr sees the one-time "compiling the simulation kernels" line by the luck of the order in
which the files happen to run.  Runnable alone: ``python tests/warm_kernels.py``.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: one short run of each loop and of each branch compiled separately (the master's Python sides)
MODES = ([], ["simulation.controller=sampled"], ["simulation.integrator=solve_ivp"])


#: the kernels the loops enter from Python: when numba's cache has an index for each, the suite
#: starts without warming (a stale index, sources changed since, is compiled by the workers as before)
ENTRY = ("sim/__pycache__/loops.run_continuous-", "sim/__pycache__/loops.run_sampled-",
         "sim/__pycache__/loops.rhs_on-", "fmu/__pycache__/tables.assemble-")


def cached() -> bool:
    """Whether numba's disk cache holds every entry kernel (a glob: numba is not imported)."""
    pkg = ROOT / "nfexp"
    return all(any(pkg.glob(e + "*.nbi")) for e in ENTRY)


def warm() -> float:
    """Run each loop for 10 ms of simulated time; returns the wall time [s]."""
    t0 = time.perf_counter()
    sys.path.insert(0, str(ROOT))
    from nfexp.prepare import resolve
    from nfexp.config import load_experiment
    from nfexp.fmu.cosim import cosimulate
    from nfexp.sim import simulate

    base = ROOT / "experiments" / "headline.yaml"
    for sets in MODES:
        simulate(resolve(load_experiment(base, sets=["simulation.t_end=0.01", *sets])))
    res = resolve(load_experiment(base, sets=["simulation.t_end=0.01", "simulation.controller=sampled"]))
    cosimulate(res, "python", "python")
    return time.perf_counter() - t0


if __name__ == "__main__":
    print(f"kernels ready in {warm():.1f} s")
