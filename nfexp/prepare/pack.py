"""Packing: a *resolved* experiment becomes the numeric blocks of each model.

This is the one place where config values become numbers (SI units, the force in lambda units).
The controller gets its parameter block (layout PC, from its nominal model, gains, rates and
references), its rule-base structure NF and its initial state z0 = [W, c, r]; the plant gets its
block (PP, the true geometry), its segment table (the true a1..a7 over time: payloads and
parameter changes) and its initial state; the disturbance source gets its event table and noise.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..config.schema import Experiment
from ..layout import (CONTROLLER_PARAMS, DISTURBANCE_KINDS, DISTURBANCE_TARGETS, DISTURBANCE_TABLE, DT, ELBOWS,
                      NF as NFC, PC, PLANT_PARAMS, PLANT_SEGMENTS, PP, SIGNALS, SUBSYSTEM_TABLE, TARGETS)
from ..models.controller import controller_calculated_parameters
from ..models.disturbances import NoiseStream
from ..models.geometry import elbow_geometry
from ..models.lumped import with_payload
from ..models.plant import plant_calculated_parameters
from ..models.reference import path_ref
from .rulebase import initial_rule_base


@dataclass
class ControllerBlocks:
    """The controller model's numbers: parameters P (PC), structure NF, initial state z0 (layout RS)."""

    P: np.ndarray
    NF: np.ndarray
    z0: np.ndarray

    @property
    def n_sub(self) -> int:
        return self.NF.shape[0]

    @property
    def n_rules(self) -> int:
        return self.z0.shape[0] // 5


@dataclass
class PlantBlocks:
    """The plant model's numbers: parameters P (PP), segment table SEG, initial state xp0."""

    P: np.ndarray
    SEG: np.ndarray
    xp0: np.ndarray


@dataclass
class DisturbanceBlocks:
    """The disturbance source: event table DIST and the noise streams (one per noise event, on a
    grid of spacing noise_dt; the loop takes their samples chunk by chunk)."""

    DIST: np.ndarray
    noise_dt: float
    streams: list


@dataclass
class Packed:
    """Everything a loop needs: the two models side by side, the disturbances, the step counts."""

    controller: ControllerBlocks
    plant: PlantBlocks
    disturbances: DisturbanceBlocks
    dt: float
    n_steps: int
    ctrl_every: int


@functools.lru_cache(maxsize=None)
def path_steps(path: str) -> tuple:
    """A dotted config path such as ``controller.gains.K_D[0]`` as its steps: names (str) and list
    indices (int); split once per path."""
    return tuple(int(p) if p.isdigit() else p for p in path.replace("]", "").replace("[", ".").split("."))


def _at(exp: Experiment, steps: tuple):
    cur = exp
    for part in steps:
        cur = cur[part] if type(part) is int else getattr(cur, part)
    return cur


def config_value(exp: Experiment, path: str):
    """The value at a dotted config path such as ``controller.gains.K_D[0]``."""
    return _at(exp, path_steps(path))


def _from_sources(layout, exp: Experiment) -> np.ndarray:
    """A parameter block with every slot that declares a config ``source`` filled from it."""
    P = np.zeros(len(layout))
    for i, steps, codes in _sourced(layout):
        val = _at(exp, steps)
        P[i] = codes[val] if codes is not None else float(val)
    return P


@functools.lru_cache(maxsize=None)
def _sourced(layout) -> tuple:
    """(slot, the steps of its config path, its codes) of every slot of ``layout`` that has a ``source``."""
    return tuple((i, path_steps(v.source), v.codes) for i, v in enumerate(layout) if v.source)


def _elbow(exp: Experiment) -> float:
    return 1.0 if exp.constraint.elbow == ELBOWS.names[0] else -1.0


