"""Each model's FMI interface, derived from :mod:`nfexp.layout` and a packed experiment.

A :class:`ModelSpec` lists the FMU's variables in value-reference order: the independent time,
the inputs, the outputs, the parameters (with the experiment's values as start values), the
initial state and, for the controller, the rule base now (local variables, so it can be read
out).  Every name, unit and description comes from the layout; the C header (:mod:`.cgen`) and
the modelDescription.xml (:mod:`.describe`) are both made from this one list.

Exchange semantics (docs/fmu.md "The exchange scheme"): ``doStep(t, h)`` advances the state over
[t, t + h] with the inputs held; the plant's outputs are evaluated from its current inputs, state
and time when read; so are the controller's when it is exported with ``simulation.delay: 0``
(u depends directly on the measured lam), while with ``delay: 1`` it computes its outputs in
doStep from the inputs at the step's start and holds them (one period of computational delay,
no direct feedthrough).  :data:`CONTROLLER_DEPENDS` and :data:`PLANT_DEPENDS` declare which inputs
each output depends on directly (the ModelStructure); a test checks them against the Python
models by perturbing each input.
"""
from __future__ import annotations

import hashlib
import json
import uuid
from dataclasses import dataclass, field

import numpy as np

from ..prepare.pack import Packed
from ..layout import (CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, CONTROLLER_PARAMS, CO, CO_N, DISTURBANCE_KINDS,
                      DISTURBANCE_TABLE, DT, GHAT_DOC, LIMITS, NF as NFC, PLANT_INPUTS, PLANT_OUTPUTS, PLANT_PARAMS,
                      PLANT_ME_STATES, PLANT_SEGMENTS, PLANT_STATES, PP, RULE_STATE, TRACKING, rulebase_names)
from ..models.disturbances import disturbance
from ..models.plant import plant_segment, plant_solve
from ..sim.loops import approach_start, closed_loop, workspace
from .units import inverse, inverse_time

CONTROLLER_ID = "NFController"
PLANT_ID = "NFPlant"

#: what each tracking signal depends on among the controller's inputs (eq. 3.1 with theta = q1)
_TRACK_DEPS = {"theta": {"q1"}, "dtheta": {"dq1"}, "v": {"q1"}, "dv": {"dq1"}, "e": {"q1"}, "de": {"dq1"},
               "s": {"q1", "dq1"}, "theta_d": set(), "dtheta_d": set(), "ddtheta_d": set()}
_COMP = {"q1", "dq1"}   # f_hat and every ghat_k: a function of tracking signals (any compensator)

#: controller output -> the inputs it depends on directly (eq. 3.5: u is affine in lam;
#: J depends on q1 - q2; nothing depends on dq2, which only enters J'q')
CONTROLLER_DEPENDS: dict[str, set[str]] = {
    **_TRACK_DEPS,
    "phi_d": set(), "lam_d": set(), "lam_tilde": {"lam"},
    "uc1": _COMP, "uc2": _COMP, "upd1": {"q1", "dq1"}, "upd2": {"q1", "dq1"},
    "uf1": {"q1", "q2", "lam"}, "uf2": {"q1", "q2", "lam"}, "ur1": {"q1", "dq1"}, "ur2": {"q1", "dq1"},
    "u1": {"q1", "q2", "dq1", "lam"}, "u2": {"q1", "q2", "dq1", "lam"},
    "E1": {"q1", "q2", "dq1", "lam"}, "E2": {"q1", "q2", "dq1", "lam"},
    "W_norm": set(), "J1": {"q1", "q2"}, "J2": {"q1", "q2"}, "lam_meas": {"lam"}, "phase": set(),
}
GHAT_DEPENDS = _COMP
#: the approach phase on top (simulation.initial.gap > 0): the approach law's force term reads the radial
#: rate J_c q' / (2 r), so dq2 too, and the phase the measured force (contact detected at this tick)
_ALL = {"q1", "q2", "dq1", "dq2", "lam"}
APPROACH_DEPENDS = {"uf1": _ALL, "uf2": _ALL, "u1": _ALL, "u2": _ALL, "phase": {"lam"}}

