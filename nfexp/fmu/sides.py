"""The two models as sides of a co-simulation: the error a side raises, what every side offers
(:class:`Side`), and the Python models of :mod:`nfexp.models` with the FMUs' exchange semantics
(:class:`PyController`, :class:`PyPlant`).  An FMU as a side is :mod:`nfexp.fmu.fmuside`.

What each side reads and writes, in which order, comes from the loop's declared connections
(:mod:`nfexp.wiring`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from ..prepare.pack import Packed
from ..layout import (CO, CO_N, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, DELAY_COMPENSATIONS, DIVERGENCE, LM, PC,
                      PLANT_INPUTS, PLANT_OUTPUTS, PO, PP)
from ..models.controller import controller_derivative, controller_outputs, force_lowpass, predict_inputs
from ..models.disturbances import disturbance
from ..models.plant import plant_outputs, plant_segment, plant_solve, plant_step, sensor_lowpass
from ..sim.loops import (approach_detect, approach_law, approach_start, control_divergence, force_divergence,
                         limit_array, state_divergence, workspace)
from ..wiring import feeding
from .interface import plant_torque_rows

#: the plant outputs that feed the controller, in the controller's input order (the declared connections)
MEASURED = tuple(o for _, o in feeding("controller", "plant"))
#: the controller outputs that feed the plant (the control), in the plant's input order
CONTROL = tuple(o for _, o in feeding("plant", "controller"))
#: what the master reads from the plant, in this order: first the controller's inputs (the
#: controller reads them there, no copy), then the plant's other outputs
PLANT_READ = MEASURED + tuple(n for n in PLANT_OUTPUTS.names if n not in MEASURED)
#: what any plant must exchange: the measured signals and the control
REQUIRED_PLANT = MEASURED + tuple(i for i, _ in feeding("plant", "controller"))
if [i for i, _ in feeding("controller", "plant")] != list(CONTROLLER_INPUTS.names):
    # the master lets the controller read its inputs in the plant's outputs (no copy)
    raise ValueError("nfexp.wiring: the plant must feed every controller input (in their order)")


def plant_read(read, sensed: bool) -> list[str]:
    """The plant outputs ``read`` (in :data:`PLANT_READ` order), with a force-sensor model
    (constraint.sensor_bandwidth > 0) the sensor's output lam_sensor in the measured force's place:
    what the controller measures (the true lam is still read and logged).  The sensor is part of the
    plant, so the declared connection (:mod:`nfexp.wiring`: controller.lam from plant.lam) names the
    plant's measured force; lam_sensor is that force through the sensor."""
    if not sensed:
        return list(read)
    i = MEASURED.index("lam")
    head = list(MEASURED[:i]) + ["lam_sensor"] + list(MEASURED[i + 1:])
    return head + [n for n in read if n not in head]


def controller_read(n_sub: int) -> list[str]:
    """What the master reads from the controller, in this order: the control (u1, u2), its other
    outputs, each ghat_k."""
    return list(CONTROL) + [v for v in CONTROLLER_OUTPUTS.names if v not in CONTROL] + \
        [f"ghat_{k + 1}" for k in range(n_sub)]


def controller_positions(names: list[str]) -> list[int]:
    """Positions of controller outputs (by name) in the controller's output vector (CO, then ghat_k)."""
    return [CONTROLLER_OUTPUTS.position(x) if x in CONTROLLER_OUTPUTS else CO_N + int(x.split("_")[1]) - 1
            for x in names]


class CosimError(Exception):
    """A side failed (error status, non-finite value, missing variable); ``k`` is the step reached."""

    def __init__(self, message: str, k: int | None = None):
        super().__init__(message)
        self.k = k


# ----------------------------------------------------------------------------- sides


class Side:
    """One model in the loop, as the master drives it.

    ``read`` / ``write``: our names of what it gives and takes, in the order of the numpy views
    ``out`` / ``inp``; get() refreshes ``out``, put() takes ``inp``, step(t, h, t_next) advances over
    [t, t + h]; ``feedthrough``: do its outputs depend directly on its inputs; state(): the
    controller's rule base now (NaN where unknown); close() releases what it holds.  A controller
    side also has alias_inputs(view): take its inputs from ``view`` (the plant side's ``out``, in
    ``write`` order) without a copy.

    get, put and step are declared, not defined here: the Python sides define them as methods, an
    FMU side binds the ctypes calls of its standard per instance (:class:`nfexp.fmu.fmuside.FmuSide`).
    """

    path: Path | None = None
    sha256: str | None = None
    feedthrough: bool = True
    read: list[str]
    write: list[str]
    inp: np.ndarray
    out: np.ndarray
    get: Callable[[], None]
    put: Callable[[], None]
    step: Callable[[float, float, float], None]

    def state(self) -> np.ndarray:
        return np.zeros(0)

    def close(self) -> None:
        pass


