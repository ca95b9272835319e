"""The experiment schema (pydantic v2): every section, field, default, unit and cross-field rule.

Every field carries its unit in its description (SI throughout; angles in rad unless a field name
ends in ``_deg``).  The enumerations (profiles, compensator types, signals, targets) come from
:mod:`nfexp.layout`, where the kernels take their integer codes from too.  This module imports no
kernel: validating a file never compiles anything.
"""
from __future__ import annotations

import functools
import math
import typing
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, create_model, model_validator

from ..layout import (COMPENSATORS, CONSTRAINTS, CONTACT_LAWS, CONTACTS, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, ELBOWS, FORCE_PROFILES,
                      DELAY_COMPENSATIONS, PATH_MOTIONS, PATH_PROFILES, PLANT_INPUTS, PLANT_OUTPUTS,
                      SIGNALS, TARGETS)
from ..models.lumped import computable, lumped_parameters, positive_definite, with_payload
from .errors import PathError, PathErrors

#: the most steps a run may have (a run streams to disk, so this bounds time, not memory)
MAX_STEPS = 10_000_000_000
#: the lowest noise bandwidth, relative to the noise grid's sample rate 2 / dt
NOISE_MIN_BANDWIDTH = 1e-5
#: the most rules a rule base may have (the controller's state is 5 values a rule)
MAX_RULES = 20_000


