"""The FMU pair in other FMI engines: Ecos (ecospy) and OSP libcosim (libcosimpy).

Both are wired by the loop's declared connections (:mod:`nfexp.wiring`: the controller's inputs
from the plant's outputs, the plant's control inputs from the controller) and given nothing but
the step size: the parameter values are the FMUs'
start values (the experiment's).  Both engines are Jacobi-style (they read every output, set
every input, then step every FMU): with the controller exported with ``simulation.delay: 1``
(outputs held over a step) they give the ``delay: 1`` run; with the feedthrough controller
(delay 0) they give what nfexp's master gives in Jacobi order (``cosimulate(order="jacobi")``).

``run_ecos`` / ``run_libcosim`` return the time series of the plant's q1, q2, dq1, dq2 and the
controller's u1, u2 at t_k = k h, k = 0..n, as read after each step (Ecos reads the FMUs then, after
its transfer: lam is the plant's under the new u; libcosim's observer keeps the values it read
before the transfer: lam is the force the controller measures).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..wiring import model_pairs

#: what is recorded from each engine (instance, variable)
RECORD = (("plant", "q1"), ("plant", "q2"), ("plant", "dq1"), ("plant", "dq2"), ("plant", "lam"),
          ("controller", "u1"), ("controller", "u2"))

#: what to install for each engine
NEEDS = {"ecospy": "pip install ecospy (and Debian's libtbb12: apt-get install -y libtbb12)",
         "libcosimpy": "pip install libcosimpy"}


class EngineMissing(RuntimeError):
    """An engine cannot be imported here; the message says what to install."""


def _connections(controller_fmu, plant_fmu) -> list[tuple[str, str, str, str]]:
    """(source instance, variable, sink instance, variable): the declared connections between the two
    models (:func:`nfexp.wiring.model_pairs`), each checked against the FMUs' descriptions (the
    source an output, the sink an input)."""
    from fmpy import read_model_description

    mds = {"controller": read_model_description(str(controller_fmu), validate=False),
           "plant": read_model_description(str(plant_fmu), validate=False)}
    causality = {k: {v.name: v.causality for v in md.modelVariables} for k, md in mds.items()}
    conns = model_pairs()
    for src, a, sink, b in conns:
        if causality[src].get(a) != "output" or causality[sink].get(b) != "input":
            raise ValueError(f"the FMU pair does not have the declared connection {src}.{a} -> {sink}.{b}")
    return conns


def import_ecospy():
    try:
        import ecospy  # noqa: F401
        from ecospy import EcosSimulation, EcosSimulationStructure
    except (ImportError, OSError) as ex:
        raise EngineMissing(f"ecospy is not usable here ({ex}): {NEEDS['ecospy']}") from None
    return EcosSimulation, EcosSimulationStructure


def import_libcosimpy():
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
    except (ImportError, OSError) as ex:
        raise EngineMissing(f"libcosimpy is not usable here ({ex}): {NEEDS['libcosimpy']}") from None
    return CosimExecution, CosimLogLevel, log_output_level, CosimObserver, CosimLocalSlave


def run_ecos(controller_fmu, plant_fmu, h: float, n: int) -> np.ndarray:
    """The pair in Ecos for n steps of h: rows t_k (k = 0..n), columns :data:`RECORD`."""
    EcosSimulation, EcosSimulationStructure = import_ecospy()
    ss = EcosSimulationStructure()
    ss.add_model("controller", str(Path(controller_fmu).resolve()))
    ss.add_model("plant", str(Path(plant_fmu).resolve()))
    for src, a, sink, b in _connections(controller_fmu, plant_fmu):
        ss.make_real_connection(f"{src}::{a}", f"{sink}::{b}")
    out = np.full((n + 1, len(RECORD)), np.nan)
    names = [f"{i}::{v}" for i, v in RECORD]
    with EcosSimulation(structure=ss, step_size=h) as sim:
        sim.init()
        out[0] = [sim.get_real(x) for x in names]
        for k in range(1, n + 1):
            sim.step(1)
            out[k] = [sim.get_real(x) for x in names]
        sim.terminate()
    return out


def run_libcosim(controller_fmu, plant_fmu, h: float, n: int) -> np.ndarray:
    """The pair in libcosim (FMI 2 only) for n steps of h: rows t_k (k = 1..n; row 0 is NaN: libcosim
    initialises inside its first step), columns :data:`RECORD`."""
    CosimExecution, CosimLogLevel, log_output_level, CosimObserver, CosimLocalSlave = import_libcosimpy()
    log_output_level(CosimLogLevel.WARNING)
    ns = int(round(h * 1e9))
    ex = CosimExecution.from_step_size(step_size=ns)
    idx = {name: ex.add_local_slave(CosimLocalSlave(fmu_path=str(Path(p).resolve()), instance_name=name))
           for name, p in (("controller", controller_fmu), ("plant", plant_fmu))}
    vrs = {name: {(v.name.decode() if isinstance(v.name, bytes) else v.name): v.reference
                  for v in ex.slave_variables(i)} for name, i in idx.items()}
    for src, a, sink, b in _connections(controller_fmu, plant_fmu):
        ex.connect_real_variables(idx[src], vrs[src][a], idx[sink], vrs[sink][b])
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    out = np.full((n + 1, len(RECORD)), np.nan)

    def row():
        return [obs.last_real_values(idx[i], [vrs[i][v]])[0] for i, v in RECORD]

    for k in range(1, n + 1):
        if not ex.step(1):
            raise RuntimeError(f"libcosim failed in step {k}")
        out[k] = row()
    return out


def available(engine: str) -> bool:
    try:
        (import_ecospy if engine == "ecospy" else import_libcosimpy)()
        return True
    except EngineMissing:
        return False


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")