#: the regressor law (issue 19) reads the measured q2, dq2 too: f_hat = Y(q, q', L v, L dv) a_hat
#: (every ghat_k declared on all four joint inputs, a superset for g3 and g6, which FMI allows)
_REG = {"q1", "q2", "dq1", "dq2"}
REGRESSOR_DEPENDS: dict[str, set[str]] = {**CONTROLLER_DEPENDS, "uc1": _REG, "uc2": _REG,
                                          "u1": _REG | {"lam"}, "u2": _REG | {"lam"}}


def controller_depends(compensator: str, approach: bool = False) -> tuple[dict[str, set[str]], set[str]]:
    """(output -> inputs it depends on, the ghat_k's inputs) for a compensator type, with or without
    the approach phase."""
    out, ghat = (REGRESSOR_DEPENDS, _REG) if compensator == "regressor" else (CONTROLLER_DEPENDS, GHAT_DEPENDS)
    if approach:
        out = {k: v | APPROACH_DEPENDS.get(k, set()) for k, v in out.items()}
    return out, ghat

#: plant output -> inputs it depends on directly: the KKT solve gives q'' and lam from u and tau_d
_KKT = {"u1", "u2", "tau_d1", "tau_d2"}
PLANT_DEPENDS: dict[str, set[str]] = {
    "q1": set(), "q2": set(), "dq1": set(), "dq2": set(), "ddq1": _KKT, "ddq2": _KKT, "lam": _KKT,
    "x": set(), "y": set(), "h": set(), "phi": set(), "F_tip": _KKT,
    "lam_sensor": _KKT,   # lam itself with an ideal sensor (constraint.sensor_bandwidth 0)
}

#: controller parameters that may change during a run (FMI variability "tunable"): the gains,
#: rates, robust constants and the nominal model; the references and codes are fixed
CONTROLLER_TUNABLE = {f"a{i}" for i in range(1, 8)} | {
    "l1", "l2", "K_D1", "K_D2", "Lambda", "K_F", "F_W", "F_c", "F_r", "k", "gamma", "adapt_W", "adapt_c",
    "adapt_r", "K_z", "W_max", "eps", "sigma_a"} | {f"a_{b}{i}" for b in ("lo", "hi") for i in range(1, 8)} | {
    f"Gamma{i}{j}" for i in range(1, 8) for j in range(1, 8)}   # the regressor law's, read in its derivative
PLANT_TUNABLE = {"alpha", "beta"}

#: the FMI interfaces an FMU can carry: co-simulation (its own solver) and model exchange (the
#: importer's solver integrates the states); the plant carries both in one archive by default
KINDS = ("cs", "me")
_X = set(PLANT_STATES.names)
#: model exchange: what each plant output and state derivative depends on among the states (the FMI
#: knowns; the inputs are PLANT_DEPENDS and, for a derivative, in its own entry); each state output is its
#: own state
PLANT_STATE_DEPENDS: dict[str, set[str]] = {
    "q1": {"q1"}, "q2": {"q2"}, "dq1": {"dq1"}, "dq2": {"dq2"}, "ddq1": _X, "ddq2": _X, "lam": _X,
    "x": {"q1", "q2"}, "y": {"q1", "q2"}, "h": {"q1", "q2"}, "phi": {"q1", "q2"}, "F_tip": _X, "lam_sensor": _X,
    "der(q1)": {"dq1"}, "der(q2)": {"dq2"}, "der(dq1)": _X | _KKT, "der(dq2)": _X | _KKT,
}
#: ... with a force-sensor model (constraint.sensor_bandwidth > 0: the fifth state, layout PLANT_ME_STATES):
#: lam_sensor is that state, and der(lam_sensor) = 2 pi f_b (lam - lam_sensor) reads lam (the states, the inputs)
PLANT_SENSOR_STATE_DEPENDS: dict[str, set[str]] = {
    **PLANT_STATE_DEPENDS, "lam_sensor": {"lam_sensor"}, "der(lam_sensor)": _X | {"lam_sensor"} | _KKT,
}