class Strict(BaseModel):
    """Base of every section: unknown keys are errors, numbers are finite, booleans are not numbers.

    A subclass may name fields whose values may be anything, booleans included (``_ANY``), and
    list fields whose items are left as they are (``_KEEP_ITEMS``).
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    _ANY: typing.ClassVar[tuple] = ()
    _KEEP_ITEMS: typing.ClassVar[tuple] = ()
    _bool_kinds: typing.ClassVar[Optional[dict]] = None      # per class, by _kinds_of_fields

    @model_validator(mode="before")
    @classmethod
    def _no_bool(cls, data):
        # YAML reads true/false/yes/no/on/off as booleans, which pydantic would take as 1/0:
        # outside bool fields, wrap them so that they fail validation (reported as such)
        if isinstance(data, dict):
            kinds = cls.__dict__.get("_bool_kinds") or cls._kinds_of_fields()
            out = None
            for name, v in data.items():
                kind = kinds.get(name) if isinstance(name, str) else None
                if kind is None:
                    continue
                items, values = kind
                if isinstance(v, bool):
                    new = _Bool(v)
                elif items and isinstance(v, (list, tuple)) and any(isinstance(x, bool) for x in v):
                    new = [_Bool(x) if isinstance(x, bool) else x for x in v]
                elif values and isinstance(v, dict) and any(isinstance(x, bool) for x in v.values()):
                    new = {k: _Bool(x) if isinstance(x, bool) else x for k, x in v.items()}
                else:
                    continue
                if out is None:
                    out = dict(data)
                out[name] = new
            return data if out is None else out
        return data

    @classmethod
    def _kinds_of_fields(cls) -> dict:
        """What :meth:`_no_bool` checks of each field, once per class: nothing for a bool field or
        one that takes anything (absent), else (its list items?, its mapping's values?)."""
        kinds = {}
        for name, fld in cls.__pydantic_fields__.items():
            if fld.annotation is bool or name in cls._ANY:
                continue
            kinds[name] = (name not in cls._KEEP_ITEMS, typing.get_origin(fld.annotation) is dict)
        cls._bool_kinds = kinds
        return kinds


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


#: the arm's data, declared once for the plant and for the controller's belief (NominalModel), in
#: their order: name, unit, bounds, the plant's default (None: filled in by the plant's rules),
#: the plant's description, the belief's (every believed field defaults to the plant's value)
_ARM_DATA = (
    ("m1", "kg", {"gt": 0}, None, "mass of link 1 (default 1.0 when a1..a7 are not given)", "believed mass of link 1"),
    ("m2", "kg", {"gt": 0}, None, "mass of link 2 (default 0.8 when a1..a7 are not given)", "believed mass of link 2"),
    ("l1", "m", {"gt": 0}, 0.4, "length of link 1", "believed length of link 1 (kinematics, Jacobian, a_i)"),
    ("l2", "m", {"gt": 0}, 0.3, "length of link 2", "believed length of link 2"),
    ("lc1", "m", {"ge": 0}, None, "joint 1 to centre of mass of link 1 (default l1/2)",
     "believed joint 1 to centre of mass of link 1"),
    ("lc2", "m", {"ge": 0}, None, "joint 2 to centre of mass of link 2 (default l2/2)",
     "believed joint 2 to centre of mass of link 2"),
    ("I1", "kg m^2", {"ge": 0}, None, "inertia of link 1 about its centre of mass (default m1*l1^2/12)",
     "believed inertia of link 1 about its centre of mass"),
    ("I2", "kg m^2", {"ge": 0}, None, "inertia of link 2 about its centre of mass (default m2*l2^2/12)",
     "believed inertia of link 2 about its centre of mass"),
    ("b1", "N m s", {"ge": 0}, None, "viscous friction on q1 (a4; default 0.2)", "believed viscous friction on q1"),
    ("b2", "N m s", {"ge": 0}, None, "viscous friction on q2 (a5; default 0.2)", "believed viscous friction on q2"),
    ("g", "m/s^2", {"ge": 0}, 9.81, "gravity (acts along -y)", "believed gravity"),
    ("a1", "kg m^2", {}, None, "lumped a1 = m1 lc1^2 + I1 + m2 l1^2 (give all of a1..a7 or none)",
     "believed lumped a1 (give all of a1..a7 or none)"),
    ("a2", "kg m^2", {}, None, "lumped a2 = m2 l1 lc2", "believed lumped a2"),
    ("a3", "kg m^2", {}, None, "lumped a3 = m2 lc2^2 + I2", "believed lumped a3"),
    ("a4", "N m s", {}, None, "lumped a4 = b1", "believed lumped a4"),
    ("a5", "N m s", {}, None, "lumped a5 = b2", "believed lumped a5"),
    ("a6", "N m", {}, None, "lumped a6 = (m1 lc1 + m2 l1) g", "believed lumped a6"),
    ("a7", "N m", {}, None, "lumped a7 = m2 lc2 g", "believed lumped a7"),
    ("payload", "kg", {"ge": 0}, 0.0, "point mass carried at the tip from t = 0 (adds to a1..a7; a payload picked "
     "up later is a disturbance)", "believed point mass at the tip (default: the plant's payload)"),
)
_A_NAMES = tuple(f"a{i}" for i in range(1, 8))
_PHYS = ("m1", "m2", "lc1", "lc2", "I1", "I2", "b1", "b2")


class _Arm(Strict):
    """What the plant and the nominal model share: the lumped parameters of their data, checked."""

    #: the mass matrix's owner, as its messages name it ("believed " for the nominal model)
    _WHOSE: typing.ClassVar[str] = ""

    def lumped(self) -> tuple[float, ...]:
        """(a1..a7) of eq. 2.5 from the physical data (or as given), with the payload at the tip."""
        return tuple(with_payload(self.lumped_given(), self.payload or 0.0, self.l1, self.l2, self.g))

    def lumped_given(self) -> list[float]:
        """a1..a7 (eq. 2.5) as given, or from the physical data; no payload."""
        if self.a1 is not None:
            return [self.a1, self.a2, self.a3, self.a4, self.a5, self.a6, self.a7]
        return lumped_parameters(self.m1, self.m2, self.l1, self.lc1, self.lc2, self.I1, self.I2, self.b1, self.b2,
                                 self.g)

    def finite_lumped(self) -> tuple[float, ...]:
        """:meth:`lumped`, refused (ValueError) when a value overflows or is not finite."""
        try:
            a = self.lumped()
            ok = computable(a)
        except (OverflowError, ZeroDivisionError):
            ok = False
        if not ok:
            raise ValueError("the lumped parameters a1..a7 (eq. 2.5) overflow: the data are far too large")
        return a

    def mass_matrix_problem(self) -> str | None:
        """Why the mass matrix of :meth:`finite_lumped` is not positive definite for every q, or None."""
        a1, a2, a3 = a = self.finite_lumped()[:3]
        if positive_definite(a):
            return None
        return (f"the {self._WHOSE}mass matrix is not positive definite for every q: need a1 > 0, a3 > 0 and "
                f"a1*a3 > a2^2 (a1={a1}, a2={a2}, a3={a3})")


def _arm_data(believed: bool) -> dict:
    """The fields of :data:`_ARM_DATA`, as the plant (``believed`` False) or the belief declares them."""
    out = {}
    for name, unit, bounds, default, plant_desc, belief_desc in _ARM_DATA:
        if believed or default is None:
            out[name] = (Optional[float], F(None, unit, description=belief_desc if believed else plant_desc, **bounds))
        else:
            out[name] = (float, F(default, unit, description=plant_desc, **bounds))
    return out


_PlantData = create_model("_PlantData", __base__=_Arm, __module__=__name__, **_arm_data(False))
_BeliefData = create_model("_BeliefData", __base__=_Arm, __module__=__name__, **_arm_data(True))


class Plant(_PlantData):
    """Two-link arm in absolute joint angles (paper eq. 2.5).

    Give the physical data (``m1, m2`` and optionally ``lc1, lc2, I1, I2``) or the seven
    lumped parameters ``a1..a7`` directly; ``l1, l2`` are always needed for the kinematics.
    """

    @model_validator(mode="after")
    def _fill(self):
        try:
            return self._fill_defaults()
        except (OverflowError, ZeroDivisionError):
            raise ValueError("the data overflow (far too large or too small to compute with)") from None

    def _fill_defaults(self):
        a_given = [getattr(self, f"a{i}") is not None for i in range(1, 8)]
        if any(a_given):
            if not all(a_given):
                missing = [f"a{i}" for i in range(1, 8) if not a_given[i - 1]]
                raise ValueError(f"give all of a1..a7 or none; missing {', '.join(missing)}")
            given = [p for p in _PHYS if getattr(self, p) is not None]
            if given:
                raise ValueError(f"give either a1..a7 or the physical data, not both (also given: {', '.join(given)})")
            why = self.mass_matrix_problem()
            if why:
                raise ValueError(why)
            for name in ("a4", "a5"):
                if getattr(self, name) < 0:
                    raise PathError((name,), getattr(self, name), "friction must be >= 0")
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
        why = self.mass_matrix_problem()
        if why:
            raise ValueError(why)
        return self


# ----------------------------------------------------------------------------- constraint


class CompliantContact(Strict):
    """The surface as a compliant, one-sided contact (``contact: compliant``): the normal force is a
    function of the penetration delta = R - |tip| and its rate, never negative (docs/model.md)."""

    law: Literal[CONTACT_LAWS.names] = F("linear", description="linear: F = max(0, k delta + c delta'); "
                                          "hunt_crossley: F = max(0, k delta^n (1 + 3/2 alpha delta'))")
    stiffness: float = F(1e5, "N/m", gt=0, description="contact stiffness k (Hunt-Crossley: in N/m^n)")
    damping: float = F(0.0, "N s/m", ge=0, description="linear law: contact damping c")
    dissipation: float = F(0.0, "s/m", ge=0, description="Hunt-Crossley dissipation alpha")
    exponent: float = F(1.5, "", ge=1, le=3, description="Hunt-Crossley exponent n (1.5: Hertz)")
    substeps: int = F(1, "", ge=1, le=1000, description="RK4 sub-steps per simulation.dt (a stiff contact needs "
                      "sqrt(k / m) dt / substeps below about 1; docs/model.md)")


class Friction(Strict):
    """Friction along the surface, opposing the tip's sliding velocity v_t: F_t = -(mu F_n tanh(v_t / v_stick)
    + viscous v_t) while in contact.  A disturbance the controller is not told of."""

    mu: float = F(0.0, "", ge=0, le=10, description="Coulomb coefficient (0: none)")
    viscous: float = F(0.0, "N s/m", ge=0, description="viscous coefficient, acting while in contact")
    v_stick: float = F(1e-3, "m/s", gt=0, description="regularisation speed of the Coulomb part (stick-slip width)")


class CircleConstraint(Strict):
    """The tip held on a circle of radius R centred at the base (eqs. 2.2-2.3).

    A further type (for example a straight wall) is added as one more class with its own
    ``type`` literal in :data:`Constraint` and one function in :mod:`nfexp.models.geometry`.
    """

    type: Literal[CONSTRAINTS.names] = F("circle", description="constraint surface: circle centred at the base")
    radius: float = F(0.5, "m", gt=0, description="R; must satisfy |l1 - l2| < R < l1 + l2")
    elbow: Literal[ELBOWS.names] = F(
        "down", description="branch: down gives q1 - q2 = +acos(hc) as in eq. 2.7, up the other sign")
    contact: Literal[CONTACTS.names] = F("rigid", description="rigid: the paper's two-sided holonomic constraint "
                                         "(KKT); compliant: a one-sided elastic surface (constraint.compliant)")
    compliant: CompliantContact = F(default_factory=CompliantContact, description="the compliant contact's law")
    friction: Friction = F(default_factory=Friction, description="friction along the surface (both contacts)")
    sensor_bandwidth: float = F(0.0, "Hz", ge=0, description="force sensor: a first-order low-pass of this bandwidth "
                                "before the sensor noise (0: ideal); simulation.controller: sampled only, below the "
                                "controller's Nyquist frequency")


Constraint = CircleConstraint

# ----------------------------------------------------------------------------- reference


class PathRef(Strict):
    """Polar angle phi of the tip along the constraint: start -> end, then hold (or periodic)."""

    start_deg: Optional[float] = F(None, "deg", description="start polar angle (give start_deg or start_rad)")
    end_deg: Optional[float] = F(None, "deg", description="end polar angle (give end_deg or end_rad)")
    start_rad: Optional[float] = F(None, "rad", description="start polar angle")
    end_rad: Optional[float] = F(None, "rad", description="end polar angle")
    profile: Literal[PATH_PROFILES.names] = F("quintic", description="motion profile of each move")
    duration: float = F(8.0, "s", gt=0, description="duration of one move")
    t_start: float = F(0.0, "s", ge=0, description="time the (first) move starts; before it the reference holds the start")
    accel_fraction: float = F(0.25, "", gt=0, le=0.5, description="trapezoidal only: fraction of the move spent accelerating (and as much decelerating)")
    motion: Literal[PATH_MOTIONS.names] = F(
        "point_to_point", description="point_to_point: one move then hold; periodic: back and forth for ever")
    dwell: float = F(0.0, "s", ge=0, description="periodic only: hold at each end before moving back")

    @model_validator(mode="after")
    def _angles(self):
        for which in ("start", "end"):
            d, r = getattr(self, f"{which}_deg"), getattr(self, f"{which}_rad")
            if d is not None and r is not None:
                raise PathError((f"{which}_rad",), r, f"give {which}_deg or {which}_rad, not both")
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

    profile: Literal[FORCE_PROFILES.names] = F(
        "quintic_ramp", description="constant: value; quintic_ramp: start_value -> value over rise_time from t_start; "
        "step: 0 before t_start, value after; sine: value + amplitude*sin(2 pi frequency (t - t_start))")
    value: float = F(10.0, "N/m or N", description="level (in the unit below)")
    unit: Literal["lambda", "N"] = F(
        "lambda", description="lambda: the Lagrange multiplier itself (N/m); N: tip normal force, lambda = F/(2R)")
    rise_time: float = F(1.0, "s", gt=0, description="quintic_ramp only: rise time")
    start_value: float = F(0.0, "N/m or N", ge=0, description="quintic_ramp only: the level the ramp starts from (a "
                           "preload: a one-sided surface must carry the arm from t = 0; docs/model.md)")
    t_start: float = F(0.0, "s", ge=0, description="ramp start / step time / sine phase origin")
    amplitude: float = F(0.0, "N/m or N", description="sine only: amplitude")
    frequency: float = F(0.0, "Hz", ge=0, description="sine only: frequency")


class Reference(Strict):
    path: PathRef = F(default_factory=PathRef, description="tip motion along the constraint")
    force: ForceRef = F(default_factory=ForceRef, description="desired contact force")


# ----------------------------------------------------------------------------- controller

Signal = Literal[SIGNALS.names]


class Gains(Strict):
    K_D: tuple[float, float] = F((1.0, 1.0), "N m s/rad", description="diagonal of the PD gain K_D (eq. 3.5)")
    Lambda: float = F(1.0, "1/s", gt=0, description="Lambda in s = de + Lambda e (eq. 3.1)")
    K_F: float = F(1.0, "", ge=0, description="force gain K_F (eq. 3.5)")

    @model_validator(mode="after")
    def _kd(self):
        if min(self.K_D) < 0:
            raise PathError(("K_D",), list(self.K_D), "entries must be >= 0")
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
                raise PathError((name,), v, f"has {len(v)} values but n = {self.n}")
        if self.widths is not None and min(self.widths) <= 0:
            raise PathError(("widths",), self.widths, "widths must be > 0")
        if self.range is not None and not self.range[1] > self.range[0]:
            raise PathError(("range",), list(self.range), "range must be [lo, hi] with hi > lo")
        return self


class Subsystem(Strict):
    """A two-input zero-order Sugeno system (eqs. 4.1-4.5) adding g_hat to one output."""

    target: Literal[TARGETS.names] = F(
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
    for k, tgt in enumerate(TARGETS.names):
        a, b = pairs[TARGETS.names[k % 3]]
        subs.append(Subsystem(target=tgt, output=1 if k < 3 else 2,
                              inputs=(MFInput(signal=a), MFInput(signal=b))))
    return subs


class FitOptions(Strict):
    grid: int = F(21, "", ge=3, le=201, description="grid points per input for the least-squares fit")
    ridge: float = F(1e-6, "", ge=0, description="ridge (Tikhonov) weight, relative to the mean diagonal of Phi^T Phi")
    margin: float = F(0.25, "", ge=0, description="the fit grid extends this fraction of the centre span beyond the outer centres")


class Compensator(Strict):
    type: Literal[COMPENSATORS.names] = F(
        "neuro_fuzzy", description="none: PD + force control; exact: nominal model f (eq. 3.4, computed torque); neuro_fuzzy: the paper; "
        "regressor: Slotine-Li adaptive control f_hat = Y a_hat (controller.regressor); rbf: a Gaussian RBF network on the "
        "subsystems' inputs and grids, centres and widths held, weights adapted")
    normalise: bool = F(False, description="rbf only: normalise each subsystem's basis, phi_j / sum phi (fuzzy basis "
                        "functions); false: the plain Gaussian RBF network")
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


class RegressorLaw(Strict):
    """Slotine-Li adaptive control (compensator type regressor): f_hat = Y a_hat, a_hat' = Gamma [Y^T E - sigma (a_hat - a)]."""

    _KEEP_ITEMS: typing.ClassVar[tuple] = ("Gamma", "initial")
    Gamma: Union[float, list[float], list[list[float]]] = F(
        1.0, "SI (a_i a_j per N m rad)", description="adaptation gain: a number (Gamma = that times the identity), 7 values "
        "(diagonal) or a 7x7 symmetric matrix; must be positive definite")
    initial: Union[Literal["zeros", "nominal"], list[float]] = F(
        "zeros", "SI (of a1..a7)", description="initial estimate a_hat(0): zeros, nominal (the controller's model a1..a7) or 7 values")
    bounds: dict[Literal[_A_NAMES], tuple[float, float]] = F(
        default_factory=dict, unit="SI (of a_i)", description="[min, max] of a_hat_i kept by projection; a_i left out is unbounded")
    sigma: float = F(0.0, "1/s", ge=0, description="sigma-modification: leak of a_hat towards the nominal model's a (0 = none)")

    def gamma_matrix(self):
        """Gamma as a 7x7 nested list (or a string saying why it cannot be one)."""
        G = self.Gamma
        if isinstance(G, (int, float)):
            return [[float(G) if i == j else 0.0 for j in range(7)] for i in range(7)]
        if all(isinstance(x, (int, float)) for x in G):
            if len(G) != 7:
                return f"has {len(G)} values: give 7 (the diagonal) or a 7x7 matrix"
            return [[float(G[i]) if i == j else 0.0 for j in range(7)] for i in range(7)]
        if len(G) != 7 or any(not isinstance(r, list) or len(r) != 7 for r in G):
            return "a matrix must be 7x7"
        return [[float(x) for x in r] for r in G]

    @model_validator(mode="after")
    def _check(self):
        errs = []
        G = self.gamma_matrix()
        if isinstance(G, str):
            errs.append(PathError(("Gamma",), self.Gamma, G))
        else:
            asym = max(abs(G[i][j] - G[j][i]) for i in range(7) for j in range(7))
            if asym > 1e-12 * max(1.0, max(abs(x) for r in G for x in r)):
                errs.append(PathError(("Gamma",), self.Gamma, "must be symmetric"))
            elif not _positive_definite(tuple(map(tuple, G))):
                errs.append(PathError(("Gamma",), self.Gamma, "must be positive definite"))
        if isinstance(self.initial, list) and len(self.initial) != 7:
            errs.append(PathError(("initial",), self.initial, f"has {len(self.initial)} values: give a1..a7"))
        for name, (lo, hi) in self.bounds.items():
            if lo > hi:
                errs.append(PathError(("bounds", name), [lo, hi], f"min {lo:g} > max {hi:g}"))
            elif self.initial == "zeros" and not lo <= 0.0 <= hi:
                errs.append(PathError(("initial",), "zeros", f"{name} = 0 is outside its bounds [{lo:g}, {hi:g}]"))
            elif isinstance(self.initial, list) and len(self.initial) == 7 and not lo <= self.initial[int(name[1]) - 1] <= hi:
                errs.append(PathError(("initial",), self.initial, f"{name} = {self.initial[int(name[1]) - 1]:g} is outside "
                                      f"its bounds [{lo:g}, {hi:g}]"))
        if errs:
            raise PathErrors(errs)
        return self


@functools.lru_cache(maxsize=256)
def _positive_definite(G: tuple) -> bool:
    """Cholesky without numpy (the schema imports no heavy module): True when every pivot is > 0.
    (Memoised: a study's runs repeat one Gamma; ``G`` is a tuple of rows.)"""
    n = len(G)
    L = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            acc = G[i][j] - sum(L[i][k] * L[j][k] for k in range(j))
            if i == j:
                if not acc > 0:
                    return False
                L[i][i] = math.sqrt(acc)
            else:
                L[i][j] = acc / L[j][j]
    return True


class Robust(Strict):
    """The robust term (eq. 4.10) in the form sigma = -K_z (||W|| + W_max) Ls / (||Ls|| + eps)."""

    K_z: float = F(0.05, "N m", ge=0, description="gain; 0 switches the robust term off")
    W_max: float = F(1.0, "N m", ge=0, description="assumed bound on the ideal weights' norm")
    eps: float = F(0.01, "rad/s", gt=0, description="boundary layer of the normalisation")


class Approach(Strict):
    """The approach phase of a run that starts off the surface (simulation.initial.gap > 0): radial
    position control towards the surface at a set speed until contact is detected from the measured
    force, then the hybrid law with a bumpless transfer (docs/model.md)."""

    speed: float = F(0.02, "m/s", gt=0, le=1, description="approach speed of the tip towards the surface")
    stiffness: float = F(2000.0, "N/m", gt=0, description="radial position gain of the approach law")
    damping: float = F(60.0, "N s/m", ge=0, description="radial velocity gain of the approach law")
    threshold: float = F(1.0, "N/m", gt=0, description="contact is detected when the measured lam stays at or above "
                         "this for the debounce time (and lost when it stays below)")
    debounce: float = F(0.003, "s", ge=0, description="debounce time of the contact detection")
    blend: float = F(0.05, "s", gt=0, description="time constant of the bumpless transfer: the approach law's force "
                     "term decays into the hybrid law's as exp(-(t - t_contact) / blend)")


class NominalModel(_BeliefData):
    """What the controller believes the arm is: its own physical data and geometry.

    Every field left out takes the plant's value (so by default the controller knows the plant
    exactly); the resolved file writes the belief out in full.  The nominal model gives the
    controller's inverse kinematics (theta_d), its Jacobian J (force law, eq. 3.5), the exact
    compensator f (eq. 3.4) and the target of ``initial_weights: fit``; the plant is never told.
    Give the physical data or a1..a7 (as the plant is given), then ``payload`` and ``scale``.
    """

    scale: dict[Literal[_A_NAMES], float] = F(
        default_factory=dict, description="then multiply these believed lumped parameters by the given factors")

    _WHOSE: typing.ClassVar[str] = "believed "

    def lumped(self) -> tuple[float, ...]:
        """The believed a1..a7: physical data or as given, plus the payload, times the scale factors."""
        a = list(super().lumped())
        for name, f in self.scale.items():
            a[int(name[1]) - 1] *= f
        return tuple(a)

    def fill_from(self, plant: "Plant") -> None:
        """Take the plant's value for every field left out (in place); raise PathError on a misfit.

        A believed a_i given (or a plant given as a1..a7) makes the belief lumped: the a_j left out
        take the plant's a_j (its data before the payload) and no physical data may be given.
        """
        mine_a = [getattr(self, n) is not None for n in _A_NAMES]
        mine_phys = [n for n in _PHYS if getattr(self, n) is not None]
        if any(mine_a) or plant.a1 is not None:
            if mine_phys:
                why = ("the plant is given as a1..a7: give the believed model as a1..a7 too (or use scale)"
                       if not any(mine_a) else "give either a1..a7 or the physical data, not both")
                raise PathError(("controller", "model", mine_phys[0]), getattr(self, mine_phys[0]), why)
            for n, a in zip(_A_NAMES, plant.lumped_given()):
                if getattr(self, n) is None:
                    setattr(self, n, a)
        else:
            for n in _PHYS:
                if getattr(self, n) is None:
                    setattr(self, n, getattr(plant, n))
        for n in ("l1", "l2", "g", "payload"):
            if getattr(self, n) is None:
                setattr(self, n, getattr(plant, n))
        try:
            why = self.mass_matrix_problem()
        except ValueError as ex:
            raise PathError(("controller", "model"), None, str(ex)) from None
        if why:
            raise PathError(("controller", "model"), None, why)
        a4, a5 = self.lumped()[3:5]
        if a4 < 0 or a5 < 0:
            raise PathError(("controller", "model"), None, f"believed friction must be >= 0 (a4={a4:g}, a5={a5:g})")


class Controller(Strict):
    model: NominalModel = F(default_factory=NominalModel, description="the controller's nominal model of the arm "
                            "(default: the plant's own data)")
    gains: Gains = F(default_factory=Gains, description="K_D, Lambda, K_F")
    compensator: Compensator = F(default_factory=Compensator, description="the compensatory control u_C = f_hat")
    adaptation: Adaptation = F(default_factory=Adaptation, description="online learning of the rule base")
    regressor: RegressorLaw = F(default_factory=RegressorLaw, description="the regressor law's gain, initial estimate, "
                                "bounds (compensator type regressor)")
    robust: Robust = F(default_factory=Robust, description="robust term")
    approach: Approach = F(default_factory=Approach, description="the approach phase (simulation.initial.gap > 0)")
    force_filter: float = F(0.0, "Hz", ge=0, description="the force law reads the measured force through a discrete "
                            "first-order low-pass of this bandwidth, run at the controller's ticks (0: none; a remedy "
                            "for the sampled force loop's limit, docs/model.md); simulation.controller: sampled only, "
                            "below the controller's Nyquist frequency")
    delay_compensation: Literal[DELAY_COMPENSATIONS.names] = F(
        "none", description="none: the law reads what was measured; predictor: with simulation.delay 1, the law "
        "reads q, dq and lam predicted one period ahead (when what it computes is applied) by its nominal model "
        "under the control it holds, and its references there (docs/model.md); simulation.controller: sampled "
        "with delay 1 only")


# ----------------------------------------------------------------------------- disturbances


def noise_identity(d) -> tuple:
    """What a noise event's realisation depends on (with the experiment's seed): type, target, seed.

    Never its place in the list: inserting or removing another event leaves it unchanged.
    """
    target = getattr(d, "joint", "force")
    return (d.type, target, d.seed)


class _Window(Strict):
    t_start: float = F(0.0, "s", ge=0, description="on from")
    t_end: Optional[float] = F(None, "s", description="off from (null = never)")

    @model_validator(mode="after")
    def _win(self):
        if self.t_end is not None and self.t_end <= self.t_start:
            raise PathError(("t_end",), self.t_end, f"must be after t_start = {self.t_start:g}")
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


def _noise_seed(derived_from: str) -> Any:
    """The ``seed`` field of a noise event (see :func:`noise_identity`); null: derived from ``derived_from``."""
    return F(None, "", ge=0, description="this event's own seed (with the experiment's); null: "
             f"derived from {derived_from}, never from its place in the list")


# TorqueNoise and ForceNoise: one seed field; rms and bandwidth differ in unit, default and description on
# purpose (a torque on a joint, a force on the sensor), so each declares its own
class TorqueNoise(_Window):
    type: Literal["torque_noise"] = "torque_noise"
    joint: Literal[1, 2] = F(description="which generalised force")
    rms: float = F(description="RMS of the band-limited noise", unit="N m", ge=0)
    bandwidth: float = F(20.0, "Hz", gt=0, description="cut-off of the 4th-order Butterworth that shapes white noise")
    seed: Optional[int] = _noise_seed("its type and joint")


class ForceNoise(_Window):
    type: Literal["force_noise"] = "force_noise"
    rms: float = F(description="RMS of the noise on the measured force", unit="N/m or N", ge=0)
    unit: Literal["lambda", "N"] = F("lambda", description="unit of rms, as in reference.force")
    bandwidth: float = F(100.0, "Hz", gt=0, description="noise bandwidth (Butterworth cut-off)")
    seed: Optional[int] = _noise_seed("its type")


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
    theta_error: float = F(0.0, "rad", description="start this far along the constraint from the reference's start "
                           "(theta(0) - theta_d(0) when the controller's model is the plant's)")
    dtheta: float = F(0.0, "rad/s", description="initial velocity along the constraint")
    gap: float = F(0.0, "m", ge=0, le=1, description="start this far off the surface (|tip| = R + gap at the "
                   "reference's start angle, at rest); constraint.contact: compliant only")
    constraint_offset: float = F(0.0, "rad", ge=-0.5, le=0.5, description="start off the constraint: q1 - q2 = delta + "
                                 "this at t = 0, so h(0) != 0; the Baumgarte terms pull the tip back")


class Limits(Strict):
    """Divergence limits: the constraint holds the arm, so the force, the control and the rule base
    can blow up while the joints look calm; each is bounded."""

    speed: float = F(100.0, "rad/s", gt=0, description="largest joint speed |dq1|, |dq2|")
    force: float = F(1e6, "N/m", gt=0, description="largest contact force |lam|")
    control: float = F(1e6, "N m", gt=0, description="largest control |u1|, |u2|")
    weights: float = F(1e6, "N m", gt=0, description="largest norm of the conclusions ||W||")


class Simulation(Strict):
    t_end: float = F(10.0, "s", gt=0, description="simulated time")
    dt: float = F(0.001, "s", gt=0, description="integration step (and the output step)")
    integrator: Literal["rk4", "solve_ivp"] = F(
        "rk4", description="rk4: fixed-step, compiled; solve_ivp: scipy DOP853 as an accuracy reference (continuous only)")
    controller: Literal["continuous", "sampled"] = F(
        "continuous", description="continuous: the lambda-loop solved exactly; sampled: zero-order hold at controller_dt from the last measured force (the co-simulation twin)")
    controller_dt: Optional[float] = F(None, "s", gt=0, description="sampled only: controller period, a multiple of dt (null = dt)")
    delay: Literal[0, 1] = F(0, "", description="sampled only: controller periods between measurement and actuation; "
                             "0: u_k from what is measured at t_k (a Gauss-Seidel co-simulation with the feedthrough "
                             "controller); 1: u_k computed at t_(k-1) and held a period (the controller FMU exported "
                             "with delay 1, in any master: libcosim, Ecos, nfexp cosim)")
    rtol: float = F(1e-10, "", gt=0, description="solve_ivp only: relative tolerance")
    atol: float = F(1e-12, "", gt=0, description="solve_ivp only: absolute tolerance")
    baumgarte: Baumgarte = F(default_factory=Baumgarte, description="constraint stabilisation in the KKT solve")
    initial: Initial = F(default_factory=Initial, description="initial state")
    limits: Limits = F(default_factory=lambda: Limits(), description="a run that crosses one of these (or turns "
                       "non-finite) is stopped as diverged, keeping its rows")


class Output(Strict):
    dir: str = F("results", description="base folder; the run goes to <dir>/<name>/<run-id>/")
    every: int = F(1, "", ge=1, le=10**12, description="write every n-th step to timeseries.parquet")
    rulebase_every: int = F(10, "", ge=1, le=10**12, description="write the weights, centres and widths every n-th step to rulebase.parquet")
    rerun: bool = F(False, description="also write run.rrd, the Rerun recording of the run folder (nfexp view RUN_DIR opens it)")
    flush_seconds: float = F(5.0, "s", gt=0.0, le=3600.0,
                             description="rows wait at most this long (wall time) before they are committed to disk: "
                                         "what a crash or a kill can lose; shorter: more, smaller parts while the run "
                                         "goes (the final file is the same); not part of a sweep's run id")


#: the units a plant signal may be given in, other than ours: which of our signals each fits
SIGNAL_UNITS = {"deg": ("q1", "q2", "phi"), "deg/s": ("dq1", "dq2"), "deg/s2": ("ddq1", "ddq2"), "N": ("lam",)}


class SignalConvention(Strict):
    """How a plant FMU gives one of our signals: theirs = scale x (ours in ``unit``) + offset."""

    unit: Optional[Literal[tuple(SIGNAL_UNITS)]] = F(
        None, description="their unit, when not ours: deg (q1, q2, phi), deg/s (dq1, dq2), deg/s2 (ddq1, ddq2), "
        "N (lam as the contact force F = 2 R lam, R = constraint.radius); null: ours (rad, N/m, ...)")
    scale: float = F(1.0, "", description="their value = scale x ours (in their unit) + offset; -1: the opposite sign")
    offset: float = F(0.0, "their unit", description="their zero (e.g. -90 for a shoulder angle from the vertical in deg)")

    @model_validator(mode="after")
    def _scale(self):
        if not (math.isfinite(self.scale) and self.scale != 0.0):
            raise PathError(("scale",), self.scale, "must be finite and not 0")
        if not math.isfinite(self.offset):
            raise PathError(("offset",), self.offset, "must be finite")
        return self


class CosimModel(Strict):
    """One side of a co-simulation (``nfexp cosim``): which FMU, and how its names map to ours."""

    fmu: Optional[str] = F(None, description="path of the FMU; null: ours, built from this file (the command line's "
                           "--controller / --plant override it)")
    variables: dict[str, str] = F(default_factory=dict, description="our signal name -> the FMU's variable, e.g. "
                                  "u1: drive.torque[1]; empty: the FMU uses our names")
    parameters: dict[str, str] = F(default_factory=dict, description="our parameter name -> the FMU's parameter, "
                                   "set to this file's value (e.g. l1: arm.length1)")
    values: dict[str, float] = F(default_factory=dict, description="the FMU's parameter -> a value to set")
    angles: Literal["absolute", "relative"] = F(
        "absolute", description="plant only: relative: the FMU's second joint angle is the elbow's relative one, "
        "q_rel2 = q2 - q1 (so q2 = q1 + q_rel2; rates and accelerations too; a mapped q2_0 is set as q2_0 - q1_0)")
    torques: Literal["generalised", "motor"] = F(
        "generalised", description="plant only: motor: the FMU's inputs are motor torques tau1 = u1 + u2, tau2 = u2 "
        "(our generalised forces u1 = tau1 - tau2, u2 = tau2); tau_d1, tau_d2 likewise")
    signals: dict[str, SignalConvention] = F(
        default_factory=dict, description="plant only: our signal -> its unit, scale and offset in the FMU (signals "
        "and the initial state q1_0 .. dq2_0 mapped in parameters)")


class Cosim(Strict):
    """Co-simulation (``nfexp cosim``): the FMUs of each side and their name maps."""

    controller: CosimModel = F(default_factory=CosimModel, description="the controller side")
    plant: CosimModel = F(default_factory=CosimModel, description="the plant side (a third party's plant FMU plugs in here)")
    fmi: Literal[2, 3] = F(2, "", description="FMI version of the FMUs nfexp builds for a co-simulation")

    @model_validator(mode="after")
    def _names(self):
        known = {"controller": set(CONTROLLER_INPUTS.names) | set(CONTROLLER_OUTPUTS.names),
                 "plant": set(PLANT_INPUTS.names) | set(PLANT_OUTPUTS.names)}
        for side in ("controller", "plant"):
            m = getattr(self, side)
            for ours, theirs in m.variables.items():
                if ours not in known[side] and not (side == "controller" and ours.startswith("ghat_")):
                    raise PathError((side, "variables", ours), theirs,
                                    f"not a {side} signal (one of {', '.join(sorted(known[side]))})")
            dup = {t for t in m.variables.values() if list(m.variables.values()).count(t) > 1}
            if dup:
                raise PathError((side, "variables"), sorted(dup)[0], "two of our signals map to the same variable")
        c = self.controller
        for name, default in (("angles", "absolute"), ("torques", "generalised"), ("signals", {})):
            v = getattr(c, name)
            if v != default:
                shown = {k: x.model_dump() for k, x in v.items()} if name == "signals" else v
                raise PathError(("controller", name), shown, "a convention of the plant side only")
        for ours, conv in self.plant.signals.items():
            if ours not in known["plant"]:
                raise PathError(("plant", "signals", ours), conv.unit,
                                f"not a plant signal (one of {', '.join(sorted(known['plant']))})")
            if conv.unit is not None and ours not in SIGNAL_UNITS[conv.unit]:
                fits = [u for u, sig in SIGNAL_UNITS.items() if ours in sig]
                raise PathError(("plant", "signals", ours, "unit"), conv.unit,
                                f"not a unit of {ours} ({', '.join(fits) if fits else 'ours only'})")
        return self


class Metrics(Strict):
    last_window: float = F(2.0, "s", gt=0, description="window at the end for e_rms_last, e_max_last")
    force_from: float = F(2.0, "s", ge=0, description="force error metrics use t >= force_from (after the transient)")


# ----------------------------------------------------------------------------- experiment


class Experiment(Strict):
    name: str = F("experiment", description="names the results folder", pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$",
                  max_length=100)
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
    cosim: Cosim = F(default_factory=Cosim, description="co-simulation with FMUs (nfexp cosim only)")

    @model_validator(mode="after")
    def _cross(self):
        """Checks across sections; every problem found is raised at once (PathErrors)."""
        errs: list[PathError] = []
        p, c, s = self.plant, self.constraint, self.simulation
        geo = (("plant",), ("constraint",))
        lo, hi = abs(p.l1 - p.l2), p.l1 + p.l2
        if not (lo < c.radius < hi):
            errs.append(PathError(("constraint", "radius"), c.radius,
                                  f"unreachable: need |l1 - l2| < R < l1 + l2, i.e. {lo:g} < R < {hi:g} m", geo))
        nm = self.controller.model
        try:
            nm.fill_from(p)
        except (OverflowError, ZeroDivisionError):
            errs.append(PathError(("controller", "model"), None, "the believed data overflow",
                                  (("controller", "model"), ("plant",))))
        except PathError as ex:
            ex.depends = (("controller", "model"), ("plant",))
            errs.append(ex)
        else:
            lo, hi = abs(nm.l1 - nm.l2), nm.l1 + nm.l2
            if (nm.l1, nm.l2) != (p.l1, p.l2) and not (lo < c.radius < hi):
                which = "l1" if nm.l1 != p.l1 else "l2"
                errs.append(PathError(("controller", "model", which), getattr(nm, which),
                                      f"the controller's model cannot reach the circle: need |l1 - l2| < R < l1 + l2, "
                                      f"i.e. {lo:g} < R = {c.radius:g} < {hi:g} m", geo + (("controller", "model"),)))
        seen: dict[tuple, int] = {}
        for i, d in enumerate(self.disturbances):
            if d.type in ("torque_noise", "force_noise"):
                key = noise_identity(d)
                if key in seen:
                    errs.append(PathError(("disturbances", i, "seed"), d.seed,
                                          f"the same noise as disturbances[{seen[key]}] (same type, target and seed): "
                                          f"give one of them its own seed"))
                seen[key] = i
                fs = 2.0 / s.dt               # the noise grid (the RK4 stage times)
                if d.bandwidth < NOISE_MIN_BANDWIDTH * fs:
                    errs.append(PathError(("disturbances", i, "bandwidth"), d.bandwidth,
                                          f"below {NOISE_MIN_BANDWIDTH:g} x the noise grid's rate ({fs:g} Hz at dt = "
                                          f"{s.dt:g} s), i.e. {NOISE_MIN_BANDWIDTH * fs:g} Hz: a drift, not noise "
                                          f"(its filter would need a longer start than it is worth)",
                                          (("disturbances",), ("simulation",))))
        n = s.t_end / s.dt
        if not n <= MAX_STEPS + 0.5:  # (also catches an overflow to inf)
            errs.append(PathError(("simulation", "dt"), s.dt, f"more than 1e10 steps (t_end / dt = {n:.3g})"))
        elif round(n) < 1:
            errs.append(PathError(("simulation", "t_end"), s.t_end, f"shorter than one step dt = {s.dt:g} s (nothing "
                                                                     f"would be simulated)"))
        elif abs(n - round(n)) > 1e-6 * max(1.0, n):
            errs.append(PathError(("simulation", "t_end"), s.t_end, f"must be a whole number of steps dt = {s.dt:g} s"))
        gap = s.initial.gap
        if gap > 0:
            if c.contact != "compliant":
                errs.append(PathError(("simulation", "initial", "gap"), gap, "a rigid contact cannot start off the "
                                      "surface: use constraint.contact: compliant", (("constraint", "contact"),)))
            elif s.integrator != "rk4":
                errs.append(PathError(("simulation", "initial", "gap"), gap, "the approach phase needs "
                                      "simulation.integrator: rk4 (its contact detection acts between steps)",
                                      (("simulation", "integrator"),)))
            elif not c.radius + gap < p.l1 + p.l2:
                errs.append(PathError(("simulation", "initial", "gap"), gap,
                                      f"beyond reach: R + gap = {c.radius + gap:g} m must be below l1 + l2 = "
                                      f"{p.l1 + p.l2:g} m", geo))
        # the two bandwidths the sampled controller sees (the force sensor's, the force law's filter):
        # sampled mode only, and below the Nyquist frequency of its period
        T = s.controller_dt if s.controller_dt is not None else s.dt
        for where, f, needs in ((("constraint", "sensor_bandwidth"), c.sensor_bandwidth,
                                 "the force-sensor model needs simulation.controller: sampled"),
                                (("controller", "force_filter"), self.controller.force_filter,
                                 "the force law's filter runs at the controller's ticks: it needs "
                                 "simulation.controller: sampled")):
            if not f > 0:
                continue
            if s.controller != "sampled":
                errs.append(PathError(where, f, needs, (("simulation", "controller"),)))
            elif f >= 0.5 / T:
                errs.append(PathError(where, f, f"above the Nyquist frequency of the sampled controller ({0.5 / T:g} Hz "
                                      f"at controller_dt = {T:g} s)", (("simulation",),)))
        if s.controller_dt is not None:
            if s.controller != "sampled":
                errs.append(PathError(("simulation", "controller_dt"), s.controller_dt, "only used with controller: sampled"))
            else:
                m = s.controller_dt / s.dt
                if m < 1 - 1e-9 or abs(m - round(m)) > 1e-6:
                    errs.append(PathError(("simulation", "controller_dt"), s.controller_dt,
                                          f"must be a whole multiple of dt = {s.dt:g} s"))
                elif s.controller_dt > s.t_end * (1 + 1e-9):      # (also bounds the steps per period)
                    errs.append(PathError(("simulation", "controller_dt"), s.controller_dt,
                                          f"longer than the run (t_end = {s.t_end:g} s): at most t_end"))
        if s.delay != 0 and s.controller != "sampled":
            errs.append(PathError(("simulation", "delay"), s.delay, "only used with controller: sampled"))
        dc = self.controller.delay_compensation
        if dc != "none" and (s.controller != "sampled" or s.delay != 1):
            errs.append(PathError(("controller", "delay_compensation"), dc, "predicts over one period of delay: "
                                  "needs simulation.controller: sampled and simulation.delay: 1",
                                  (("simulation",),)))
        elif dc != "none" and gap > 0:
            errs.append(PathError(("controller", "delay_compensation"), dc, "not with the approach phase "
                                  "(simulation.initial.gap > 0): the predictor's model is the rigid circle",
                                  (("simulation", "initial", "gap"),)))
        if s.integrator == "solve_ivp" and s.controller == "sampled":
            errs.append(PathError(("simulation", "integrator"), s.integrator, "solve_ivp is for controller: continuous only"))
        comp = self.controller.compensator
        cc = (("controller", "compensator"),)
        if comp.subsystems is not None and sum(b.inputs[0].n * b.inputs[1].n for b in comp.subsystems) > MAX_RULES:
            errs.append(PathError(("controller", "compensator", "subsystems"), None,
                                  f"more than {MAX_RULES} rules in all", cc))
        elif comp.subsystems is not None:
            for i, sub in enumerate(comp.subsystems):
                nr = sub.inputs[0].n * sub.inputs[1].n
                at = ("controller", "compensator", "subsystems", i, "weights")
                if comp.initial_weights == "explicit":
                    if sub.weights is None:
                        errs.append(PathError(at, None, "initial_weights: explicit needs weights on every subsystem", cc))
                    elif len(sub.weights) != nr:
                        errs.append(PathError(at, sub.weights, f"needs n1*n2 = {nr} values", cc))
                elif sub.weights is not None:
                    errs.append(PathError(at, sub.weights, "weights are only read with initial_weights: explicit", cc))
        elif comp.initial_weights == "explicit":
            errs.append(PathError(("controller", "compensator", "initial_weights"), "explicit",
                                  "needs subsystems with weights", cc))
        if comp.type == "regressor" and comp.subsystems is not None and \
                sum(b.inputs[0].n * b.inputs[1].n for b in comp.subsystems) < 7:
            errs.append(PathError(("controller", "compensator", "subsystems"), None,
                                  "the regressor law keeps a_hat1..a7 in the rule base's W block: give at least 7 rules", cc))
        if comp.normalise and comp.type != "rbf":
            errs.append(PathError(("controller", "compensator", "normalise"), True, "only used with type: rbf", cc))
        if comp.normalise and comp.type == "rbf" and comp.initial_weights == "fit":
            errs.append(PathError(("controller", "compensator", "initial_weights"), "fit",
                                  "not with normalise: true (the fit is the unnormalised basis's)", cc))
        g = self.controller.gains
        if comp.type in ("neuro_fuzzy", "regressor", "rbf") and self.controller.adaptation.force_gain > 0 \
                and not sum(g.K_D) > 0:
            errs.append(PathError(("controller", "gains", "K_D"), list(g.K_D),
                                  "the force-augmented law (adaptation.force_gain > 0) divides by the mean K_D: "
                                  "give K_D > 0", (("controller",),)))
        if errs:
            raise PathErrors(errs)
        return self


