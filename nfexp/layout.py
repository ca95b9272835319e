"""Every numeric layout of nfexp, declared once: names, units, descriptions, causality.

The kernels read flat float64 vectors and small tables by position; this module is the only
place where a position is given a meaning.  Everything else is derived from it:

* the slot indices the kernels use (``PC.K_F``, ``CO.u1``: :class:`enum.IntEnum` members, which
  numba compiles to constants, so naming a slot costs nothing);
* the Parquet column names of the signal table and the manual's signal reference (docs/runs.md);
* the model interfaces (inputs, outputs, parameters, states, with causality), from which the
  FMU's variables and the generated C header are made.

It imports nothing of nfexp (the bottom of the import graph).

Quantities are declared once in :data:`QUANTITIES`; a layout lists names of quantities (and may
give a quantity another description in its own context, e.g. the controller's input ``lam`` is
the *measured* force).
"""
from __future__ import annotations

import functools

from dataclasses import dataclass, replace
from enum import IntEnum


@dataclass(frozen=True)
class Var:
    """One named slot: SI unit, meaning, and (for model interfaces) its causality.

    causality: ``input`` | ``output`` | ``parameter`` | ``calculatedParameter`` (derived from the
    parameters at initialisation) | ``state`` | ``local``.
    ``source`` names the config field a parameter slot is a plain copy of (the packer reads it
    from there; ``codes`` turns an enumerated value into its integer code).
    """

    name: str
    unit: str = ""
    description: str = ""
    causality: str = "local"
    source: str = ""
    codes: "Codes | None" = None


class Layout:
    """An ordered, named set of slots; ``layout.index`` is the IntEnum of its positions."""

    def __init__(self, title: str, variables):
        self.title = title
        self.vars: tuple[Var, ...] = tuple(variables)
        names = [v.name for v in self.vars]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"layout {title}: duplicate names {dup}")
        self.index = IntEnum(title, [(n, i) for i, n in enumerate(names)])

    def __len__(self) -> int:
        return len(self.vars)

    def __iter__(self):
        return iter(self.vars)

    def __contains__(self, name: str) -> bool:
        return name in self.index.__members__

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.vars)

    def __getitem__(self, name: str) -> Var:
        return self.vars[self.index[name]]

    def position(self, name: str) -> int:
        return int(self.index[name])


class Codes:
    """An enumeration shared by the config (its Literal values) and the kernels (integer codes)."""

    def __init__(self, title: str, names, descriptions=None):
        self.title = title
        self.names: tuple[str, ...] = tuple(names)
        self.code = IntEnum(title, [(n, i) for i, n in enumerate(self.names)])
        self.descriptions = dict(descriptions or {})

    def __getitem__(self, name: str) -> int:
        return int(self.code[name])


# ----------------------------------------------------------------------------- quantities

