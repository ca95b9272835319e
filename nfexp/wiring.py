"""The loop's connections, declared once by name: which output feeds which input, with what delay.

Declared as python-control's ``interconnect`` declares them: a list of connections, each an input
(``"system.signal"``) and the outputs summed into it, and the outlist, the outputs that leave the
loop (what the signal table records).  The systems and their signals are the layouts' models with
their causality (:mod:`nfexp.layout`): the controller (inputs q1 .. lam, outputs u1 .. J2), the
plant (inputs u1, u2, tau_d1, tau_d2, outputs q1 .. F_tip) and the experiment's disturbances, an
exogenous system with outputs only (the disturbance torques and the force-sensor noise).

Everything that exchanges signals between the two models is made from this declaration: the
co-simulation master's read and write lists and its exchange (:mod:`nfexp.fmu.master`,
:mod:`nfexp.fmu.sides`), the wiring of the FMU pair in other engines (:mod:`nfexp.fmu.engines`),
the SSP's connections (:mod:`nfexp.fmu.ssp`) and the names a ``cosim:`` map must give
(:mod:`nfexp.fmu.checks`).  The compiled loops (:mod:`nfexp.sim.loops`) exchange by position (numba);
a test reads their calls and checks that the positions they pass are these connections.

:func:`check` reports an input that nothing feeds (or that two connections feed), a connection to
something that is not an input or from something that is not an output, and an output that is
neither connected nor in the outlist; the declaration below is checked when this module is
imported.  It imports the layouts only.
"""
from __future__ import annotations

from dataclasses import dataclass

from .layout import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, PLANT_INPUTS, PLANT_OUTPUTS, SIGNAL_TABLE, Layout, QUANTITIES, \
    Var

#: the experiment's disturbances as a system with outputs only (nfexp.models.disturbances at t)
DISTURBANCE_OUTPUTS = Layout("DisturbanceOutput", [
    Var("tau_d1", "N m", QUANTITIES["tau_d1"].description, "output"),
    Var("tau_d2", "N m", QUANTITIES["tau_d2"].description, "output"),
    Var("force_noise", "N/m", "force-sensor noise (disturbances of type force_noise), added to the measured lam",
        "output"),
])

#: each system's (inputs, outputs), by the name a connection uses
SYSTEMS: dict[str, tuple[Layout | None, Layout]] = {
    "controller": (CONTROLLER_INPUTS, CONTROLLER_OUTPUTS),
    "plant": (PLANT_INPUTS, PLANT_OUTPUTS),
    "disturbances": (None, DISTURBANCE_OUTPUTS),
}

#: the delay of the control connections: ``simulation.delay`` communication steps (0 or 1), the
#: control held between them (zero-order hold)
CONTROL_DELAY = "simulation.delay"


@dataclass(frozen=True)
class Connection:
    """One input and the outputs summed into it; ``delay`` "" (none) or :data:`CONTROL_DELAY`."""

    sink: str                     # "system.input"
    sources: tuple[str, ...]      # "system.output", summed
    delay: str = ""


CONNECTIONS: tuple[Connection, ...] = (
    Connection("controller.q1", ("plant.q1",)),
    Connection("controller.q2", ("plant.q2",)),
    Connection("controller.dq1", ("plant.dq1",)),
    Connection("controller.dq2", ("plant.dq2",)),
    Connection("controller.lam", ("plant.lam", "disturbances.force_noise")),
    Connection("plant.u1", ("controller.u1",), CONTROL_DELAY),
    Connection("plant.u2", ("controller.u2",), CONTROL_DELAY),
    Connection("plant.tau_d1", ("disturbances.tau_d1",)),
    Connection("plant.tau_d2", ("disturbances.tau_d2",)),
)

#: outputs the loop exposes without feeding another model: the signal table's columns (by name),
#: the controller's Jacobian and its force error (outputs of its FMU for other tools; the
#: table logs lam_err = lam_d - lam instead of lam_tilde = lam_d - lam_meas), and the plant's force
#: sensor lam_sensor (with constraint.sensor_bandwidth > 0 it is plant.lam through the sensor's
#: low-pass and takes plant.lam's place in controller.lam's connection: nfexp.fmu.sides.plant_read;
#: without a sensor it equals lam)
OUTLIST: tuple[str, ...] = tuple(
    [f"{s}.{n}" for s in ("controller", "plant") for n in SYSTEMS[s][1].names if n in SIGNAL_TABLE]
    + ["disturbances.tau_d1", "disturbances.tau_d2", "controller.J1", "controller.J2", "controller.lam_tilde",
       "plant.lam_sensor"])


def _split(ref: str) -> tuple[str, str]:
    system, _, name = ref.partition(".")
    return system, name


def check(connections=CONNECTIONS, systems=SYSTEMS, outlist=OUTLIST) -> list[str]:
    """Every problem of a declaration, one line each (empty: it is complete and consistent)."""
    problems = []
    fed: dict[str, int] = {}
    used = set(outlist)
    for c in connections:
        s, n = _split(c.sink)
        ins = systems.get(s, (None, None))[0]
        if ins is None or n not in ins or ins[n].causality != "input":
            problems.append(f"connection to {c.sink}: not an input of a system")
        fed[c.sink] = fed.get(c.sink, 0) + 1
        if c.delay not in ("", CONTROL_DELAY):
            problems.append(f"connection to {c.sink}: delay {c.delay!r} (none or {CONTROL_DELAY!r})")
        for src in c.sources:
            s, n = _split(src)
            outs = systems.get(s, (None, None))[1]
            if outs is None or n not in outs or outs[n].causality != "output":
                problems.append(f"connection to {c.sink}: {src} is not an output of a system")
            used.add(src)
    for s, (ins, outs) in systems.items():
        for v in ins or ():
            ref = f"{s}.{v.name}"
            if fed.get(ref, 0) == 0:
                problems.append(f"{ref}: an input that no connection feeds")
            elif fed[ref] > 1:
                problems.append(f"{ref}: an input fed by {fed[ref]} connections (sum the sources in one)")
        problems += [f"{s}.{v.name}: an output neither connected nor in the outlist" for v in outs
                     if f"{s}.{v.name}" not in used]
    return problems


def feeding(sink: str, source: str, connections=CONNECTIONS) -> list[tuple[str, str]]:
    """(input of ``sink``, output of ``source``) for every connection from one to the other, in
    the order of ``sink``'s inputs."""
    order = SYSTEMS[sink][0].names
    out = []
    for c in connections:
        s, n = _split(c.sink)
        if s != sink:
            continue
        out += [(n, _split(src)[1]) for src in c.sources if _split(src)[0] == source]
    return sorted(out, key=lambda pair: order.index(pair[0]))


def delay_of(sink: str, connections=CONNECTIONS) -> str:
    """The delay of the connection into ``sink`` ("system.input")."""
    return next(c.delay for c in connections if c.sink == sink)


def model_pairs() -> list[tuple[str, str, str, str]]:
    """(source system, output, sink system, input) of every connection between the two models (the
    controller's inputs first, then the plant's): the wiring of the FMU pair, whose models take the
    exogenous signals themselves (the plant FMU evaluates the experiment's disturbances)."""
    return [(src, o, sink, i) for sink, src in (("controller", "plant"), ("plant", "controller"))
            for i, o in feeding(sink, src)]


_PROBLEMS = check()
if _PROBLEMS:      # the declaration above is wrong: nothing may run on it
    raise ValueError("nfexp.wiring: " + "; ".join(_PROBLEMS))