class PyController(Side):
    """The Python controller (:mod:`nfexp.models.controller`) with the FMU's exchange semantics.

    ``held`` False: outputs from the current inputs when read (the FMU exported with delay 0);
    True: the outputs computed in the last step, held (exported with delay 1).  The approach phase
    (simulation.initial.gap > 0) as the FMU's: an evaluation starts from the approach state of the
    last tick taken and detects contact at this tick; step() commits it.
    """

    def __init__(self, pk: Packed, held: bool = False, limits=None):
        from ..config.schema import Limits

        ctl = pk.controller
        self.LIM = limit_array(limits if limits is not None else Limits())   # layout LIMITS
        self.held = held
        self.feedthrough = not held
        self.P, self.NF, self.z = ctl.P.copy(), ctl.NF, ctl.z0.copy()
        self.dz = np.zeros_like(self.z)
        _, self.Rw, self.y, _, _, _ = workspace(ctl.n_rules, ctl.n_sub, 4 + self.z.shape[0])
        self.u = np.zeros(len(CONTROLLER_INPUTS))
        self.t = 0.0
        self.stale = True
        self.read, self.write = controller_read(ctl.n_sub), list(CONTROLLER_INPUTS.names)
        self.order = np.array(controller_positions(self.read))
        self.out = np.zeros(len(self.order))
        self.T = pk.dt * pk.ctrl_every     # the period of the force filter (controller.force_filter)
        self.lam_f = None                  # the filter's output at the last tick (None: not started)
        self.lam_now = 0.0
        # controller.delay_compensation predictor (held only): the law at t + T on inputs predicted under
        # the held u; u_prev the control held over the last period (None before the first step)
        self.predictor = held and self.P[PC.delay_compensation] == DELAY_COMPENSATIONS["predictor"]
        self.u_prev = None
        self.xh = np.zeros(5)
        self.ap = self.P[_AP_SLOTS].copy()  # the approach state at the last tick taken
        self.detect = True                 # the first outputs (initialize) detect nothing, as nfexp run's

    def alias_inputs(self, view: np.ndarray) -> None:
        self.inp = view

    def put(self) -> None:
        self.u[:] = self.inp
        self.stale = True

    def _evaluate(self) -> None:
        if self.stale:
            u = self.u
            self.lam_now = u[4]
            if self.P[PC.force_filter] > 0.0 and self.lam_f is not None:
                self.lam_now = force_lowpass(self.P, self.T, self.lam_f, u[4])
            self.P[_AP_SLOTS] = self.ap    # the tick as nfexp run's (nfexp.sim.loops.tick_laws)
            self._outputs(u)
            if self.detect and approach_detect(self.t, self.T, u, self.P, self.y):
                self._outputs(u)
            self.stale = False
            code = control_divergence(self.y, self.LIM)
            if code == DIVERGENCE["control"]:
                umax = max(abs(self.y[CO.u1]), abs(self.y[CO.u2]))
                raise CosimError(f"the Python controller diverged at t = {self.t:g} s: |u| = {umax:g} N m "
                                 f"exceeds simulation.limits.control")
            if code != _OK:
                raise CosimError(f"the Python controller's rule base diverged at t = {self.t:g} s: ||W|| = "
                                 f"{self.y[CO.W_norm]:g} N m exceeds simulation.limits.weights")

    def _outputs(self, u) -> None:
        """The outputs at (t, inputs u, z): the hybrid law (with the predictor: at t + T on the inputs predicted
        under the held u; the schema refuses it with an approach), the approach phase on top."""
        if self.predictor and self.u_prev is not None:
            xh = self.xh
            predict_inputs(self.P, self.T, u[0], u[1], u[2], u[3], self.lam_now, self.y[CO.u1], self.y[CO.u2],
                           self.u_prev[0], self.u_prev[1], xh)
            controller_outputs(self.t + self.T, xh[0], xh[1], xh[2], xh[3], xh[4], self.z, self.P, self.NF,
                               self.Rw, self.y)
        else:
            controller_outputs(self.t, u[0], u[1], u[2], u[3], self.lam_now, self.z, self.P, self.NF, self.Rw,
                               self.y)
        approach_law(self.t, u[0], u[1], u[2], u[3], self.P, self.y)

    def initialize(self) -> None:
        approach_start(self.u[:4], self.P)   # from the inputs at t = 0 (the plant's q there)
        self.ap[:] = self.P[_AP_SLOTS]
        self.detect = False
        self._evaluate()
        self.detect = True
        self.stale = True
        self.out[:] = self.y[self.order]

    def get(self) -> None:
        if not self.held:
            self._evaluate()
            self.out[:] = self.y[self.order]

    def step(self, t: float, h: float, t_next: float) -> None:
        if t != self.t:
            self.t = t
            self.stale = True
        held = (self.y[CO.u1], self.y[CO.u2])       # the outputs held over this period (delay 1)
        if self.predictor:
            self.u_prev = held if self.u_prev is None else self.u_prev
            self.stale = True
        self._evaluate()
        self.u_prev = held
        if self.held:
            self.out[:] = self.y[self.order]
        self.lam_f = self.lam_now          # the tick is taken: the force filter moves on
        self.ap[:] = self.P[_AP_SLOTS]     # ... and the approach phase
        controller_derivative(self.z, self.P, self.NF, self.Rw, self.y, self.dz)
        self.z += h * self.dz
        if not np.all(np.isfinite(self.z)):
            raise CosimError(f"the Python controller's rule base diverged in the step to t = {t_next:g} s")
        self.t = t_next
        self.stale = True

    def state(self) -> np.ndarray:
        return self.z