_Q = [
    Var("t", "s", "time"),
    # the arm (plant)
    Var("q1", "rad", "absolute angle of link 1"),
    Var("q2", "rad", "absolute angle of link 2"),
    Var("dq1", "rad/s", "joint velocity 1"),
    Var("dq2", "rad/s", "joint velocity 2"),
    Var("ddq1", "rad/s^2", "acceleration 1, solved together with lam at this instant"),
    Var("ddq2", "rad/s^2", "acceleration 2, solved together with lam at this instant"),
    Var("lam", "N/m", "Lagrange multiplier: the contact force (tip force 2 R lam)"),
    Var("lam_meas", "N/m", "force the controller measured (lam plus sensor noise; sampled mode: at the last tick)"),
    Var("lam_sensor", "N/m", "the force sensor's output: lam through its first-order low-pass "
        "(constraint.sensor_bandwidth; lam itself when 0), before the sensor noise"),
    Var("x", "m", "tip x"),
    Var("y", "m", "tip y"),
    Var("h", "m^2", "constraint residual h(q) (drift)"),
    Var("phi", "rad", "tip polar angle"),
    Var("F_tip", "N", "tip normal force 2 R lam"),
    Var("penetration", "m", "penetration of the tip into the surface, R - r (r: the tip's distance from the base; rigid contact: the drift)"),
    Var("contact", "", "1 while the surface pushes (lam > 0), else 0"),
    Var("phase", "", "the phase of the controller's law applied: 0 approach, 1 contact, 2 lost (detected from the "
        "measured force)"),
    Var("u1", "N m", "applied generalised force 1 = uc1 + upd1 - uf1 - ur1 (eq. 3.5)"),
    Var("u2", "N m", "applied generalised force 2"),
    Var("tau_d1", "N m", "disturbance torque on q1"),
    Var("tau_d2", "N m", "disturbance torque on q2"),
    # the controller's tracking signals (eq. 3.1); this order is the SIGNAL code order
    Var("theta", "rad", "reduced coordinate theta = q1 (eq. 2.7)"),
    Var("dtheta", "rad/s", "its rate"),
    Var("v", "rad/s", "upsilon = dtheta_d + Lambda e"),
    Var("dv", "rad/s^2", "its rate"),
    Var("e", "rad", "motion error theta_d - theta (eq. 3.1)"),
    Var("de", "rad/s", "its rate"),
    Var("s", "rad/s", "filtered error de + Lambda e"),
    Var("theta_d", "rad", "desired theta (inverse kinematics of phi_d)"),
    Var("dtheta_d", "rad/s", "desired rate"),
    Var("ddtheta_d", "rad/s^2", "desired acceleration"),
    # the controller's other outputs
    Var("phi_d", "rad", "desired tip polar angle"),
    Var("lam_d", "N/m", "desired lambda"),
    Var("lam_err", "N/m", "lam_d - lam"),
    Var("lam_tilde", "N/m", "force error the controller sees, lam_d - lam_meas (eq. 3.1)"),
    Var("uc1", "N m", "compensator f_hat, component 1"),
    Var("uc2", "N m", "compensator f_hat, component 2"),
    Var("upd1", "N m", "PD part K_D L s, 1"),
    Var("upd2", "N m", "PD part K_D L s, 2"),
    Var("uf1", "N m", "force part J^T (lam_d + K_F lam_err), 1 (subtracted)"),
    Var("uf2", "N m", "force part, 2 (subtracted)"),
    Var("ur1", "N m", "robust term sigma, 1 (subtracted)"),
    Var("ur2", "N m", "robust term sigma, 2 (subtracted)"),
    Var("E1", "rad/s", "learning signal, component 1 (L s, or force-augmented)"),
    Var("E2", "rad/s", "learning signal, component 2"),
    Var("W_norm", "N m", "norm of all conclusions W (rbf: of its weights; regressor: ||a_hat||, mixed units)"),
    Var("J1", "m^2/rad", "the controller's constraint Jacobian dh/dq1 (its nominal geometry, eq. 2.4)"),
    Var("J2", "m^2/rad", "the controller's constraint Jacobian dh/dq2"),
]
QUANTITIES: dict[str, Var] = {v.name: v for v in _Q}


def _pick(names, causality: str = "local", **described) -> list[Var]:
    """Quantities by name, with a causality and optionally another description per name."""
    out = []
    for n in names.split():
        v = QUANTITIES[n]
        out.append(replace(v, causality=causality, description=described.get(n, v.description)))
    return out


# ----------------------------------------------------------------------------- enumerations

PATH_PROFILES = Codes("PathProfile", ("quintic", "trapezoidal", "cycloidal"))
PATH_MOTIONS = Codes("PathMotion", ("point_to_point", "periodic"))
FORCE_PROFILES = Codes("ForceProfile", ("constant", "quintic_ramp", "step", "sine"))
COMPENSATORS = Codes("Compensator", ("none", "exact", "neuro_fuzzy", "regressor", "rbf"))
CONSTRAINTS = Codes("Constraint", ("circle",))
ELBOWS = Codes("Elbow", ("down", "up"))
CONTACTS = Codes("Contact", ("rigid", "compliant"))
CONTACT_LAWS = Codes("ContactLaw", ("linear", "hunt_crossley"))
DELAY_COMPENSATIONS = Codes("DelayCompensation", ("none", "predictor"))
TARGETS = Codes("Target", ("g1", "g2", "g3", "g4", "g5", "g6"))
DISTURBANCE_KINDS = Codes("DisturbanceKind", ("torque_step", "torque_sine", "torque_noise", "force_noise"))
DISTURBANCE_TARGETS = Codes("DisturbanceTarget", ("joint1", "joint2", "force_sensor"))

# ----------------------------------------------------------------------------- controller

#: the tracking-signal block, the first slots of the controller's outputs; a subsystem input's
#: code is its position here
TRACKING = Layout("Tracking", _pick("theta dtheta v dv e de s theta_d dtheta_d ddtheta_d", "output"))
SIGNALS = Codes("Signal", TRACKING.names)