def plant_me_states(sensor: bool) -> tuple[str, ...]:
    """The model-exchange plant's continuous states (layout PLANT_ME_STATES; its outputs of the same names):
    q1, q2, dq1, dq2, and lam_sensor with a force-sensor model (constraint.sensor_bandwidth > 0)."""
    names = PLANT_ME_STATES.names
    return tuple(names if sensor else names[:len(PLANT_STATES)])


@dataclass
class FmuVar:
    """One FMI variable: name, value reference, type and causality, where the C model keeps it."""

    name: str
    vr: int
    type: str                  # Real | Integer
    causality: str             # independent | parameter | calculatedParameter | input | output | local
    variability: str           # fixed | tunable | continuous
    kind: str                  # TIME PARAM START STATE INPUT OUTPUT SEG EXTRA INT DER DIST LIMIT (the C slot kind)
    index: int
    start: float | None = None
    unit: str = ""
    description: str = ""
    depends: tuple[str, ...] | None = None   # outputs: the inputs they depend on directly
    ours: str = ""             # our (layout) name, when renamed
    range: tuple[float, float] | None = None   # min, max in the description (codes, the elbow branch)
    derivative: str | None = None   # model exchange: the name of the state this variable is the derivative of

    @property
    def initial(self) -> str | None:
        if self.causality in ("parameter", "input"):
            return "exact" if self.causality == "parameter" else None
        if self.causality in ("output", "calculatedParameter", "local"):
            return "calculated"
        return None


@dataclass
class ModelSpec:
    """An FMU's interface: identifier, variables (value-reference order), sizes, the rule-base table."""

    model: str                 # controller | plant
    identifier: str
    description: str
    vars: list[FmuVar]
    sizes: dict
    nf: np.ndarray | None = None
    token: str = ""
    experiment: dict = field(default_factory=dict)   # start/stop/step of the DefaultExperiment
    kinds: tuple[str, ...] = ("cs",)   # the FMI interfaces: cs, me (KINDS)

    @property
    def me(self) -> bool:
        return "me" in self.kinds

    @property
    def states(self) -> list[FmuVar]:
        """Model exchange: the continuous states, in the order of their derivatives."""
        return [self.by_name(v.derivative) for v in self.vars if v.derivative]

    def by_name(self, name: str) -> FmuVar:
        for v in self.vars:
            if v.name == name:
                return v
        raise KeyError(name)

    def of(self, causality: str) -> list[FmuVar]:
        return [v for v in self.vars if v.causality == causality]


class _Builder:
    def __init__(self, rename):
        self.vars: list[FmuVar] = []
        self.rename = dict(rename or {})

    def add(self, name, type_, causality, variability, kind, index, start=None, unit="", description="", depends=None):
        fmi_name = self.rename.get(name, name)
        dep = None if depends is None else tuple(self.rename.get(d, d) for d in depends)
        self.vars.append(FmuVar(fmi_name, len(self.vars), type_, causality, variability, kind, int(index),
                                None if start is None else float(start), unit, description, dep, name))


def _code_ranges() -> dict[str, tuple[float, float]]:
    """min and max of the parameters that hold a code (or the elbow branch): what the FMU accepts at
    initialisation (fmu/*.c, check_parameters), written into the description."""
    from .. import layout as L

    return {"compensator": (0, len(L.COMPENSATORS.names) - 1), "path_profile": (0, len(L.PATH_PROFILES.names) - 1),
            "path_motion": (0, len(L.PATH_MOTIONS.names) - 1), "force_profile": (0, len(L.FORCE_PROFILES.names) - 1),
            "constraint": (0, len(L.CONSTRAINTS.names) - 1), "elbow": (-1, 1)}


def _code_names() -> dict[str, list[str]]:
    """The names of each code's values, in code order (the elbow branch: -1 up, +1 down)."""
    from .. import layout as L

    return {"compensator": list(L.COMPENSATORS.names), "path_profile": list(L.PATH_PROFILES.names),
            "path_motion": list(L.PATH_MOTIONS.names), "force_profile": list(L.FORCE_PROFILES.names),
            "constraint": list(L.CONSTRAINTS.names)}