class PyPlant(Side):
    """The Python plant (:mod:`nfexp.models.plant`), the twin of the plant FMU: RK4 steps of dt from
    the communication point under the held inputs, the torque events evaluated at each stage time
    and added to the tau_d inputs."""

    def __init__(self, pk: Packed, limits):
        pl = pk.plant
        self.LIM = limit_array(limits)      # layout LIMITS
        self.P, self.SEG, self.xp = pl.P, pl.SEG, pl.xp0.copy()
        di = pk.disturbances
        self.DIST = np.ascontiguousarray(di.DIST[plant_torque_rows(di.DIST)]).reshape(-1, di.DIST.shape[1])
        self.dt = pk.dt
        self.a = np.zeros(7)
        self.td = np.zeros((3, 2))
        self.work = np.zeros((5, 4))
        self.yp = np.zeros(len(PLANT_OUTPUTS))
        self.read, self.write = plant_read(PLANT_READ, pl.P[PP.sensor_bandwidth] > 0.0), list(PLANT_INPUTS.names)
        self.order = np.array([PLANT_OUTPUTS.position(n) for n in self.read])
        self.inp = np.zeros(len(PLANT_INPUTS))
        self.u = np.zeros(len(PLANT_INPUTS))
        self.out = np.zeros(len(PLANT_READ))
        self.m = pk.ctrl_every
        self.t = 0.0
        self.lam_s = None          # the force sensor's low-pass output (settled on lam at the first read)

    def put(self) -> None:
        self.u[:] = self.inp

    def _lam(self, t: float):
        """(ddq1, ddq2, lam, h) at t under the held inputs, the torque events added to tau_d."""
        u, xp = self.u, self.xp
        plant_segment(t, self.SEG, self.a)
        td1, td2, _ = disturbance(t, self.DIST, _NO_NOISE, 1.0, 0.0)
        return plant_solve(self.a, self.P, xp[0], xp[1], xp[2], xp[3], u[0], u[1], td1 + u[2], td2 + u[3], 0.0, 0.0)

    def get(self) -> None:
        xp = self.xp
        ddq1, ddq2, lam, h = self._lam(self.t)
        plant_outputs(xp, self.P, ddq1, ddq2, lam, h, self.yp)
        if self.lam_s is None:
            self.lam_s = lam
        if self.P[PP.sensor_bandwidth] > 0.0:
            self.yp[PO.lam_sensor] = self.lam_s
        if force_divergence(lam, self.LIM) != _OK:
            raise CosimError(f"the Python plant diverged at t = {self.t:g} s: |lam| = {abs(lam):g} N/m exceeds "
                             f"simulation.limits.force")
        self.out[:] = self.yp[self.order]

    def step(self, t: float, h: float, t_next: float) -> None:
        u, td = self.u, self.td
        dt = self.dt
        for i in range(self.m):
            ti = t + i * dt
            if self.P[PP.sensor_bandwidth] > 0.0:   # the sensor sees lam at the step's start (as the FMU)
                self.lam_s = sensor_lowpass(self.P, dt, self.lam_s, self._lam(ti)[2])
            plant_step(ti, dt, self.xp, u[0], u[1], td, self.P, self.SEG, self.a, self.work, self.DIST, _NO_NOISE,
                       1.0, 0.0, u[2], u[3])
        if state_divergence(self.xp, self.LIM) != _OK:
            raise CosimError(f"the Python plant diverged in the step to t = {t_next:g} s "
                             f"(non-finite state or |dq| > simulation.limits.speed = {self.LIM[LM.speed]:g} rad/s)")
        self.t = t_next


_NO_NOISE = np.zeros((0, 1))
_OK = DIVERGENCE["none"]
#: the approach state's slots of the controller's parameter block (its local variables)
_AP_SLOTS = np.array([PC.ap_phase, PC.ap_timer, PC.ap_ell, PC.ap_t_contact, PC.ap_r0])