CONTROLLER_INPUTS = Layout("ControllerInput", _pick(
    "q1 q2 dq1 dq2 lam", "input", lam="measured contact force (Lagrange multiplier) the controller reads"))

#: controller outputs, in this order; then one ghat_k per subsystem (``CO_N`` onwards)
CONTROLLER_OUTPUTS = Layout("ControllerOutput", list(TRACKING) + _pick(
    "phi_d lam_d lam_tilde u1 u2 uc1 uc2 upd1 upd2 uf1 uf2 ur1 ur2 E1 E2 W_norm J1 J2 lam_meas phase", "output",
    lam_meas="the force the control law read: the measured lam through controller.force_filter (lam when 0); "
             "with controller.delay_compensation: predictor, the lam it predicted for the next tick",
    phase="the phase of the law these outputs come from: 0 approach, 1 contact, 2 lost (detected from the measured "
          "force; always 1 when the run starts in contact)"))
CO = CONTROLLER_OUTPUTS.index
CO_N = len(CONTROLLER_OUTPUTS)
GHAT_DOC = ("N m", "output of neuro-fuzzy subsystem k (k = 1..n_sub; exact compensator: its g_k; rbf: its network; "
            "regressor: the g_k term group of Y a_hat)")


def _p(name, unit, description, source="", causality="parameter", codes=None):
    return Var(name, unit, description, causality, source, codes)


_A_UNITS = ("kg m^2", "kg m^2", "kg m^2", "N m s", "N m s", "N m", "N m")