def controller_params(exp: Experiment) -> np.ndarray:
    """The controller's parameter block (layout PC), its calculated parameters filled in."""
    P = _from_sources(CONTROLLER_PARAMS, exp)
    P[PC.a1:PC.a7 + 1] = exp.controller.model.lumped()
    P[PC.elbow] = _elbow(exp)
    pa, fo = exp.reference.path, exp.reference.force
    P[PC.phi_start], P[PC.phi_end] = pa.phi0, pa.phi1
    to_lam = 1.0 / (2.0 * exp.constraint.radius) if fo.unit == "N" else 1.0
    P[PC.lam_d_value] = fo.value * to_lam
    P[PC.force_amplitude] = fo.amplitude * to_lam
    P[PC.lam_d_start] = fo.start_value * to_lam
    P[PC.approach] = 1.0 if exp.simulation.initial.gap > 0 else 0.0
    P[PC.ap_phase] = 0.0 if exp.simulation.initial.gap > 0 else 1.0
    rg = exp.controller.regressor
    P[PC.Gamma11:PC.Gamma77 + 1] = np.asarray(rg.gamma_matrix(), dtype=float).ravel()
    big = np.finfo(float).max
    for i in range(7):
        lo, hi = rg.bounds.get(f"a{i + 1}", (-big, big))
        P[PC.a_lo1 + i], P[PC.a_hi1 + i] = lo, hi
    P[PC.normalise] = float(exp.controller.compensator.normalise)
    controller_calculated_parameters(P)
    return P


def initial_estimate(exp: Experiment, P: np.ndarray) -> np.ndarray:
    """a_hat(0) of the regressor law: zeros, the nominal a1..a7 (P) or as given."""
    ini = exp.controller.regressor.initial
    if ini == "zeros":
        return np.zeros(7)
    if ini == "nominal":
        return P[PC.a1:PC.a7 + 1].copy()
    return np.array(ini, dtype=float)


def controller_structure(exp: Experiment) -> np.ndarray:
    """The rule-base table NF (one row per subsystem, layout SUBSYSTEM_TABLE) of a resolved experiment."""
    subs = exp.controller.compensator.subsystems
    NF = np.zeros((len(subs), len(SUBSYSTEM_TABLE)), dtype=np.int64)
    first = 0
    for k, sub in enumerate(subs):
        n1, n2 = sub.inputs[0].n, sub.inputs[1].n
        NF[k, NFC.input1] = SIGNALS[sub.inputs[0].signal]
        NF[k, NFC.input2] = SIGNALS[sub.inputs[1].signal]
        NF[k, NFC.output] = sub.output - 1
        NF[k, NFC.target] = TARGETS[sub.target]
        NF[k, NFC.first] = first
        NF[k, NFC.n1], NF[k, NFC.n2] = n1, n2
        first += n1 * n2
    return NF


def pack_controller(exp: Experiment, P: np.ndarray | None = None) -> ControllerBlocks:
    """The controller's blocks; ``P``: its parameter block if the caller has it (a copy is kept)."""
    P = controller_params(exp) if P is None else P.copy()
    NF = controller_structure(exp)
    W0, C0, R0 = initial_rule_base(exp, NF, P)
    comp = exp.controller.compensator.type
    if comp not in ("neuro_fuzzy", "rbf"):
        W0[:] = 0.0
    if comp == "regressor":
        W0[:7] = initial_estimate(exp, P)
    return ControllerBlocks(P, NF, np.concatenate([W0, C0[:, 0], C0[:, 1], R0[:, 0], R0[:, 1]]))


def plant_segments(exp: Experiment) -> np.ndarray:
    """The true a1..a7 over time (layout PLANT_SEGMENTS): payloads and parameter changes, in time order."""
    pl = exp.plant
    a = list(pl.lumped())
    changes = sorted([(d.t, i, d) for i, d in enumerate(exp.disturbances) if d.type in ("payload", "parameter_change")],
                     key=lambda z: (z[0], z[1]))
    rows = [[-np.inf, *a]]
    for t, _, d in changes:
        if d.type == "payload":
            a = with_payload(a, d.mass, pl.l1, pl.l2, pl.g)
        else:
            a = list(a)
            for name, f in d.scale.items():
                a[int(name[1]) - 1] *= f
        rows.append([t, *a])
    return np.array(rows, dtype=float).reshape(-1, len(PLANT_SEGMENTS))


