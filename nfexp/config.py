"""Experiment files: the pydantic v2 schema, loading, ``--set`` overrides and resolution.

Every field carries its unit in its description (SI throughout; angles in rad unless a
field name ends in ``_deg``).  The schema is the contract that the rest of nfexp (sweeps,
FMU export) builds on; ``nfexp schema`` prints it as JSON Schema and ``nfexp schema
--markdown`` as the reference table that the README carries.

Loading never raises a traceback at the user: :func:`load_experiment` collects every
problem as a :class:`ConfigProblem` (path, value, reason, file line) and raises one
:class:`ConfigError` holding them all.
"""
from __future__ import annotations

import math
import re
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

# ----------------------------------------------------------------------------- helpers


class Strict(BaseModel):
    """Base of every section: unknown keys are errors, numbers are finite, booleans are not numbers."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_bool(cls, data):
        # YAML reads true/false/yes/no/on/off as booleans, which pydantic would take as 1/0:
        # outside bool fields, wrap them so that they fail validation (reported as such)
        if isinstance(data, dict):
            data = dict(data)
            for name, v in data.items():
                fld = cls.model_fields.get(name) if isinstance(name, str) else None
                if fld is None or fld.annotation is bool:
                    continue
                if isinstance(v, bool):
                    data[name] = _Bool(v)
                elif isinstance(v, (list, tuple)):
                    data[name] = [_Bool(x) if isinstance(x, bool) else x for x in v]
                elif isinstance(v, dict) and typing.get_origin(fld.annotation) is dict:
                    data[name] = {k: _Bool(x) if isinstance(x, bool) else x for k, x in v.items()}
        return data


@dataclass(frozen=True)
class _Bool:
    """A YAML boolean given where a number or a name is expected (never validates)."""

    value: bool


def F(default: Any = ..., unit: str = "", **kw) -> Any:
    """A field whose description is prefixed by its unit (for the reference table)."""
    desc = kw.pop("description", "")
    extra = {"unit": unit} if unit else {}
    return Field(default, description=desc, json_schema_extra=extra or None, **kw)


# ----------------------------------------------------------------------------- plant


class Plant(Strict):
    """Two-link arm in absolute joint angles (paper eq. 2.5).

    Give the physical data (``m1, m2`` and optionally ``lc1, lc2, I1, I2``) or the seven
    lumped parameters ``a1..a7`` directly; ``l1, l2`` are always needed for the kinematics.
    """

    m1: Optional[float] = F(None, "kg", gt=0, description="mass of link 1 (default 1.0 when a1..a7 are not given)")
    m2: Optional[float] = F(None, "kg", gt=0, description="mass of link 2 (default 0.8 when a1..a7 are not given)")
    l1: float = F(0.4, "m", gt=0, description="length of link 1")
    l2: float = F(0.3, "m", gt=0, description="length of link 2")
    lc1: Optional[float] = F(None, "m", ge=0, description="joint 1 to centre of mass of link 1 (default l1/2)")
    lc2: Optional[float] = F(None, "m", ge=0, description="joint 2 to centre of mass of link 2 (default l2/2)")
    I1: Optional[float] = F(None, "kg m^2", ge=0, description="inertia of link 1 about its centre of mass (default m1*l1^2/12)")
    I2: Optional[float] = F(None, "kg m^2", ge=0, description="inertia of link 2 about its centre of mass (default m2*l2^2/12)")
    b1: Optional[float] = F(None, "N m s", ge=0, description="viscous friction on q1 (a4; default 0.2)")
    b2: Optional[float] = F(None, "N m s", ge=0, description="viscous friction on q2 (a5; default 0.2)")
    g: float = F(9.81, "m/s^2", ge=0, description="gravity (acts along -y)")
    a1: Optional[float] = F(None, "kg m^2", description="lumped a1 = m1 lc1^2 + I1 + m2 l1^2 (give all of a1..a7 or none)")
    a2: Optional[float] = F(None, "kg m^2", description="lumped a2 = m2 l1 lc2")
    a3: Optional[float] = F(None, "kg m^2", description="lumped a3 = m2 lc2^2 + I2")
    a4: Optional[float] = F(None, "N m s", description="lumped a4 = b1")
    a5: Optional[float] = F(None, "N m s", description="lumped a5 = b2")
    a6: Optional[float] = F(None, "N m", description="lumped a6 = (m1 lc1 + m2 l1) g")
    a7: Optional[float] = F(None, "N m", description="lumped a7 = m2 lc2 g")

    @model_validator(mode="after")
    def _fill(self):
        a_given = [getattr(self, f"a{i}") is not None for i in range(1, 8)]
        phys = ["m1", "m2", "lc1", "lc2", "I1", "I2", "b1", "b2"]
        if any(a_given):
            if not all(a_given):
                missing = [f"a{i}" for i in range(1, 8) if not a_given[i - 1]]
                raise ValueError(f"give all of a1..a7 or none; missing {', '.join(missing)}")
            given = [p for p in phys if getattr(self, p) is not None]
            if given:
                raise ValueError(f"give either a1..a7 or the physical data, not both (also given: {', '.join(given)})")
            a1, a2, a3 = self.a1, self.a2, self.a3
            if not (a1 > 0 and a3 > 0 and a1 * a3 - a2 * a2 > 0):
                raise ValueError(
                    f"the mass matrix is not positive definite for every q: need a1 > 0, a3 > 0 and "
                    f"a1*a3 > a2^2 (a1={a1}, a2={a2}, a3={a3})")
            for name in ("a4", "a5"):
                if getattr(self, name) < 0:
                    raise _PathError((name,), getattr(self, name), "friction must be >= 0")
            return self
        # physical data: fill the documented defaults in place (so the resolved file shows them)
        if self.m1 is None:
            self.m1 = 1.0
        if self.m2 is None:
            self.m2 = 0.8
        if self.lc1 is None:
            self.lc1 = self.l1 / 2
        if self.lc2 is None:
            self.lc2 = self.l2 / 2
        if self.I1 is None:
            self.I1 = self.m1 * self.l1 ** 2 / 12
        if self.I2 is None:
            self.I2 = self.m2 * self.l2 ** 2 / 12
        if self.b1 is None:
            self.b1 = 0.2
        if self.b2 is None:
            self.b2 = 0.2
        a1, a2, a3 = self.lumped()[:3]
        if not (a1 * a3 - a2 * a2 > 0):
            raise ValueError(f"the mass matrix is singular (a1*a3 - a2^2 = {a1 * a3 - a2 * a2:g})")
        return self

    def lumped(self) -> tuple[float, ...]:
        """(a1..a7) of eq. 2.5 from the physical data (or as given)."""
        if self.a1 is not None:
            return (self.a1, self.a2, self.a3, self.a4, self.a5, self.a6, self.a7)
        m1, m2, l1, lc1, lc2 = self.m1, self.m2, self.l1, self.lc1, self.lc2
        return (
            m1 * lc1 ** 2 + self.I1 + m2 * l1 ** 2,
            m2 * l1 * lc2,
            m2 * lc2 ** 2 + self.I2,
            self.b1,
            self.b2,
            (m1 * lc1 + m2 * l1) * self.g,
            m2 * lc2 * self.g,
        )


# ----------------------------------------------------------------------------- constraint


class CircleConstraint(Strict):
    """The tip held on a circle of radius R centred at the base (eqs. 2.2-2.3).

    A further type (for example a straight wall) is added as one more class with its own
    ``type`` literal in :data:`Constraint` and one branch in :mod:`nfexp.constraints`.
    """

    type: Literal["circle"] = F("circle", description="constraint surface: circle centred at the base")
    radius: float = F(0.5, "m", gt=0, description="R; must satisfy |l1 - l2| < R < l1 + l2")
    elbow: Literal["down", "up"] = F(
        "down", description="branch: down gives q1 - q2 = +acos(hc) as in eq. 2.7, up the other sign")


Constraint = CircleConstraint

# ----------------------------------------------------------------------------- reference


class PathRef(Strict):
    """Polar angle phi of the tip along the constraint: start -> end, then hold (or periodic)."""

    start_deg: Optional[float] = F(None, "deg", description="start polar angle (give start_deg or start_rad)")
    end_deg: Optional[float] = F(None, "deg", description="end polar angle (give end_deg or end_rad)")
    start_rad: Optional[float] = F(None, "rad", description="start polar angle")
    end_rad: Optional[float] = F(None, "rad", description="end polar angle")
    profile: Literal["quintic", "trapezoidal", "cycloidal"] = F("quintic", description="motion profile of each move")
    duration: float = F(8.0, "s", gt=0, description="duration of one move")
    t_start: float = F(0.0, "s", ge=0, description="time the (first) move starts; before it the reference holds the start")
    accel_fraction: float = F(0.25, "", gt=0, le=0.5, description="trapezoidal only: fraction of the move spent accelerating (and as much decelerating)")
    motion: Literal["point_to_point", "periodic"] = F(
        "point_to_point", description="point_to_point: one move then hold; periodic: back and forth for ever")
    dwell: float = F(0.0, "s", ge=0, description="periodic only: hold at each end before moving back")

    @model_validator(mode="after")
    def _angles(self):
        for which in ("start", "end"):
            d, r = getattr(self, f"{which}_deg"), getattr(self, f"{which}_rad")
            if d is not None and r is not None:
                raise _PathError((f"{which}_rad",), r, f"give {which}_deg or {which}_rad, not both")
        if self.start_deg is None and self.start_rad is None:
            self.start_deg = 30.0
        if self.end_deg is None and self.end_rad is None:
            self.end_deg = 120.0
        return self

    @property
    def phi0(self) -> float:
        return math.radians(self.start_deg) if self.start_deg is not None else float(self.start_rad)

    @property
    def phi1(self) -> float:
        return math.radians(self.end_deg) if self.end_deg is not None else float(self.end_rad)


class ForceRef(Strict):
    """Desired contact force lambda_d(t)."""

    profile: Literal["constant", "quintic_ramp", "step", "sine"] = F(
        "quintic_ramp", description="constant: value; quintic_ramp: 0 -> value over rise_time from t_start; "
        "step: 0 before t_start, value after; sine: value + amplitude*sin(2 pi frequency (t - t_start))")
    value: float = F(10.0, "N/m or N", description="level (in the unit below)")
    unit: Literal["lambda", "N"] = F(
        "lambda", description="lambda: the Lagrange multiplier itself (N/m); N: tip normal force, lambda = F/(2R)")
    rise_time: float = F(1.0, "s", gt=0, description="quintic_ramp only: rise time")
    t_start: float = F(0.0, "s", ge=0, description="ramp start / step time / sine phase origin")
    amplitude: float = F(0.0, "N/m or N", description="sine only: amplitude")
    frequency: float = F(0.0, "Hz", ge=0, description="sine only: frequency")


class Reference(Strict):
    path: PathRef = F(default_factory=PathRef, description="tip motion along the constraint")
    force: ForceRef = F(default_factory=ForceRef, description="desired contact force")


# ----------------------------------------------------------------------------- controller

SIGNALS = ("theta", "dtheta", "v", "dv", "e", "de", "s", "theta_d", "dtheta_d", "ddtheta_d")
Signal = Literal["theta", "dtheta", "v", "dv", "e", "de", "s", "theta_d", "dtheta_d", "ddtheta_d"]
TARGETS = ("g1", "g2", "g3", "g4", "g5", "g6")


class Gains(Strict):
    K_D: tuple[float, float] = F((1.0, 1.0), "N m s/rad", description="diagonal of the PD gain K_D (eq. 3.5)")
    Lambda: float = F(1.0, "1/s", gt=0, description="Lambda in s = de + Lambda e (eq. 3.1)")
    K_F: float = F(1.0, "", ge=0, description="force gain K_F (eq. 3.5)")

    @model_validator(mode="after")
    def _kd(self):
        if min(self.K_D) < 0:
            raise _PathError(("K_D",), list(self.K_D), "entries must be >= 0")
        return self


class MFInput(Strict):
    """One input of a subsystem and its Gaussian membership functions (eq. 4.4)."""

    signal: Signal = F(description="input signal: theta, dtheta (rad, rad/s), v, dv (upsilon, eq. 3.1), e, de, s, theta_d, dtheta_d, ddtheta_d")
    n: int = F(3, "", ge=1, le=15, description="number of membership functions on this input")
    range: Optional[tuple[float, float]] = F(
        None, "signal unit", description="centres spread evenly over [lo, hi]; null = from the reference (resolved into numbers)")
    centres: Optional[list[float]] = F(None, "signal unit", description="explicit initial centres (n values); overrides range")
    widths: Optional[list[float]] = F(
        None, "1/signal unit", description="explicit initial widths r (n values) in exp(-r^2 (x-c)^2); default from overlap")
    overlap: float = F(0.5, "", gt=0, lt=1, description="membership value where neighbouring MFs cross (sets r from the spacing)")

    @model_validator(mode="after")
    def _lens(self):
        for name in ("centres", "widths"):
            v = getattr(self, name)
            if v is not None and len(v) != self.n:
                raise _PathError((name,), v, f"has {len(v)} values but n = {self.n}")
        if self.widths is not None and min(self.widths) <= 0:
            raise _PathError(("widths",), self.widths, "widths must be > 0")
        if self.range is not None and not self.range[1] > self.range[0]:
            raise _PathError(("range",), list(self.range), "range must be [lo, hi] with hi > lo")
        return self


class Subsystem(Strict):
    """A two-input zero-order Sugeno system (eqs. 4.1-4.5) adding g_hat to one output."""

    target: Literal["g1", "g2", "g3", "g4", "g5", "g6"] = F(
        description="the paper's function it approximates (eq. 3.7); used by initial_weights: fit and logged as g_k")
    output: Literal[1, 2] = F(description="which component of f_hat it adds to (eq. 3.6)")
    inputs: tuple[MFInput, MFInput] = F(description="the two inputs x1, x2")
    weights: Optional[list[float]] = F(None, "N m", description="explicit initial conclusions w_j (n1*n2 values, x2 fastest); needs initial_weights: explicit")


def paper_subsystems() -> list[Subsystem]:
    """Default rule base: g1..g6 of eq. 3.7, each on the two signals it depends on.

    g1, g4 = (.) * dv        -> inputs (theta, dv)
    g2, g5 = (.) * dtheta*v  -> inputs (dtheta, v)
    g3, g6 = friction+gravity -> inputs (theta, dtheta)
    """
    pairs = {"g1": ("theta", "dv"), "g2": ("dtheta", "v"), "g3": ("theta", "dtheta")}
    subs = []
    for k, tgt in enumerate(TARGETS):
        a, b = pairs[TARGETS[k % 3]]
        subs.append(Subsystem(target=tgt, output=1 if k < 3 else 2,
                              inputs=(MFInput(signal=a), MFInput(signal=b))))
    return subs


class FitOptions(Strict):
    grid: int = F(21, "", ge=3, le=201, description="grid points per input for the least-squares fit")
    ridge: float = F(1e-6, "", ge=0, description="ridge (Tikhonov) weight, relative to the mean diagonal of Phi^T Phi")
    margin: float = F(0.25, "", ge=0, description="the fit grid extends this fraction of the centre span beyond the outer centres")


class Compensator(Strict):
    type: Literal["none", "exact", "neuro_fuzzy"] = F(
        "neuro_fuzzy", description="none: PD + force control; exact: nominal model f (eq. 3.4, computed torque); neuro_fuzzy: the paper")
    subsystems: Optional[list[Subsystem]] = F(None, description="rule base; null = the paper's g1..g6 (eq. 3.7), 3 MFs per input")
    initial_weights: Literal["zeros", "fit", "explicit"] = F(
        "zeros", description="zeros; fit: ridge least squares to the nominal g_k (offline pretraining); explicit: each subsystem's weights")
    fit: FitOptions = F(default_factory=FitOptions, description="options of initial_weights: fit")


class Adaptation(Strict):
    """Online laws eqs. 4.8-4.9 (with the e-modification k)."""

    F_W: float = F(0.05, "", ge=0, description="conclusion (weight) adaptation gain F_W")
    F_c: float = F(1.5, "", ge=0, description="centre adaptation gain F_c")
    F_r: float = F(0.08, "", ge=0, description="width adaptation gain F_r")
    k: float = F(0.01, "", ge=0, description="e-modification gain k (leakage proportional to ||Ls||)")
    force_gain: float = F(0.0, "", ge=0, description="gamma of the force-augmented law E = Ls - gamma (1+K_F) J^T lam_err / k_D; 0 = the paper's law")
    weights: bool = F(True, description="adapt the conclusions W")
    centres: bool = F(True, description="adapt the centres c")
    widths: bool = F(True, description="adapt the widths r")


class Robust(Strict):
    """The robust term (eq. 4.10) in the form sigma = -K_z (||W|| + W_max) Ls / (||Ls|| + eps)."""

    K_z: float = F(0.05, "N m", ge=0, description="gain; 0 switches the robust term off")
    W_max: float = F(1.0, "N m", ge=0, description="assumed bound on the ideal weights' norm")
    eps: float = F(0.01, "rad/s", gt=0, description="boundary layer of the normalisation")


class Controller(Strict):
    gains: Gains = F(default_factory=Gains, description="K_D, Lambda, K_F")
    compensator: Compensator = F(default_factory=Compensator, description="the compensatory control u_C = f_hat")
    adaptation: Adaptation = F(default_factory=Adaptation, description="online learning of the rule base")
    robust: Robust = F(default_factory=Robust, description="robust term")


# ----------------------------------------------------------------------------- disturbances


class _Window(Strict):
    t_start: float = F(0.0, "s", ge=0, description="on from")
    t_end: Optional[float] = F(None, "s", description="off from (null = never)")

    @model_validator(mode="after")
    def _win(self):
        if self.t_end is not None and self.t_end <= self.t_start:
            raise _PathError(("t_end",), self.t_end, f"must be after t_start = {self.t_start:g}")
        return self


class TorqueStep(_Window):
    type: Literal["torque_step"] = "torque_step"
    joint: Literal[1, 2] = F(description="which generalised force (tau_d1 or tau_d2, eq. 2.5)")
    amplitude: float = F(description="tau_d while on", unit="N m")


class TorqueSine(_Window):
    type: Literal["torque_sine"] = "torque_sine"
    joint: Literal[1, 2] = F(description="which generalised force")
    amplitude: float = F(description="amplitude", unit="N m")
    frequency: float = F(description="frequency", unit="Hz", gt=0)
    phase: float = F(0.0, "rad", description="phase at t_start")


class TorqueNoise(_Window):
    type: Literal["torque_noise"] = "torque_noise"
    joint: Literal[1, 2] = F(description="which generalised force")
    rms: float = F(description="RMS of the band-limited noise", unit="N m", ge=0)
    bandwidth: float = F(20.0, "Hz", gt=0, description="cut-off of the 4th-order Butterworth that shapes white noise")


class ForceNoise(_Window):
    type: Literal["force_noise"] = "force_noise"
    rms: float = F(description="RMS of the noise on the measured force", unit="N/m or N", ge=0)
    unit: Literal["lambda", "N"] = F("lambda", description="unit of rms, as in reference.force")
    bandwidth: float = F(100.0, "Hz", gt=0, description="noise bandwidth (Butterworth cut-off)")


class Payload(Strict):
    type: Literal["payload"] = "payload"
    t: float = F(description="time the payload is picked up", unit="s", ge=0)
    mass: float = F(description="point mass added at the tip (the controller's nominal model is not told)", unit="kg", gt=0)


class ParameterChange(Strict):
    type: Literal["parameter_change"] = "parameter_change"
    t: float = F(description="time of the change", unit="s", ge=0)
    scale: dict[Literal["a1", "a2", "a3", "a4", "a5", "a6", "a7"], float] = F(
        description="multiply these lumped plant parameters (eq. 2.5) by the given factors")


Disturbance = Annotated[
    Union[TorqueStep, TorqueSine, TorqueNoise, ForceNoise, Payload, ParameterChange],
    Field(discriminator="type"),
]

# ----------------------------------------------------------------------------- simulation


class Baumgarte(Strict):
    alpha: float = F(20.0, "1/s", ge=0, description="damping of the constraint stabilisation (h'' + 2 alpha h' + beta^2 h = 0)")
    beta: float = F(20.0, "1/s", ge=0, description="stiffness of the constraint stabilisation")


class Initial(Strict):
    theta_error: float = F(0.0, "rad", description="theta(0) - theta_d(0): start this far off the reference (on the constraint)")
    dtheta: float = F(0.0, "rad/s", description="initial velocity along the constraint")


class Simulation(Strict):
    t_end: float = F(10.0, "s", gt=0, description="simulated time")
    dt: float = F(0.001, "s", gt=0, description="integration step (and the output step)")
    integrator: Literal["rk4", "solve_ivp"] = F(
        "rk4", description="rk4: fixed-step, compiled; solve_ivp: scipy DOP853 as an accuracy reference (continuous only)")
    controller: Literal["continuous", "sampled"] = F(
        "continuous", description="continuous: the lambda-loop solved exactly; sampled: zero-order hold at controller_dt from the last measured force (the FMU twin)")
    controller_dt: Optional[float] = F(None, "s", gt=0, description="sampled only: controller period, a multiple of dt (null = dt)")
    rtol: float = F(1e-10, "", gt=0, description="solve_ivp only: relative tolerance")
    atol: float = F(1e-12, "", gt=0, description="solve_ivp only: absolute tolerance")
    baumgarte: Baumgarte = F(default_factory=Baumgarte, description="constraint stabilisation in the KKT solve")
    initial: Initial = F(default_factory=Initial, description="initial state (always on the constraint)")
    max_speed: float = F(100.0, "rad/s", gt=0, description="a run whose |dq| exceeds this (or turns non-finite) is stopped as diverged")


class Output(Strict):
    dir: str = F("results", description="base folder; the run goes to <dir>/<name>/<run-id>/")
    every: int = F(1, "", ge=1, description="write every n-th step to timeseries.parquet")
    rulebase_every: int = F(10, "", ge=1, description="write the weights, centres and widths every n-th step to rulebase.parquet")


class Metrics(Strict):
    last_window: float = F(2.0, "s", gt=0, description="window at the end for e_rms_last, e_max_last")
    force_from: float = F(2.0, "s", ge=0, description="force error metrics use t >= force_from (after the transient)")


# ----------------------------------------------------------------------------- experiment


class Experiment(Strict):
    name: str = F("experiment", description="names the results folder", pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
    description: str = F("", description="free text")
    seed: int = F(0, "", ge=0, description="seed of every random element (noise)")
    plant: Plant = F(default_factory=Plant, description="plant data (eq. 2.5)")
    constraint: Constraint = F(default_factory=CircleConstraint, description="holonomic constraint h(q) = 0")
    reference: Reference = F(default_factory=Reference, description="desired motion and force")
    controller: Controller = F(default_factory=Controller, description="hybrid position/force controller (eq. 3.5)")
    disturbances: list[Disturbance] = F(default_factory=list, description="events acting on the plant or the force sensor")
    simulation: Simulation = F(default_factory=Simulation, description="integration")
    output: Output = F(default_factory=Output, description="where and how often to write")
    metrics: Metrics = F(default_factory=Metrics, description="metric windows")

    @model_validator(mode="after")
    def _cross(self):
        p, c, s = self.plant, self.constraint, self.simulation
        lo, hi = abs(p.l1 - p.l2), p.l1 + p.l2
        if not (lo < c.radius < hi):
            raise _PathError(("constraint", "radius"), c.radius,
                             f"unreachable: need |l1 - l2| < R < l1 + l2, i.e. {lo:g} < R < {hi:g} m")
        n = s.t_end / s.dt
        if not n <= 50_000_000.5:  # (also catches an overflow to inf)
            raise _PathError(("simulation", "dt"), s.dt, "more than 5e7 steps")
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise _PathError(("simulation", "t_end"), s.t_end, f"must be a whole number of steps dt = {s.dt:g} s")
        if s.controller_dt is not None:
            if s.controller != "sampled":
                raise _PathError(("simulation", "controller_dt"), s.controller_dt, "only used with controller: sampled")
            m = s.controller_dt / s.dt
            if m < 1 - 1e-9 or abs(m - round(m)) > 1e-6:
                raise _PathError(("simulation", "controller_dt"), s.controller_dt,
                                 f"must be a whole multiple of dt = {s.dt:g} s")
        if s.integrator == "solve_ivp" and s.controller == "sampled":
            raise _PathError(("simulation", "integrator"), s.integrator, "solve_ivp is for controller: continuous only")
        comp = self.controller.compensator
        if comp.subsystems is not None:
            for i, sub in enumerate(comp.subsystems):
                nr = sub.inputs[0].n * sub.inputs[1].n
                if comp.initial_weights == "explicit":
                    if sub.weights is None:
                        raise _PathError(("controller", "compensator", "subsystems", i, "weights"), None,
                                         "initial_weights: explicit needs weights on every subsystem")
                    if len(sub.weights) != nr:
                        raise _PathError(("controller", "compensator", "subsystems", i, "weights"),
                                         sub.weights, f"needs n1*n2 = {nr} values")
                elif sub.weights is not None:
                    raise _PathError(("controller", "compensator", "subsystems", i, "weights"), sub.weights,
                                     "weights are only read with initial_weights: explicit")
        elif comp.initial_weights == "explicit":
            raise _PathError(("controller", "compensator", "initial_weights"), "explicit",
                             "needs subsystems with weights")
        return self


class _PathError(ValueError):
    """A cross-field problem raised from a root validator, located at a deeper path."""

    def __init__(self, loc: tuple, value: Any, msg: str):
        super().__init__(msg)
        self.loc, self.value, self.msg = loc, value, msg


# ----------------------------------------------------------------------------- errors


@dataclass
class ConfigProblem:
    path: str
    value: Any
    reason: str
    line: Optional[int] = None
    source: str = ""

    def __str__(self) -> str:
        where = f"{self.source}:{self.line}: " if self.line and self.source else (f"{self.source}: " if self.source else "")
        val = "" if self.value is _MISSING else f" = {_short(self.value)}"
        path = self.path or "(top level)"
        return f"{where}{path}{val}: {self.reason}".replace("\n", " ")


class ConfigError(Exception):
    """One or more problems with an experiment; ``str()`` gives one line per problem."""

    def __init__(self, problems: list[ConfigProblem]):
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


_MISSING = object()


def _short(v: Any) -> str:
    s = repr(v) if isinstance(v, str) else yaml.safe_dump(v, default_flow_style=True, width=10**6).strip()
    if s.endswith("\n..."):
        s = s[:-4].strip()
    if s.endswith("..."):
        s = s[:-3].strip()
    return s if len(s) <= 80 else s[:77] + "..."


def _fmt_loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _line_map(text: str) -> dict[tuple, int]:
    """Map each YAML key path to its 1-based line (from the node marks yaml keeps)."""
    lines: dict[tuple, int] = {}
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return lines

    def walk(node, path):
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                p = path + (k.value,)
                lines[p] = k.start_mark.line + 1
                walk(v, p)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                p = path + (i,)
                lines[p] = v.start_mark.line + 1
                walk(v, p)

    if root is not None:
        walk(root, ())
    return lines


def _lookup(data: Any, loc: tuple) -> Any:
    cur = data
    for part in loc:
        try:
            cur = cur[part]
        except (KeyError, IndexError, TypeError):
            return _MISSING
    return cur


def _problems_from_validation(err: ValidationError, data: Any, lines: dict, source: str,
                              set_paths: dict[tuple, tuple[str, Any]]) -> list[ConfigProblem]:
    out = []
    for e in err.errors(include_url=False):
        # drop the union-tag part pydantic adds for discriminated unions (e.g. 'torque_step')
        # and the '[key]' it adds for a bad dict key
        loc, raw = [], tuple(e["loc"])
        for i, part in enumerate(raw):
            if part == "[key]":
                continue
            if isinstance(part, str) and i > 0 and isinstance(raw[i - 1], int):
                here = _lookup(data, tuple(loc))
                if isinstance(here, dict) and here.get("type") == part:
                    continue
            loc.append(part)
        loc = tuple(loc)
        ctx_err = (e.get("ctx") or {}).get("error")
        if isinstance(ctx_err, _PathError):
            loc = loc + ctx_err.loc
            value, reason = ctx_err.value, ctx_err.msg
        else:
            value = e.get("input", _MISSING)
            reason = e["msg"]
            if reason.startswith("Value error, "):
                reason = reason[len("Value error, "):]
            if isinstance(value, _Bool):
                value, reason = value.value, "true/false is not allowed here (YAML reads yes/no/on/off as booleans)"
            elif e["type"] == "extra_forbidden":
                reason = "unknown key"
                value = _lookup(data, loc)
            elif e["type"] == "missing":
                value = _MISSING
                reason = "required"
            elif e["type"] in ("union_tag_invalid", "union_tag_not_found"):
                ctx = e.get("ctx") or {}
                loc = loc + (ctx.get("discriminator", "type").strip("'"),)
                value = _lookup(data, loc)
                reason = (f"unknown type (expected one of: {ctx['expected_tags']})"
                          if e["type"] == "union_tag_invalid" else "required")
            elif isinstance(value, dict) and len(loc) and e["type"] not in ("model_type", "dict_type"):
                value = _MISSING  # whole-section validators: the section is not a useful 'value'
        path = _fmt_loc(loc)
        line = None
        for n in range(len(loc), 0, -1):
            if loc[:n] in lines:
                line = lines[loc[:n]]
                break
        src = source
        # a problem inside a --set value, or in a section only a --set created, or in a list
        # whose element a --set replaced
        key = next((loc[:n] for n in range(len(loc), 0, -1) if loc[:n] in set_paths), None)
        if key is None and loc and (loc not in lines or not isinstance(_lookup(data, loc), dict)):
            key = next((k for k in set_paths if k[:len(loc)] == loc), None)
            if key is not None and loc not in lines:
                path, value = set_paths[key][0], set_paths[key][1]
        if key is not None:
            src, line = "--set " + set_paths[key][0], None
            if e.get("type") == "extra_forbidden":
                reason = "no such setting"
        out.append(ConfigProblem(path, value, reason, line, src))
    return out


# ----------------------------------------------------------------------------- loading


def parse_set(items: list[str]) -> list[tuple[tuple, Any, str]]:
    """Parse ``path.to.key=value`` items; values are YAML scalars (or flow collections)."""
    out, probs = [], []
    for item in items:
        if "=" not in item:
            probs.append(ConfigProblem(item, _MISSING, "expected path.to.key=value", source="--set"))
            continue
        key, raw = item.split("=", 1)
        key = key.strip()
        if not re.fullmatch(r"[A-Za-z_][\w]*(\.[\w]+|\[\d+\])*", key):
            probs.append(ConfigProblem(key, raw, "not a valid path (use a.b.c or a.b[0])", source="--set"))
            continue
        parts: list[Any] = []
        for tok in re.findall(r"[A-Za-z_]\w*|\d+", key):
            parts.append(int(tok) if tok.isdigit() else tok)
        try:
            val = yaml.safe_load(raw)
        except yaml.YAMLError as ex:
            probs.append(ConfigProblem(key, raw, f"value is not valid YAML ({ex.__class__.__name__})", source="--set"))
            continue
        out.append((tuple(parts), val, key))
    if probs:
        raise ConfigError(probs)
    return out


def apply_sets(data: dict, sets: list[tuple[tuple, Any, str]]) -> list[ConfigProblem]:
    """Apply parsed ``--set`` items to the raw dict in place; return the problems."""
    probs = []
    known_sections = set(Experiment.model_fields)
    for parts, val, key in sets:
        if parts[0] not in known_sections:
            probs.append(ConfigProblem(key, val, f"no such setting (top-level keys: {', '.join(sorted(known_sections))})", source="--set"))
            continue
        cur, problem = data, None
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            here = _fmt_loc(parts[:i])
            if isinstance(part, int):
                if not isinstance(cur, list):
                    problem = f"{here} is not a list" + (" in this file" if cur is None else "")
                elif part >= len(cur):
                    problem = f"index {part} out of range (length {len(cur)})"
            elif not isinstance(cur, dict):
                problem = f"{here} is not a section"
            if problem:
                break
            if last:
                cur[part] = val
            else:
                if isinstance(cur, dict) and cur.get(part) is None and not isinstance(parts[i + 1], int):
                    cur[part] = {}  # a section the file leaves to its defaults
                cur = cur.get(part) if isinstance(cur, dict) else cur[part]
        if problem:
            probs.append(ConfigProblem(key, val, problem, source="--set"))
    return probs


def load_experiment(path: str | Path | None = None, sets: list[str] | None = None,
                    text: str | None = None) -> Experiment:
    """Read, override (``--set``) and validate an experiment; raise :class:`ConfigError`.

    Either ``path`` (a YAML file) or ``text`` (YAML source).  The result is *not* yet
    resolved: see :func:`resolve`.
    """
    source = str(path) if path is not None else "<text>"
    if text is None:
        try:
            text = Path(path).read_text()
        except OSError as ex:
            raise ConfigError([ConfigProblem("", _MISSING, f"cannot read file ({ex.strerror})", source=source)])
        except UnicodeDecodeError as ex:
            raise ConfigError([ConfigProblem("", _MISSING, f"not a text file ({ex.reason})", source=source)])
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as ex:
        mark = getattr(ex, "problem_mark", None)
        line = mark.line + 1 if mark else None
        what = getattr(ex, "problem", None) or str(ex).splitlines()[0]
        raise ConfigError([ConfigProblem("", _MISSING, f"YAML syntax error: {what}", line, source)])
    if data is None:
        raise ConfigError([ConfigProblem("", _MISSING, "the file is empty (write {} for all defaults)", None, source)])
    if not isinstance(data, dict):
        raise ConfigError([ConfigProblem("", data, "the file must be a mapping of sections", 1, source)])
    lines = _line_map(text)
    parsed = parse_set(sets or [])
    probs = apply_sets(data, parsed)
    if probs:
        raise ConfigError(probs)
    set_paths = {p: (k, v) for p, v, k in parsed}
    try:
        return Experiment.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_problems_from_validation(err, data, lines, source, set_paths)) from None


def resolve(exp: Experiment) -> Experiment:
    """Fill every default that depends on other fields, so the result stands alone.

    The subsystems default to the paper's (eq. 3.7); an input's ``range: null`` becomes the
    span of its signal along the reference (see :func:`nfexp.reference.signal_ranges`).
    Returns a new :class:`Experiment`; loading its dump gives the same object, and resolving a
    resolved experiment changes nothing (and evaluates no reference).
    """
    from .reference import signal_ranges

    exp = exp.model_copy(deep=True)
    comp = exp.controller.compensator
    if comp.subsystems is None:
        comp.subsystems = paper_subsystems()
    open_inputs = [inp for sub in comp.subsystems for inp in sub.inputs
                   if inp.range is None and inp.centres is None]
    if open_inputs:
        ranges = signal_ranges(exp)
        for inp in open_inputs:
            inp.range = ranges[inp.signal]
    data = exp.model_dump()
    try:
        return Experiment.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_problems_from_validation(err, data, {}, "(resolved)", {})) from None


def dump_yaml(exp: Experiment) -> str:
    """The experiment as YAML (``mode='json'`` so tuples become lists)."""
    return yaml.safe_dump(exp.model_dump(mode="json"), sort_keys=False, default_flow_style=None, width=100)


# ----------------------------------------------------------------------------- reference docs


def schema_markdown() -> str:
    """The config reference as a Markdown table (one row per field, nested paths)."""
    rows = ["| key | type | default | unit | meaning |", "|---|---|---|---|---|"]

    def typename(ann) -> str:
        s = str(ann).replace("typing.", "").replace("nfexp.config.", "")
        s = re.sub(r"Annotated\[(.*), FieldInfo\([^()]*\)\]", r"\1", s)
        s = s.replace("<class '", "").replace("'>", "")
        s = s.replace("NoneType", "null")
        return s.replace("|", "\\|")

    def walk(model: type[BaseModel], prefix: str):
        for name, fld in model.model_fields.items():
            path = f"{prefix}{name}"
            ann = fld.annotation
            sub = _model_of(ann)
            extra = fld.json_schema_extra or {}
            unit = extra.get("unit", "") if isinstance(extra, dict) else ""
            if fld.default_factory is not None:
                try:
                    dv = fld.default_factory()
                    default = "see below" if isinstance(dv, BaseModel) else _short(dv)
                except TypeError:
                    default = ""
            elif fld.is_required():
                default = "required"
            else:
                default = _short(fld.default)
            if sub is not None and not _is_list(ann):
                rows.append(f"| **{path}** | section | | | {fld.description or ''} |")
                walk(sub, path + ".")
            else:
                desc = (fld.description or "").replace("|", "\\|")
                rows.append(f"| `{path}` | {typename(ann)} | {default} | {unit} | {desc} |")
                if sub is not None and len(_models_of(ann)) == 1:  # a union of events has its own table
                    walk(sub, path + "[i].")

    walk(Experiment, "")
    rows.append("")
    rows.append("Disturbance events (`disturbances[i]`, chosen by `type`):")
    rows.append("")
    rows.append("| type | key | default | unit | meaning |")
    rows.append("|---|---|---|---|---|")
    for cls in (TorqueStep, TorqueSine, TorqueNoise, ForceNoise, Payload, ParameterChange):
        for name, fld in cls.model_fields.items():
            if name == "type":
                continue
            extra = fld.json_schema_extra or {}
            unit = extra.get("unit", "") if isinstance(extra, dict) else ""
            default = "required" if fld.is_required() else _short(fld.default)
            rows.append(f"| {cls.model_fields['type'].default} | `{name}` | {default} | {unit} | {fld.description or ''} |")
    return "\n".join(rows) + "\n"


def _is_list(ann) -> bool:
    return "list[" in str(ann) or "tuple[" in str(ann)


def _models_of(ann) -> list:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [ann]
    return list(dict.fromkeys(m for a in typing.get_args(ann) for m in _models_of(a)))


def _model_of(ann):
    models = _models_of(ann)
    return models[0] if models else None