CONTROLLER_PARAMS = Layout("ControllerParam", [
    *[_p(f"a{i + 1}", _A_UNITS[i], f"nominal lumped parameter a{i + 1} (eq. 2.5) of the controller's model")
      for i in range(7)],
    _p("l1", "m", "nominal length of link 1 (inverse kinematics, Jacobian)", "controller.model.l1"),
    _p("l2", "m", "nominal length of link 2", "controller.model.l2"),
    _p("R", "m", "radius of the constraint circle", "constraint.radius"),
    _p("elbow", "", "branch: +1 down (q1 - q2 = +acos(hc), eq. 2.7), -1 up"),
    _p("delta", "rad", "q1 - q2 on the constraint (eq. 2.7)", causality="calculatedParameter"),
    _p("sin_delta", "", "sin(delta)", causality="calculatedParameter"),
    _p("cos_delta", "", "cos(delta) = hc", causality="calculatedParameter"),
    _p("theta_offset", "rad", "theta - phi on the constraint: atan2(l2 sin delta, l1 + l2 cos delta)",
       causality="calculatedParameter"),
    _p("K_D1", "N m s/rad", "PD gain K_D, entry 1 (eq. 3.5)", "controller.gains.K_D[0]"),
    _p("K_D2", "N m s/rad", "PD gain K_D, entry 2", "controller.gains.K_D[1]"),
    _p("Lambda", "1/s", "Lambda in s = de + Lambda e (eq. 3.1)", "controller.gains.Lambda"),
    _p("K_F", "", "force gain K_F (eq. 3.5)", "controller.gains.K_F"),
    _p("K_D_mean", "N m s/rad", "mean of the K_D entries (force-augmented law)", causality="calculatedParameter"),
    _p("kappa_F", "rad/N m s", "force-augmented learning gain gamma (1 + K_F) / k_D; 0 when gamma = 0 or k_D <= 0 "
       "(the one place this is decided)", causality="calculatedParameter"),
    _p("F_W", "", "conclusion adaptation gain (eq. 4.8)", "controller.adaptation.F_W"),
    _p("F_c", "", "centre adaptation gain (eq. 4.9)", "controller.adaptation.F_c"),
    _p("F_r", "", "width adaptation gain (eq. 4.9)", "controller.adaptation.F_r"),
    _p("k", "", "e-modification gain", "controller.adaptation.k"),
    _p("gamma", "", "force-augmented adaptation gain", "controller.adaptation.force_gain"),
    _p("adapt_W", "", "1: adapt the conclusions W, 0: hold them", "controller.adaptation.weights"),
    _p("adapt_c", "", "1: adapt the centres c", "controller.adaptation.centres"),
    _p("adapt_r", "", "1: adapt the widths r", "controller.adaptation.widths"),
    _p("K_z", "N m", "robust term gain (eq. 4.10)", "controller.robust.K_z"),
    _p("W_max", "N m", "assumed bound on the ideal weights' norm", "controller.robust.W_max"),
    _p("eps", "rad/s", "boundary layer of the robust term", "controller.robust.eps"),
    _p("path_profile", "", "0 quintic, 1 trapezoidal, 2 cycloidal", "reference.path.profile", codes=PATH_PROFILES),
    _p("path_motion", "", "0 point to point, 1 periodic", "reference.path.motion", codes=PATH_MOTIONS),
    _p("phi_start", "rad", "start polar angle of the tip"),
    _p("phi_end", "rad", "end polar angle of the tip"),
    _p("path_t_start", "s", "time the (first) move starts", "reference.path.t_start"),
    _p("path_duration", "s", "duration of one move", "reference.path.duration"),
    _p("accel_fraction", "", "trapezoidal profile: fraction of a move spent accelerating",
       "reference.path.accel_fraction"),
    _p("dwell", "s", "periodic motion: hold at each end", "reference.path.dwell"),
    _p("force_profile", "", "0 constant, 1 quintic ramp, 2 step, 3 sine", "reference.force.profile",
       codes=FORCE_PROFILES),
    _p("lam_d_value", "N/m", "desired force level, in lambda units"),
    _p("force_t_start", "s", "ramp start / step time / sine phase origin", "reference.force.t_start"),
    _p("rise_time", "s", "quintic ramp rise time", "reference.force.rise_time"),
    _p("force_amplitude", "N/m", "sine amplitude, in lambda units"),
    _p("force_frequency", "Hz", "sine frequency", "reference.force.frequency"),
    _p("lam_d_start", "N/m", "quintic ramp: the level it starts from, in lambda units"),
    _p("compensator", "", "0 none, 1 exact (nominal model, eq. 3.4), 2 neuro-fuzzy (eq. 4.6), 3 regressor "
       "(Slotine-Li, f_hat = Y a_hat), 4 rbf (Gaussian RBF network, fixed centres and widths)",
       "controller.compensator.type", codes=COMPENSATORS),
    _p("normalise", "", "rbf: 1 normalises each subsystem's basis phi_j / sum phi (fuzzy basis functions), 0 not",
       "controller.compensator.normalise"),
    _p("sigma_a", "", "regressor: sigma-modification gain (leak of a_hat towards the nominal a)",
       "controller.regressor.sigma"),
    *[_p(f"a_lo{i + 1}", _A_UNITS[i], f"regressor: lower bound of a_hat{i + 1} (projection; -DBL_MAX = none)")
      for i in range(7)],
    *[_p(f"a_hi{i + 1}", _A_UNITS[i], f"regressor: upper bound of a_hat{i + 1} (projection; DBL_MAX = none)")
      for i in range(7)],
    *[_p(f"Gamma{i + 1}{j + 1}", "", f"regressor: adaptation gain matrix Gamma, row {i + 1}, column {j + 1} (SI units of "
         f"a{i + 1} a{j + 1} per N m rad/s s)") for i in range(7) for j in range(7)],
    _p("constraint", "", "constraint surface: 0 circle", "constraint.type", codes=CONSTRAINTS),
    # the approach phase (nfexp.sim.loops; fmu/controller.c mirrors it)
    _p("approach", "", "1: start in the approach phase (simulation.initial.gap > 0), 0: in contact"),
    _p("approach_speed", "m/s", "approach speed", "controller.approach.speed"),
    _p("approach_K", "N/m", "radial position gain of the approach law", "controller.approach.stiffness"),
    _p("approach_D", "N s/m", "radial velocity gain of the approach law", "controller.approach.damping"),
    _p("contact_threshold", "N/m", "contact detection threshold on the measured lam", "controller.approach.threshold"),
    _p("contact_debounce", "s", "contact detection debounce time", "controller.approach.debounce"),
    _p("blend", "s", "bumpless transfer time constant", "controller.approach.blend"),
    # the force law's low-pass (nfexp.models.controller.force_lowpass; fmu/controller.c mirrors it)
    _p("force_filter", "Hz", "bandwidth of the force law's first-order low-pass on the measured force (0: none)",
       "controller.force_filter"),
    # the one-step predictor of the delay-1 sampled loop (nfexp.models.controller.predict_inputs; fmu/controller.c)
    _p("delay_compensation", "", "0 none, 1 predictor: with one period of delay the law reads q, dq and lam "
       "advanced by one period with the nominal model under the held control", "controller.delay_compensation",
       codes=DELAY_COMPENSATIONS),
    # the approach phase's own state (set and kept by the loops and the controller sides, reset at t = 0)
    _p("ap_phase", "", "phase now: 0 approach, 1 contact, 2 lost", causality="local"),
    _p("ap_timer", "s", "how long the detection has seen the pending change", causality="local"),
    _p("ap_ell", "N/m", "force-term offset at the transfer (approach law minus hybrid law)", causality="local"),
    _p("ap_t_contact", "s", "time contact was detected", causality="local"),
    _p("ap_r0", "m", "the tip's distance from the base at t = 0 (the controller's geometry)", causality="local"),
])
PC = CONTROLLER_PARAMS.index