def _with_ranges(vars_: list[FmuVar]) -> list[FmuVar]:
    """The codes and the elbow branch as Integer parameters (an FMI Integer, kept in a Real slot of
    the C model: T_CODE) with their range, and their values named in the description."""
    ranges = _code_ranges()
    names = _code_names()
    for v in vars_:
        if v.causality == "parameter" and v.ours in ranges:
            v.range = ranges[v.ours]
            v.type = "Integer"
            v.unit = ""
            if v.ours in names:
                v.description = (f"{v.description} ({', '.join(f'{i} {n}' for i, n in enumerate(names[v.ours]))})"
                                 if v.description else ", ".join(f"{i} {n}" for i, n in enumerate(names[v.ours])))
    return vars_


def noise_table(pk: Packed, n_steps: int) -> np.ndarray:
    """The unit-RMS noise of every stream on the grid dt / 2 from t = 0 over n_steps steps.

    The same samples, in the same order, as the chunked loops take (:class:`nfexp.sim.Simulation`);
    it consumes the streams, so it is called once on a fresh pack.
    """
    streams = pk.disturbances.streams
    if not streams:
        return np.zeros((0, 1))
    return np.array([s.take(2 * n_steps + 1) for s in streams])


def initial_exchange(pk: Packed, NOISE: np.ndarray | None = None) -> dict:
    """The consistent start of the loop at t = 0, from the Python models.

    u0: the controller's output with the algebraic loop through the measured force solved
    exactly (:func:`nfexp.sim.loops.closed_loop`); lam_meas0: the force the plant gives under u0
    (plus sensor noise) - what the controller measures at t = 0.  These are the start values of
    the plant's and the controller's inputs, so any master (whether or not it exchanges values
    during initialisation) starts the two FMUs consistently.  A run that starts off the surface
    starts in the approach phase (as ``nfexp run``'s loops: the approach state reset first).
    """
    ctl, pl, di = pk.controller, pk.plant, pk.disturbances
    a, Rw, yc, _, _, _ = workspace(ctl.n_rules, ctl.n_sub, 4 + ctl.z0.shape[0])
    dz = np.zeros(ctl.z0.shape[0])
    xp = pl.xp0.copy()
    if NOISE is None:   # the first samples of the noise streams (this consumes them: a fresh pack)
        NOISE = noise_table(pk, 1)
    P = ctl.P.copy()    # (the approach state is the loop's: the pack's block stays as packed)
    approach_start(xp, P)
    _, _, _, _, td1, td2, noise = closed_loop(0.0, xp, ctl.z0.copy(), P, ctl.NF, pl.P, pl.SEG, di.DIST, NOISE,
                                              di.noise_dt, 0.0, a, Rw, yc, dz)
    u1, u2 = float(yc[CO.u1]), float(yc[CO.u2])
    plant_segment(0.0, pl.SEG, a)
    lam = plant_solve(a, pl.P, xp[0], xp[1], xp[2], xp[3], u1, u2, td1, td2, 0.0, 0.0)[2]
    return {"u1": u1, "u2": u2, "tau_d1": float(td1), "tau_d2": float(td2), "q1": float(xp[0]), "q2": float(xp[1]),
            "dq1": float(xp[2]), "dq2": float(xp[3]), "lam": float(lam + noise)}


#: the disturbance kinds the plant FMU evaluates itself, from parameters, at its own RK4 stage times
#: (as ``nfexp run`` does); the others (torque_noise) reach it through its tau_d inputs, held
PLANT_TORQUE_KINDS = ("torque_step", "torque_sine")
#: the columns of a torque event the plant FMU takes as parameters torque_<j>.<column>
TORQUE_COLUMNS = tuple(c for c in DISTURBANCE_TABLE.names if c != "noise_row")
_TORQUE_UNITS = {"kind": "", "target": "", "t_start": "s", "t_end": "s", "amplitude": "N m", "frequency": "Hz",
                 "phase": "rad"}
_TORQUE_DOC = {"kind": "code: 0 torque_step, 1 torque_sine", "target": "code: 0 joint 1 (tau_d1), 1 joint 2 (tau_d2)",
               "t_start": "on from", "t_end": "off from (1.7976931348623157e308: never)",
               "amplitude": "step value or sine amplitude", "frequency": "sine frequency",
               "phase": "sine phase at t_start"}