def pack_plant(exp: Experiment, Pc: np.ndarray) -> PlantBlocks:
    """The plant's blocks; it starts with its tip at the reference's start (true geometry), offset
    by ``simulation.initial`` along and off the constraint."""
    P = _from_sources(PLANT_PARAMS, exp)
    P[PP.elbow] = _elbow(exp)
    plant_calculated_parameters(P)
    ini = exp.simulation.initial
    phi0, _, _ = path_ref(0.0, Pc)
    theta0 = phi0 + P[PP.theta_offset] + ini.theta_error
    delta = P[PP.delta]
    if ini.gap > 0:   # off the surface: the same polar angle at |tip| = R + gap (eq. 2.7 on that circle)
        delta, _, _, off = elbow_geometry(P[PP.l1], P[PP.l2], exp.constraint.radius + ini.gap, P[PP.elbow])
        theta0 = phi0 + off + ini.theta_error
    xp0 = np.array([theta0, theta0 - (delta + ini.constraint_offset), ini.dtheta, ini.dtheta])
    return PlantBlocks(P, plant_segments(exp), xp0)


def noise_seed(exp: Experiment, d) -> list[int]:
    """SeedSequence entropy of a noise event: the experiment's seed and the event's identity.

    The identity is its type and target and its own ``seed`` (see
    :func:`nfexp.config.schema.noise_identity`), never its place in the list.
    """
    kind = DISTURBANCE_KINDS[d.type]
    target = DISTURBANCE_TARGETS[f"joint{d.joint}"] if d.type == "torque_noise" else DISTURBANCE_TARGETS["force_sensor"]
    return [exp.seed, kind, target] + ([] if d.seed is None else [1, d.seed])


def pack_disturbances(exp: Experiment) -> DisturbanceBlocks:
    """The event table and the noise streams on the RK4 stage grid (dt / 2) from t = 0."""
    sim = exp.simulation
    noise_dt = sim.dt / 2.0
    rows, streams = [], []
    for d in exp.disturbances:
        if d.type in ("payload", "parameter_change"):
            continue
        row = np.zeros(len(DISTURBANCE_TABLE))
        row[DT.kind] = DISTURBANCE_KINDS[d.type]
        row[DT.t_start] = d.t_start
        row[DT.t_end] = np.inf if d.t_end is None else d.t_end
        row[DT.noise_row] = -1
        if d.type == "force_noise":
            row[DT.target] = DISTURBANCE_TARGETS["force_sensor"]
        else:
            row[DT.target] = DISTURBANCE_TARGETS[f"joint{d.joint}"]
        if d.type == "torque_step":
            row[DT.amplitude] = d.amplitude
        elif d.type == "torque_sine":
            row[DT.amplitude], row[DT.frequency], row[DT.phase] = d.amplitude, d.frequency, d.phase
        else:
            row[DT.noise_row] = len(streams)
            streams.append(NoiseStream(noise_seed(exp, d), d.bandwidth, noise_dt))
            rms = d.rms
            if d.type == "force_noise" and d.unit == "N":
                rms = d.rms / (2.0 * exp.constraint.radius)
            row[DT.amplitude] = rms
        rows.append(row)
    DIST = np.array(rows, dtype=float).reshape(-1, len(DISTURBANCE_TABLE))
    return DisturbanceBlocks(DIST, noise_dt, streams)


def steps_of(exp: Experiment) -> int:
    return int(round(exp.simulation.t_end / exp.simulation.dt))


def pack(exp: Experiment, P: np.ndarray | None = None) -> Packed:
    """Turn a *resolved* experiment into the blocks of the controller, the plant and the disturbances
    (``P``: the controller's parameter block, :func:`controller_params`, if the caller has it)."""
    sim = exp.simulation
    ctl = pack_controller(exp, P)
    n_steps = steps_of(exp)
    cdt = sim.controller_dt if sim.controller_dt is not None else sim.dt
    ctrl_every = max(1, int(round(cdt / sim.dt)))
    return Packed(ctl, pack_plant(exp, ctl.P), pack_disturbances(exp), sim.dt, n_steps, ctrl_every)