# the tables below share the shape of a declaration (Layout(name, [Var(...), ...])), not its content

#: the rule-base structure: one int row per subsystem
SUBSYSTEM_TABLE = Layout("SubsystemColumn", [
    Var("input1", "", "code of input signal x1 (a TRACKING position)"),
    Var("input2", "", "code of input signal x2"),
    Var("output", "", "component of f_hat it adds to: 0 or 1 (eq. 3.6)"),
    Var("target", "", "the g_k it approximates: 0..5 (eq. 3.7)"),
    Var("first", "", "index of its first rule in W (rules of a subsystem are contiguous)"),
    Var("n1", "", "membership functions on x1"),
    Var("n2", "", "membership functions on x2 (rule j = (i1, i2), i2 fastest)"),
])
NF = SUBSYSTEM_TABLE.index

#: the controller's state z: five blocks of NR values each (struct of arrays, so the per-rule loops
#: vectorise): conclusion w_j, centres c_j1, c_j2 and widths r_j1, r_j2 of rule j (eqs. 4.2-4.5)
RULE_STATE = Layout("RuleStateBlock", [
    Var("W", "N m", "conclusion w_j of rule j (eq. 4.2); rbf: weight j; regressor: slots 1..7 hold a_hat1..7", "state"),
    Var("c1", "input 1 unit", "centre c_j1 of rule j's MF on input 1 (eq. 4.4)", "state"),
    Var("c2", "input 2 unit", "centre c_j2 on input 2", "state"),
    Var("r1", "1/input 1 unit", "width r_j1 of rule j's MF on input 1 (eq. 4.4)", "state"),
    Var("r2", "1/input 2 unit", "width r_j2 on input 2", "state"),
])
RS = RULE_STATE.index

#: the controller's per-rule workspace: one row of NR values each, recomputed at every outputs call
RULE_WORK = Layout("RuleWorkRow", [
    Var("phi", "", "premise phi_j (eq. 4.5)"),
    Var("dphi_dc1", "1/input 1 unit", "d phi_j / d c_j1 (the paper's B)"),
    Var("dphi_dc2", "1/input 2 unit", "d phi_j / d c_j2"),
    Var("dphi_dr1", "input 1 unit", "d phi_j / d r_j1 (the paper's A)"),
    Var("dphi_dr2", "input 2 unit", "d phi_j / d r_j2"),
    Var("x1", "input 1 unit", "rule j's input 1 (its subsystem's x1)"),
    Var("x2", "input 2 unit", "rule j's input 2"),
    Var("E", "rad/s", "the learning signal of rule j's output"),
])
RW = RULE_WORK.index


# ----------------------------------------------------------------------------- plant

PLANT_INPUTS = Layout("PlantInput", _pick("u1 u2 tau_d1 tau_d2", "input"))
PLANT_STATES = Layout("PlantState", _pick("q1 q2 dq1 dq2", "state"))
PLANT_OUTPUTS = Layout("PlantOutput", _pick("q1 q2 dq1 dq2 ddq1 ddq2 lam x y h phi F_tip lam_sensor", "output"))
PO = PLANT_OUTPUTS.index
XP = PLANT_STATES.index
#: the model-exchange plant's continuous states: the arm's (PLANT_STATES), then, with a force-sensor model
#: (constraint.sensor_bandwidth > 0), the sensor's first-order low-pass output (its output lam_sensor reads it)
PLANT_ME_STATES = Layout("PlantMeState", list(PLANT_STATES) + _pick("lam_sensor", "state"))
XM = PLANT_ME_STATES.index