def plant_torque_rows(DIST: np.ndarray) -> list[int]:
    """Rows of the disturbance table (layout DT) that the plant FMU evaluates itself."""
    codes = {DISTURBANCE_KINDS[k] for k in PLANT_TORQUE_KINDS}
    return [r for r in range(DIST.shape[0]) if int(DIST[r, DT.kind]) in codes]


def held_disturbances(DIST: np.ndarray) -> np.ndarray:
    """The disturbance table without the rows the plant FMU evaluates itself: what the master
    still feeds to its tau_d inputs (noise torques) and adds to the measured force (force noise)."""
    keep = [r for r in range(DIST.shape[0]) if r not in plant_torque_rows(DIST)]
    return np.ascontiguousarray(DIST[keep]).reshape(len(keep), DIST.shape[1])


def plant_torque_names(DIST: np.ndarray) -> list[str]:
    """The plant FMU's parameters of its torque events (torque_<j>.<column>)."""
    return [f"torque_{j + 1}.{c}" for j in range(len(plant_torque_rows(DIST))) for c in TORQUE_COLUMNS]


def _token(identifier: str, vars_: list[FmuVar], sizes: dict, nf) -> str:
    h = hashlib.sha256(identifier.encode())
    h.update(json.dumps([(v.name, v.vr, v.type, v.causality, v.variability, v.kind, v.index)
                         + ((v.derivative,) if v.derivative else ()) for v in vars_]).encode())
    h.update(json.dumps(sizes, sort_keys=True).encode())
    if nf is not None:
        h.update(np.ascontiguousarray(nf, dtype=np.int64).tobytes())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16])) + "}"


def _experiment(exp, pk: Packed) -> dict:
    h = pk.dt * pk.ctrl_every
    return {"startTime": 0.0, "stopTime": float(exp.simulation.t_end), "stepSize": h}