PLANT_PARAMS = Layout("PlantParam", [
    _p("l1", "m", "length of link 1", "plant.l1"),
    _p("l2", "m", "length of link 2", "plant.l2"),
    _p("R", "m", "radius of the constraint circle", "constraint.radius"),
    _p("elbow", "", "branch of the initial state: +1 down, -1 up"),
    _p("alpha", "1/s", "Baumgarte damping (h'' + 2 alpha h' + beta^2 h = 0)", "simulation.baumgarte.alpha"),
    _p("beta", "1/s", "Baumgarte stiffness", "simulation.baumgarte.beta"),
    _p("constraint", "", "constraint surface: 0 circle", "constraint.type", codes=CONSTRAINTS),
    _p("delta", "rad", "q1 - q2 on the constraint (eq. 2.7)", causality="calculatedParameter"),
    _p("sin_delta", "", "sin(delta)", causality="calculatedParameter"),
    _p("cos_delta", "", "cos(delta) = hc", causality="calculatedParameter"),
    _p("theta_offset", "rad", "q1 - phi on the constraint", causality="calculatedParameter"),
    # real contact (docs/model.md, "Compliant contact and friction"); fmu/plant.c mirrors them
    _p("contact", "", "0 rigid (KKT, the paper's), 1 compliant (unconstrained arm, normal force from the penetration)",
       "constraint.contact", codes=CONTACTS),
    _p("contact_law", "", "compliant normal force: 0 linear spring-damper, 1 Hunt-Crossley",
       "constraint.compliant.law", codes=CONTACT_LAWS),
    _p("stiffness", "N/m", "contact stiffness k (Hunt-Crossley: N/m^n)", "constraint.compliant.stiffness"),
    _p("damping", "N s/m", "linear law: contact damping c", "constraint.compliant.damping"),
    _p("dissipation", "s/m", "Hunt-Crossley dissipation alpha", "constraint.compliant.dissipation"),
    _p("exponent", "", "Hunt-Crossley exponent n", "constraint.compliant.exponent"),
    _p("contact_substeps", "", "RK4 sub-steps per simulation.dt (stiff contact)", "constraint.compliant.substeps"),
    _p("mu", "", "Coulomb friction coefficient along the surface", "constraint.friction.mu"),
    _p("viscous", "N s/m", "viscous friction along the surface (in contact)", "constraint.friction.viscous"),
    _p("v_stick", "m/s", "sliding speed of the tanh regularisation of Coulomb friction", "constraint.friction.v_stick"),
    _p("sensor_bandwidth", "Hz", "force sensor: first-order low-pass bandwidth (0: ideal; sampled loop only)",
       "constraint.sensor_bandwidth"),
])
PP = PLANT_PARAMS.index

#: the plant's lumped parameters over time: row i holds a1..a7 from time t on
PLANT_SEGMENTS = Layout("PlantSegmentColumn", [Var("t", "s", "switch time (-inf for the first row)")] + [
    Var(f"a{i + 1}", _A_UNITS[i], f"lumped a{i + 1} of the true plant from t on") for i in range(7)])

# ----------------------------------------------------------------------------- disturbances

DISTURBANCE_TABLE = Layout("DisturbanceColumn", [
    Var("kind", "", "a DISTURBANCE_KINDS code"),
    Var("target", "", "a DISTURBANCE_TARGETS code"),
    Var("t_start", "s", "on from"),
    Var("t_end", "s", "off from (inf = never)"),
    Var("amplitude", "N m or N/m", "amplitude or RMS"),
    Var("frequency", "Hz", "sine frequency"),
    Var("phase", "rad", "sine phase at t_start"),
    Var("noise_row", "", "row of the noise table (noise kinds), else -1"),
])
DT = DISTURBANCE_TABLE.index

# ----------------------------------------------------------------------------- the loops

#: what stopped a run early (0: nothing)
DIVERGENCE = Codes("Divergence", ("none", "non_finite", "speed", "force", "control", "rule_base"), {
    "non_finite": "a joint angle or velocity turned non-finite",
    "speed": "a joint speed |dq| exceeded simulation.limits.speed",
    "force": "the contact force |lam| exceeded simulation.limits.force (or turned non-finite)",
    "control": "a control |u| exceeded simulation.limits.control (or turned non-finite)",
    "rule_base": "the norm of the conclusions ||W|| exceeded simulation.limits.weights (or turned non-finite)",
})