def controller_spec(exp, pk: Packed, rename: dict | None = None, noise: np.ndarray | None = None) -> ModelSpec:
    """The controller FMU's interface for a resolved experiment and its packed blocks (``noise``:
    its :func:`noise_table`, when the pack's streams must not be consumed)."""
    ctl = pk.controller
    start = initial_exchange(pk, noise)
    delay = int(exp.simulation.delay)
    out_deps, ghat_deps = controller_depends(exp.controller.compensator.type, exp.simulation.initial.gap > 0)
    deps = (lambda name: []) if delay else (  # noqa: E731 - delay 1: outputs held, no feedthrough
        lambda name: sorted(ghat_deps if name.startswith("ghat_") else out_deps[name]))
    b = _Builder(rename)
    b.add("time", "Real", "independent", "continuous", "TIME", 0, unit="s", description="time")
    for i, v in enumerate(CONTROLLER_INPUTS):
        b.add(v.name, "Real", "input", "continuous", "INPUT", i, start[v.name], v.unit, v.description)
    for i, v in enumerate(CONTROLLER_OUTPUTS):
        b.add(v.name, "Real", "output", "continuous", "OUTPUT", i, None, v.unit, v.description, deps(v.name))
    for k in range(ctl.n_sub):
        b.add(f"ghat_{k + 1}", "Real", "output", "continuous", "OUTPUT", CO_N + k, None, GHAT_DOC[0],
              GHAT_DOC[1].replace("k (", f"{k + 1} ("), deps(f"ghat_{k + 1}"))
    for i, v in enumerate(CONTROLLER_PARAMS):
        if v.causality == "local":      # the loops' own state (the approach phase): not an FMU variable
            continue
        calc = v.causality == "calculatedParameter"
        var = "tunable" if (v.name in CONTROLLER_TUNABLE or calc) else "fixed"
        b.add(v.name, "Real", v.causality, var, "PARAM", i, None if calc else ctl.P[i], v.unit, v.description)
    _add_limits(b, "controller", exp.simulation.limits)
    NR = ctl.n_rules
    sizes_r = [int(r[NFC.n1] * r[NFC.n2]) for r in ctl.NF]
    names = rulebase_names(sizes_r)[1:]
    units = _rule_units(ctl.NF)
    for i, n in enumerate(names):
        blk = RULE_STATE.vars[i // NR]
        b.add(f"init.{n}", "Real", "parameter", "fixed", "START", i, ctl.z0[i], units[i],
              f"initial {blk.description}")
    for i, n in enumerate(names):
        blk = RULE_STATE.vars[i // NR]
        b.add(n, "Real", "local", "continuous", "STATE", i, None, units[i], f"now: {blk.description}")
    sizes = {"N_SUB": ctl.n_sub, "N_RULES": NR, "CONTROLLER_DELAY": delay}
    timing = ("outputs computed in doStep from the inputs at its start and held until the next step "
              "(one period of computational delay, no direct feedthrough)" if delay else
              "outputs evaluated from the current inputs, state and time when read (u depends directly on lam)")
    spec = ModelSpec("controller", CONTROLLER_ID,
                     f"nfexp neuro-fuzzy hybrid position/force controller of experiment {exp.name!r} "
                     f"(eqs. 3.1, 3.5, 4.2-4.10); references generated inside; {timing}", _with_ranges(b.vars), sizes,
                     ctl.NF.copy(),
                     experiment=_experiment(exp, pk))
    spec.token = _token(spec.identifier, spec.vars, sizes, spec.nf)
    return spec


#: the divergence limits each FMU checks, of :data:`nfexp.layout.LIMITS` (the declaration the loops
#: of nfexp run read too): FMU parameter ``max_<name>``, slot ``LM_<name>`` of the C model's LIM array
LIMITS_CHECKED = {"controller": ("control", "weights"), "plant": ("speed", "force")}
_LIMIT_WHEN = {"control": "an output evaluation fails (error status) when |u1| or |u2| exceeds this",
               "weights": "an output evaluation fails (error status) when ||W|| exceeds this",
               "speed": "the step fails (error status) when |dq| exceeds this or the state turns non-finite",
               "force": "an output evaluation fails (error status) when |lam| exceeds this"}


def _add_limits(b, model: str, limits) -> None:
    """The FMU parameters ``max_<name>`` of the limits ``model`` checks, from simulation.limits."""
    for name in LIMITS_CHECKED[model]:
        v = LIMITS.vars[LIMITS.position(name)]
        b.add(f"max_{name}", "Real", "parameter", "fixed", "LIMIT", LIMITS.position(name),
              float(getattr(limits, name)), v.unit, f"{v.description} ({v.source}): {_LIMIT_WHEN[name]}")


def _rule_units(NF) -> list[str]:
    """Units of the rule-base entries, block by block: W in N m, c in its input's unit, r in 1/unit."""
    per_rule = []
    for row in NF:
        u1 = TRACKING.vars[int(row[NFC.input1])].unit
        u2 = TRACKING.vars[int(row[NFC.input2])].unit
        per_rule += [(u1, u2)] * int(row[NFC.n1] * row[NFC.n2])
    out = []
    out += [RULE_STATE["W"].unit] * len(per_rule)
    out += [a for a, _ in per_rule]
    out += [b_ for _, b_ in per_rule]
    out += [inverse(a) for a, _ in per_rule]
    out += [inverse(b_) for _, b_ in per_rule]
    return out


def plant_spec(exp, pk: Packed, rename: dict | None = None, noise: np.ndarray | None = None,
               kinds: tuple[str, ...] = KINDS) -> ModelSpec:
    """The plant FMU's interface: inputs u, tau_d; outputs q, dq, lam, tip, h, F_tip, lam_sensor; its parameters;
    with model exchange (``"me" in kinds``) the derivatives der(q1) .. der(dq2) of its states q1 .. dq2, and
    der(lam_sensor) of the force sensor's state lam_sensor with constraint.sensor_bandwidth > 0."""
    pl, di = pk.plant, pk.disturbances
    if noise is None:
        noise = noise_table(pk, 1)
    start = initial_exchange(pk, noise)
    # the tau_d inputs take what the plant does not evaluate itself (torque noise): their start
    held = held_disturbances(di.DIST)
    start["tau_d1"], start["tau_d2"], _ = (float(x) for x in disturbance(0.0, held, noise, di.noise_dt, 0.0))
    b = _Builder(rename)
    b.add("time", "Real", "independent", "continuous", "TIME", 0, unit="s", description="time")
    for i, v in enumerate(PLANT_INPUTS):
        desc = v.description + (" (added to the torque events the plant evaluates itself)"
                                if v.name.startswith("tau_d") else "")
        b.add(v.name, "Real", "input", "continuous", "INPUT", i, start[v.name], v.unit, desc)
    sensor = bool(pl.P[PP.sensor_bandwidth] > 0.0)
    for i, v in enumerate(PLANT_OUTPUTS):
        # with a sensor model lam_sensor is the sensor's state: it depends on no input directly
        deps = set() if (sensor and v.name == "lam_sensor") else PLANT_DEPENDS[v.name]
        b.add(v.name, "Real", "output", "continuous", "OUTPUT", i, None, v.unit, v.description, sorted(deps))
    for i, v in enumerate(PLANT_PARAMS):
        calc = v.causality == "calculatedParameter"
        var = "tunable" if v.name in PLANT_TUNABLE else "fixed"
        b.add(v.name, "Real", v.causality, var, "PARAM", i, None if calc else pl.P[i], v.unit, v.description)
    nseg = pl.SEG.shape[0]
    ncol = len(PLANT_SEGMENTS)
    for r in range(nseg):
        for c, col in enumerate(PLANT_SEGMENTS):
            if r == 0 and c == 0:
                continue  # the first row holds from -inf
            name = col.name if r == 0 else f"change_{r}.{col.name}"
            desc = (f"true lumped {col.name} (eq. 2.5) from t = 0" if r == 0 else
                    (f"time of change {r} (payload or parameter change)" if c == 0 else
                     f"true lumped {col.name} from change {r} on"))
            b.add(name, "Real", "parameter", "fixed", "SEG", r * ncol + c, pl.SEG[r, c], col.unit, desc)
    for i, v in enumerate(PLANT_STATES):
        b.add(f"{v.name}_0", "Real", "parameter", "fixed", "START", i, pl.xp0[i], v.unit, f"initial {v.description}")
    _add_limits(b, "plant", exp.simulation.limits)
    b.add("dt", "Real", "parameter", "fixed", "EXTRA", 0, pk.dt, "s",
          "the RK4 step: doStep(t, h) steps from t on the grid t + i dt when h is a multiple of dt (the time "
          "grid of nfexp run), else in ceil(h / dt) equal steps")
    rows = plant_torque_rows(di.DIST)
    for j, r in enumerate(rows):
        for c in TORQUE_COLUMNS:
            val = float(di.DIST[r, DISTURBANCE_TABLE.position(c)])
            b.add(f"torque_{j + 1}.{c}", "Real", "parameter", "fixed", "DIST", j * len(DISTURBANCE_TABLE) + DISTURBANCE_TABLE.position(c),
                  val if np.isfinite(val) else float(np.finfo(float).max), _TORQUE_UNITS[c],
                  f"torque event {j + 1} (evaluated at every RK4 stage time, eq. 2.5): {_TORQUE_DOC[c]}")
    if "me" in kinds:   # appended: the value references above are those of a co-simulation-only FMU
        for i, x in enumerate(plant_me_states(sensor)):
            st = b.vars[[v.ours for v in b.vars].index(x)]
            what = (" (the force sensor's first-order low-pass: 2 pi sensor_bandwidth (lam - lam_sensor))"
                    if x == "lam_sensor" else "")
            b.add(f"der({x})", "Real", "local", "continuous", "DER", i, None, inverse_time(st.unit),
                  f"derivative of the state {st.name}{what} (model exchange)")
            b.vars[-1].derivative = st.name
    sizes = {"N_SEG": nseg, "N_TD": len(rows)}
    spec = ModelSpec("plant", PLANT_ID,
                     f"nfexp constrained two-link arm of experiment {exp.name!r} (eqs. 2.1-2.6; KKT with "
                     "Baumgarte stabilisation, RK4)", _with_ranges(b.vars), sizes, None,
                     experiment=_experiment(exp, pk), kinds=tuple(k for k in KINDS if k in kinds))
    spec.token = _token(spec.identifier, spec.vars, sizes, None)
    return spec