#: the divergence limits a loop checks (from simulation.limits)
LIMITS = Layout("Limit", [
    Var("speed", "rad/s", "largest |dq1|, |dq2|", source="simulation.limits.speed"),
    Var("force", "N/m", "largest |lam|", source="simulation.limits.force"),
    Var("control", "N m", "largest |u1|, |u2|", source="simulation.limits.control"),
    Var("weights", "N m", "largest ||W||", source="simulation.limits.weights"),
])
LM = LIMITS.index

#: what a sampled loop carries from one chunk to the next besides the models' states
SAMPLED_CARRY = Layout("SampledCarry", [
    Var("u1", "N m", "control held since the last tick"),
    Var("u2", "N m", "control held since the last tick"),
    Var("lam_meas", "N/m", "force measured at the last tick"),
    Var("lam_sensor", "N/m", "the force sensor's low-pass output now (constraint.sensor_bandwidth > 0)"),
    Var("lam_filter", "N/m", "the force law's low-pass output at the last tick (controller.force_filter > 0)"),
])
SC = SAMPLED_CARRY.index

# ----------------------------------------------------------------------------- the signal table

SIGNAL_TABLE = Layout("SignalColumn", [QUANTITIES[n] for n in (
    "t q1 q2 dq1 dq2 ddq1 ddq2 theta dtheta theta_d dtheta_d ddtheta_d e de s v dv lam lam_meas lam_d "
    "lam_err u1 u2 uc1 uc2 upd1 upd2 uf1 uf2 ur1 ur2 tau_d1 tau_d2 x y h W_norm phi phi_d F_tip E1 E2 penetration contact phase"
).split()])
SG = SIGNAL_TABLE.index
SG_N = len(SIGNAL_TABLE)
G_TRUE_DOC = ("N m", "the true g_k (eq. 3.7) of the plant as it is at that time")


def _copy_map(src: Layout, skip=()) -> tuple[tuple[int, int], ...]:
    """(signal column, source slot) for every name the signal table shares with ``src``."""
    return tuple((int(SG[n]), src.position(n)) for n in SIGNAL_TABLE.names if n in src and n not in skip)


#: signal columns copied from the controller's outputs and from the plant's outputs; ``phi`` is
#: logged on phi_d's branch (unwrapped), so it is not a plain copy
SIG_FROM_CO = _copy_map(CONTROLLER_OUTPUTS)
SIG_FROM_PO = _copy_map(PLANT_OUTPUTS, skip=("phi",))


def signal_names(n_sub: int) -> list[str]:
    """Column names of the signal table: the base ones, then ghat_k and the true g_k."""
    return list(SIGNAL_TABLE.names) + [f"ghat_{k + 1}" for k in range(n_sub)] + [f"g_{k + 1}" for k in range(n_sub)]


def rulebase_names(sizes) -> list[str]:
    """Columns of the rule-base table: t, then the controller state in its order (RULE_STATE blocks):
    W_k_j, c_k_j_1, c_k_j_2, r_k_j_1, r_k_j_2 (subsystem k, rule j, input 1 or 2).

    ``sizes`` lists each subsystem's number of rules.
    """
    return list(_rulebase_names(tuple(int(n) for n in sizes)))


@functools.lru_cache(maxsize=64)
def _rulebase_names(sizes: tuple) -> tuple:
    # (made once per shape: a study's runs share it)
    sub_of = [(k + 1, j + 1) for k, n in enumerate(sizes) for j in range(n)]
    pat = {"W": "W_{k}_{j}", "c1": "c_{k}_{j}_1", "c2": "c_{k}_{j}_2", "r1": "r_{k}_{j}_1", "r2": "r_{k}_{j}_2"}
    return tuple(["t"] + [pat[b].format(k=k, j=j) for b in RULE_STATE.names for k, j in sub_of])


def signals_markdown() -> str:
    """The signal-table reference as Markdown (for the manual, docs/runs.md)."""
    rows = ["| column | unit | meaning |", "|---|---|---|"]
    rows += [f"| `{v.name}` | {v.unit} | {v.description} |" for v in SIGNAL_TABLE]
    rows.append(f"| `ghat_k` | {GHAT_DOC[0]} | {GHAT_DOC[1]} |")
    rows.append(f"| `g_k` | {G_TRUE_DOC[0]} | {G_TRUE_DOC[1]} |")
    return "\n".join(rows) + "\n"
