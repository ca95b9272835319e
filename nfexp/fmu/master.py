"""``nfexp cosim``: a fixed-step co-simulation master on fmpy for the controller and the plant.

Each side is an FMU (ours, built from the experiment, or any FMU whose variables the ``cosim:``
section maps to our names) or the Python model of :mod:`nfexp.models` (not a copy).  Both sides
obey the same exchange semantics (docs/fmu.md "The exchange scheme"): outputs are evaluated from the current
inputs, state and time when read; ``doStep(t, h)`` advances over [t, t + h] with the inputs held.

At every communication point t_k = k h (computed from k, never summed), with ``delay``:

* 0 - Gauss-Seidel, honouring the controller's feedthrough: read the plant (q, dq, lam under the
  held u), set the controller's inputs, read its u_k, set the plant's u, step both;
* 1 - with a controller that holds its outputs over a step (our FMU exported with delay 1, or the
  Python controller): Jacobi (what libcosim and Ecos do): read both sides' outputs, set both
  sides' inputs, step both; with a feedthrough controller (exported with delay 0): Gauss-Seidel,
  and the master applies each u one step after reading it.  Either way u_k is computed from the
  measurement of t_(k-1).

These equal ``nfexp run`` in sampled mode with the same ``simulation.delay`` (to round-off).  The
disturbance torques of the experiment feed the plant's tau_d inputs (held over a step) and the
force-sensor noise is added to the measured lam.  The buffers are preallocated ctypes arrays and
the FMI calls go straight to the binary's functions; the signal table is assembled after the loop
by one compiled kernel, with the same columns as ``nfexp run``.
"""
from __future__ import annotations

import ctypes
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..build.pack import Packed, pack
from ..jit import jit
from ..layout import (CO, CO_N, CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, NF as NFC, PC, PLANT_INPUTS, PLANT_OUTPUTS, PO, PP,
                      SG_N, rulebase_names, signal_names)
from ..models.controller import controller_derivative, controller_outputs, force_lowpass, tracking_signals
from ..models.disturbances import disturbance
from ..models.plant import plant_outputs, plant_segment, plant_solve, plant_step, sensor_lowpass
from ..sim.loops import log_row, workspace
from ..sim.engine import Chunk
from ..sim.result import SimResult
from .interface import (ModelSpec, controller_spec, held_disturbances, initial_exchange, noise_table, plant_spec,
                        plant_torque_names, plant_torque_rows)

#: what the master reads from the plant, in this order (the first five are the controller's inputs)
PLANT_READ = ("q1", "q2", "dq1", "dq2", "lam") + tuple(n for n in PLANT_OUTPUTS.names
                                                      if n not in ("q1", "q2", "dq1", "dq2", "lam"))
REQUIRED_PLANT = ("q1", "q2", "dq1", "dq2", "lam", "u1", "u2")


def plant_read(read, sensed: bool) -> list[str]:
    """The plant outputs ``read`` (in :data:`PLANT_READ` order), with a force-sensor model
    (constraint.sensor_bandwidth > 0) the sensor's output lam_sensor moved to fifth place: what the
    controller measures (the true lam is still read and logged)."""
    if not sensed:
        return list(read)
    return list(PLANT_READ[:4]) + ["lam_sensor"] + [n for n in read if n not in PLANT_READ[:4] and n != "lam_sensor"]


def controller_read(n_sub: int) -> list[str]:
    """What the master reads from the controller, in this order: u1, u2, its other outputs, each ghat_k."""
    return ["u1", "u2"] + [v for v in CONTROLLER_OUTPUTS.names if v not in ("u1", "u2")] + \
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


class _Side:
    """One model in the loop: numpy views ``inp`` / ``out`` and get(), put(), step(t, h, t_next)."""

    kind = "python"
    path: Path | None = None
    sha256: str | None = None

    def close(self) -> None:
        pass


class PyController(_Side):
    """The Python controller (:mod:`nfexp.models.controller`) with the FMU's exchange semantics.

    ``held`` False: outputs from the current inputs when read (the FMU exported with delay 0);
    True: the outputs computed in the last step, held (exported with delay 1).
    """

    def __init__(self, pk: Packed, held: bool = False, limits=None):
        from ..config.schema import Limits

        ctl = pk.controller
        self.limits = limits if limits is not None else Limits()
        self.held = held
        self.feedthrough = not held
        self.P, self.NF, self.z = ctl.P.copy(), ctl.NF, ctl.z0.copy()
        self.dz = np.zeros_like(self.z)
        _, self.Rw, self.y, _, _, _ = workspace(ctl.n_rules, ctl.n_sub, 4 + self.z.shape[0])
        self.u = np.zeros(len(CONTROLLER_INPUTS))
        self.t = 0.0
        self.stale = True
        self.order = np.array(controller_positions(controller_read(ctl.n_sub)))
        self.out = np.zeros(len(self.order))
        self.T = pk.dt * pk.ctrl_every     # the period of the force filter (controller.force_filter)
        self.lam_f = None                  # the filter's output at the last tick (None: not started)
        self.lam_now = 0.0

    def bind(self, inp: np.ndarray) -> None:
        self.inp = inp

    def put(self) -> None:
        self.u[:] = self.inp
        self.stale = True

    def _evaluate(self) -> None:
        if self.stale:
            u = self.u
            self.lam_now = u[4]
            if self.P[PC.force_filter] > 0.0 and self.lam_f is not None:
                self.lam_now = force_lowpass(self.P, self.T, self.lam_f, u[4])
            controller_outputs(self.t, u[0], u[1], u[2], u[3], self.lam_now, self.z, self.P, self.NF, self.Rw, self.y)
            self.stale = False
            umax = max(abs(self.y[CO.u1]), abs(self.y[CO.u2]))
            if not umax <= self.limits.control:
                raise CosimError(f"the Python controller diverged at t = {self.t:g} s: |u| = {umax:g} N m "
                                 f"exceeds simulation.limits.control")
            if not self.y[CO.W_norm] <= self.limits.weights:
                raise CosimError(f"the Python controller's rule base diverged at t = {self.t:g} s: ||W|| = "
                                 f"{self.y[CO.W_norm]:g} N m exceeds simulation.limits.weights")

    def initialize(self) -> None:
        self._evaluate()
        self.out[:] = self.y[self.order]

    def get(self) -> None:
        if not self.held:
            self._evaluate()
            self.out[:] = self.y[self.order]

    def step(self, t: float, h: float, t_next: float) -> None:
        if t != self.t:
            self.t = t
            self.stale = True
        self._evaluate()
        if self.held:
            self.out[:] = self.y[self.order]
        self.lam_f = self.lam_now          # the tick is taken: the force filter moves on
        controller_derivative(self.z, self.P, self.NF, self.Rw, self.y, self.dz)
        self.z += h * self.dz
        if not np.all(np.isfinite(self.z)):
            raise CosimError(f"the Python controller's rule base diverged in the step to t = {t_next:g} s")
        self.t = t_next
        self.stale = True

    def state(self) -> np.ndarray:
        return self.z


class PyPlant(_Side):
    """The Python plant (:mod:`nfexp.models.plant`), the twin of the plant FMU: RK4 steps of dt from
    the communication point under the held inputs, the torque events evaluated at each stage time
    and added to the tau_d inputs."""

    evaluates_torques = True

    def __init__(self, pk: Packed, limits):
        pl = pk.plant
        self.layout_read = plant_read(PLANT_READ, pl.P[PP.sensor_bandwidth] > 0.0)
        self.limits = limits
        self.P, self.SEG, self.xp = pl.P, pl.SEG, pl.xp0.copy()
        di = pk.disturbances
        self.DIST = np.ascontiguousarray(di.DIST[plant_torque_rows(di.DIST)]).reshape(-1, di.DIST.shape[1])
        self.dt = pk.dt
        self.a = np.zeros(7)
        self.td = np.zeros((3, 2))
        self.work = np.zeros((5, 4))
        self.yp = np.zeros(len(PLANT_OUTPUTS))
        self.order = np.array([PLANT_OUTPUTS.position(n) for n in self.layout_read])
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
        if not abs(lam) <= self.limits.force:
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
            for k in range(3):
                td1, td2, _ = disturbance(ti + 0.5 * k * dt, self.DIST, _NO_NOISE, 1.0, 0.0)
                td[k, 0] = td1 + u[2]
                td[k, 1] = td2 + u[3]
            plant_step(ti, dt, self.xp, u[0], u[1], td, self.P, self.SEG, self.a, self.work, self.DIST, _NO_NOISE,
                       1.0, 0.0, u[2], u[3])
        if not np.all(np.isfinite(self.xp)) or max(abs(self.xp[2]), abs(self.xp[3])) > self.limits.speed:
            raise CosimError(f"the Python plant diverged in the step to t = {t_next:g} s "
                             f"(non-finite state or |dq| > simulation.limits.speed = {self.limits.speed:g} rad/s)")
        self.t = t_next


_NO_NOISE = np.zeros((0, 1))


class FmuSide(_Side):
    """An FMU (FMI 2 or 3 co-simulation) driven through fmpy, with direct calls on ctypes buffers.

    ``names`` maps our signal names to the FMU's variable names; ``read`` / ``write`` are the
    (our) names read every step and written every step.
    """

    kind = "fmu"
    evaluates_torques = False   # set by make_setup: the FMU has the torque_<j>.* parameters

    def __init__(self, path, instance: str, names: dict[str, str], read: list[str], write: list[str]):
        from fmpy import extract, read_model_description

        from .compile import sha256

        self.path = Path(path)
        self.sha256 = sha256(self.path)
        self.instance = instance
        self.messages: list[str] = []
        try:
            self.md = read_model_description(str(self.path), validate=False)
        except Exception as ex:  # noqa: BLE001 - any unreadable FMU is the user's input
            raise CosimError(f"{self.path}: not a readable FMU ({ex})") from None
        if self.md.coSimulation is None:
            raise CosimError(f"{self.path}: the FMU has no co-simulation interface")
        self.fmi = int(self.md.fmiVersion.split(".")[0])
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.names = names
        missing = [f"{ours} -> {names.get(ours, ours)}" for ours in read + write if names.get(ours, ours) not in self.vars]
        if missing:
            raise CosimError(f"{self.path}: no variable for {', '.join(missing)} (map it in the cosim: section)")
        self.feedthrough = self._feedthrough(names.get("u1", "u1"))
        self.unzip = extract(str(self.path))
        try:
            cls = None
            if self.fmi == 2:
                from fmpy.fmi2 import FMU2Slave as cls
            elif self.fmi == 3:
                from fmpy.fmi3 import FMU3Slave as cls
            else:
                raise CosimError(f"{self.path}: FMI {self.md.fmiVersion} is not supported (2.0 or 3.0)")
            self.slave = cls(guid=self.md.guid, unzipDirectory=self.unzip,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance)
            self._instantiate()
        except BaseException:          # the unzipped FMU never outlives a failure
            shutil.rmtree(self.unzip, ignore_errors=True)
            raise
        self.read, self.write = list(read), list(write)
        self.out_vr, self.out_buf, self.out = self._buffer(read)
        self.in_vr, self.in_buf, self.inp = self._buffer(write)
        self._bind()

    # -- set-up
    def _feedthrough(self, name: str) -> bool:
        """Does this output depend directly on an input (ModelStructure; undeclared: yes)?"""
        for u in getattr(self.md, "outputs", []) or []:
            if u.variable.name == name:
                return u.dependencies is None or len(u.dependencies) > 0
        return True

    def _log(self, text: str) -> None:
        self.messages.append(text)

    def _instantiate(self) -> None:
        s = self.slave
        if self.fmi == 2:
            from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, \
                fmi2CallbackFreeMemoryTYPE
            from fmpy import calloc, free

            def logger(env, name, status, category, message):
                self._log(message.decode("utf-8", "replace") if message else "")

            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(logger)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            # (fmpy's addLoggerProxy would format variadic messages, but it keeps one global
            # logger: with two FMUs the messages of one would reach the other; nfexp's FMUs pass
            # their text preformatted, another FMU's arguments may stay unexpanded)
            self._callbacks = cb
            self._guard(lambda: s.instantiate(callbacks=cb), "instantiate")
        else:
            def log3(env, status, category, message):
                self._log(message.decode("utf-8", "replace") if message else "")

            self._guard(lambda: s.instantiate(logMessage=log3), "instantiate")

    def _guard(self, fn, what: str):
        try:
            return fn()
        except Exception as ex:  # noqa: BLE001 - fmpy raises on any status worse than Warning
            raise CosimError(f"{self.instance} ({self.path.name}): {what} failed{self._why(ex)}") from None

    def _why(self, ex=None) -> str:
        msgs = "; ".join(m for m in self.messages[-3:] if m)
        return f": {msgs}" if msgs else (f" ({ex})" if ex else "")

    def _buffer(self, ours: list[str]):
        n = len(ours)
        vr = (ctypes.c_uint32 * max(n, 1))(*[self.vars[self.names.get(o, o)].valueReference for o in ours])
        buf = (ctypes.c_double * max(n, 1))()
        return vr, buf, np.ctypeslib.as_array(buf)[:n]

    def _bind(self) -> None:
        """get/put/step as closures over the binary's functions, called without ctypes argument
        conversion (own function objects with no argtypes; every argument a prebuilt ctypes object):
        measured 0.5 us a call against 1.0 us through fmpy's typed bindings."""
        lib = ctypes.CDLL(self.slave.dll._name)   # the same loaded library (dlopen counts references)
        comp = ctypes.c_void_p(self.slave.component)
        nin, nout = ctypes.c_size_t(len(self.write)), ctypes.c_size_t(len(self.read))
        ov, ob, iv, ib = self.out_vr, self.out_buf, self.in_vr, self.in_buf
        tc, hc = ctypes.c_double(), ctypes.c_double()
        if self.fmi == 2:
            getr, setr, dostep = lib.fmi2GetReal, lib.fmi2SetReal, lib.fmi2DoStep
            true = ctypes.c_int(1)

            def get():
                if getr(comp, ov, nout, ob) > 1:
                    raise CosimError(f"{self.instance}: fmi2GetReal failed{self._why()}")

            def put():
                if setr(comp, iv, nin, ib) > 1:
                    raise CosimError(f"{self.instance}: fmi2SetReal failed{self._why()}")

            def step(t, h, t_next):
                tc.value = t
                hc.value = h
                if dostep(comp, tc, hc, true) > 1:
                    raise CosimError(f"{self.instance}: fmi2DoStep failed at t = {t:g} s{self._why()}")
        else:
            getr, setr, dostep = lib.fmi3GetFloat64, lib.fmi3SetFloat64, lib.fmi3DoStep
            flags = [ctypes.c_bool() for _ in range(3)]
            last = ctypes.c_double()
            refs = [ctypes.byref(f) for f in flags] + [ctypes.byref(last)]
            true = ctypes.c_bool(True)

            def get():
                if getr(comp, ov, nout, ob, nout) > 1:
                    raise CosimError(f"{self.instance}: fmi3GetFloat64 failed{self._why()}")

            def put():
                if setr(comp, iv, nin, ib, nin) > 1:
                    raise CosimError(f"{self.instance}: fmi3SetFloat64 failed{self._why()}")

            def step(t, h, t_next):
                tc.value = t
                hc.value = h
                if dostep(comp, tc, hc, true, *refs) > 1:
                    raise CosimError(f"{self.instance}: fmi3DoStep failed at t = {t:g} s{self._why()}")
        self._lib = lib
        self.get, self.put, self.step = get, put, step

    def initialize(self, start: dict[str, float], t_end: float) -> None:
        """Initialisation mode: set parameters and inputs (FMU names -> values), then leave it."""
        s = self.slave
        if self.fmi == 2:
            self._guard(lambda: s.setupExperiment(startTime=0.0), "setupExperiment")
            self._guard(s.enterInitializationMode, "enterInitializationMode")
        else:
            self._guard(lambda: s.enterInitializationMode(startTime=0.0), "enterInitializationMode")
        reals, ints = {}, {}
        for name, val in start.items():
            v = self.vars.get(name)
            if v is None:
                raise CosimError(f"{self.path}: no variable {name!r} to set")
            (ints if v.type in ("Integer", "Int32", "Int64", "UInt32", "UInt64", "Int16", "UInt16", "Int8", "UInt8")
             else reals)[v.valueReference] = val
        if reals:
            vrs = list(reals)
            self._guard(lambda: (s.setReal if self.fmi == 2 else s.setFloat64)(vrs, [float(reals[r]) for r in vrs]),
                        "setting parameters and inputs")
        if ints:
            vrs = list(ints)
            self._guard(lambda: (s.setInteger if self.fmi == 2 else s.setInt32)(vrs, [int(ints[r]) for r in vrs]),
                        "setting integer parameters")
        self._guard(s.exitInitializationMode, "exitInitializationMode")

    def read_reals(self, names: list[str]) -> np.ndarray:
        vr = (ctypes.c_uint32 * len(names))(*[self.vars[n].valueReference for n in names])
        buf = (ctypes.c_double * len(names))()
        fns = self.slave._functions
        st = (fns["fmi2GetReal"](self.slave.component, vr, len(names), buf) if self.fmi == 2 else
              fns["fmi3GetFloat64"](self.slave.component, vr, len(names), buf, len(names)))
        if st > 1:
            raise CosimError(f"{self.instance}: reading {len(names)} variables failed{self._why()}")
        return np.ctypeslib.as_array(buf).copy()

    def close(self) -> None:
        try:
            self.slave.terminate()
        except Exception:  # noqa: BLE001 - an FMU in error state may refuse; free it anyway
            pass
        try:
            self.slave.freeInstance()
        except Exception:  # noqa: BLE001
            pass
        shutil.rmtree(self.unzip, ignore_errors=True)


class Conventions:
    """A plant FMU's conventions (``cosim.plant``: angles, torques, signals) between its values and ours.

    Read (their outputs -> ours): per signal ours = (theirs - offset) / scale / factor (factor:
    180/pi for deg, deg/s, deg/s2; 2 R for lam given as the force F = 2 R lam in N), then with
    relative angles q2 = q1 + q_rel2, dq2 = dq1 + dq_rel2, ddq2 = ddq1 + ddq_rel2.  Write (our
    inputs -> theirs): with motor torques tau1 = u1 + u2, tau2 = u2 (u1 = tau1 - tau2), tau_d
    likewise, then theirs = scale x ours x factor + offset.
    """

    def __init__(self, m, read: list[str], write: list[str], R: float):
        import math

        def one(x):
            c = m.signals.get(x)
            if c is None:
                return 1.0, 0.0, 1.0
            f = 1.0 if c.unit is None else (2.0 * R if c.unit == "N" else 180.0 / math.pi)
            return c.scale, c.offset, f

        self.r = np.array([one(x) for x in read]).reshape(-1, 3)
        self.w = np.array([one(x) for x in write]).reshape(-1, 3)
        self.rel = [(read.index(a), read.index(b)) for a, b in (("q1", "q2"), ("dq1", "dq2"), ("ddq1", "ddq2"))
                    if m.angles == "relative" and b in read]
        self.motor = [(write.index(a), write.index(b)) for a, b in (("u1", "u2"), ("tau_d1", "tau_d2"))
                      if m.torques == "motor" and a in write]
        self.m, self.R = m, R

    def to_ours(self, theirs: np.ndarray, ours: np.ndarray) -> None:
        r = self.r
        ours[:] = (theirs - r[:, 1]) / r[:, 0] / r[:, 2]
        for i1, i2 in self.rel:
            ours[i2] += ours[i1]

    def to_theirs(self, ours: np.ndarray, theirs: np.ndarray) -> None:
        v = np.array(ours, dtype=float)
        for i1, i2 in self.motor:
            v[i1] = ours[i1] + ours[i2]
        w = self.w
        theirs[:] = w[:, 0] * (v * w[:, 2]) + w[:, 1]

    def start(self, xp0: np.ndarray) -> dict[str, float]:
        """Our initial state q1_0 .. dq2_0 in their convention (relative angles, units, offsets)."""
        import math

        q = dict(zip(("q1", "q2", "dq1", "dq2"), (float(x) for x in xp0)))
        if self.m.angles == "relative":
            q["q2"], q["dq2"] = q["q2"] - q["q1"], q["dq2"] - q["dq1"]
        out = {}
        for x, v in q.items():
            c = self.m.signals.get(x)
            if c is None:
                out[x] = v
            else:
                f = 1.0 if c.unit is None else 180.0 / math.pi
                out[x] = c.scale * (v * f) + c.offset
        return out

    @staticmethod
    def needed(m) -> bool:
        return m.angles != "absolute" or m.torques != "generalised" or bool(m.signals)


class ConvertedPlant(_Side):
    """A plant FMU seen in our conventions (:class:`Conventions`): ``out`` and ``inp`` are ours."""

    kind = "fmu"

    def __init__(self, inner: FmuSide, conv: Conventions):
        self.inner, self.conv = inner, conv
        self.out = np.zeros(inner.out.shape[0])
        self.inp = np.zeros(inner.inp.shape[0])
        self.path, self.sha256, self.feedthrough = inner.path, inner.sha256, inner.feedthrough

    def __getattr__(self, name):          # vars, fmi, read, write, evaluates_torques, layout_read ...
        return getattr(self.__dict__["inner"], name)

    def get(self) -> None:
        self.inner.get()
        self.conv.to_ours(self.inner.out, self.out)

    def put(self) -> None:
        self.conv.to_theirs(self.inp, self.inner.inp)
        self.inner.put()

    def step(self, t: float, h: float, t_next: float) -> None:
        self.inner.step(t, h, t_next)

    def close(self) -> None:
        self.inner.close()


# ----------------------------------------------------------------------------- the loop


@dataclass
class CosimSetup:
    """What a co-simulation runs: the two sides, the exchange scheme, the step."""

    controller: _Side
    plant: _Side
    delay: int
    jacobi: bool     # read every output, then set every input (else Gauss-Seidel: plant, controller, plant)
    hold: bool       # apply the controller's outputs one step after reading them (the master's own delay)
    h: float
    n: int
    rb_every: int
    NOISE: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)))   # noise_table(pk, n_steps)


@jit
def disturbance_table(n, h, DIST, NOISE, noise_dt, out):
    """tau_d1, tau_d2 and the force-sensor noise at t_k = k h, k = 0..n (rows of out)."""
    for k in range(n + 1):
        td1, td2, nz = disturbance(k * h, DIST, NOISE, noise_dt, 0.0)
        out[k, 0] = td1
        out[k, 1] = td2
        out[k, 2] = nz


@jit
def assemble(rows, k0, h, Yc, Yp, AUX, Pc, NF, Pp, SEG, a, ylog, log):
    """The signal table from what the master recorded: one row per communication point.

    Yc: the controller's outputs as applied (layout CO, then ghat_k); Yp: the plant's outputs
    (layout PO); AUX: lam_meas behind u, tau_d1, tau_d2.  The tracking signals are the current
    ones (the error really made), as in :func:`nfexp.sim.loops.run_sampled`.
    """
    for k in range(rows):
        t = (k0 + k) * h
        for i in range(ylog.shape[0]):
            ylog[i] = Yc[k, i]
        tracking_signals(t, Yp[k, PO.q1], Yp[k, PO.dq1], Pc, ylog)
        plant_segment(t, SEG, a)
        log_row(log[k], t, Yp[k], ylog, AUX[k, 0], AUX[k, 1], AUX[k, 2], NF, Pp, a)


class Master:
    """The fixed-step master loop, resumable: :meth:`run` does the communication points k0 <= k < k1.

    Each point records the controller's outputs as applied (Yc), the plant's outputs under them
    (Yp), the force measurement behind u and the disturbance torques (AUX) and, every
    ``rb_every`` points, the rule base; the buffers persist between calls.
    """

    def __init__(self, setup: CosimSetup, pk: Packed):
        self.s, self.pk = setup, pk
        n, h = setup.n, setup.h
        di = pk.disturbances
        self.TDN = np.zeros((n + 1, 3))           # every disturbance at t_k (logged)
        disturbance_table(n, h, di.DIST, setup.NOISE, di.noise_dt, self.TDN)
        if getattr(setup.plant, "evaluates_torques", False):
            # the plant evaluates its torque events itself at its stage times: its tau_d inputs
            # take the rest (torque noise), held over the step
            self.TIN = np.zeros((n + 1, 3))
            disturbance_table(n, h, held_disturbances(di.DIST), setup.NOISE, di.noise_dt, self.TIN)
        else:
            self.TIN = self.TDN
        self.has_td = bool(np.any(self.TIN[:, :2]))
        self.has_noise = bool(np.any(self.TDN[:, 2]))
        self.held = np.array(setup.controller.out, dtype=float)
        self.lm_prev = float(setup.controller.inp[4]) if hasattr(setup.controller, "inp") else 0.0
        self.k = 0                       # the next communication point
        self.wall = 0.0

    def run(self, k1: int):
        """Points self.k <= k < min(k1, n + 1).  Returns (Yc, Yp, AUX, RB rows, error or None)."""
        s = self.s
        c, p = s.controller, s.plant
        n, h, jacobi, hold, rb_every = s.n, s.h, s.jacobi, s.hold, s.rb_every
        k0 = self.k
        k_end = min(k1, n + 1)
        m = max(k_end - k0, 0)
        Yc = np.full((m, c.out.shape[0]), np.nan)
        Yp = np.full((m, p.out.shape[0]), np.nan)
        AUX = np.full((m, 3), np.nan)
        RB = []
        TDN, TIN, has_td, has_noise, held = self.TDN, self.TIN, self.has_td, self.has_noise, self.held
        cout, pin, pout = c.out, p.inp, p.out
        c_get, c_put, c_step = c.get, c.put, c.step
        p_get, p_put, p_step = p.get, p.put, p.step
        lm_prev = self.lm_prev
        rows = 0
        err = None
        t0 = time.perf_counter()
        try:
            for k in range(k0, k_end):
                i = k - k0
                t = k * h
                if has_td:
                    pin[2] = TIN[k, 0]
                    pin[3] = TIN[k, 1]
                    p_put()
                if jacobi:
                    c_get()                  # the controller's outputs before its inputs change
                p_get()                      # q, dq, lam under the held u
                if has_noise:
                    pout[4] += TDN[k, 2]
                lm = float(pout[4])
                c_put()                      # the controller's inputs alias pout[:5]
                if not jacobi:
                    c_get()                  # Gauss-Seidel: the outputs at the new inputs
                if hold:                     # delay 1 with a feedthrough controller: apply the last read u
                    if k == 0:
                        held[:] = cout
                    pin[0] = held[0]
                    pin[1] = held[1]
                    Yc[i] = held
                    held[:] = cout
                else:
                    pin[0] = cout[0]
                    pin[1] = cout[1]
                    Yc[i] = cout
                p_put()
                p_get()                      # the plant under the applied u (logged)
                Yp[i] = pout
                AUX[i, 0] = lm_prev if s.delay else lm
                AUX[i, 1] = TDN[k, 0]
                AUX[i, 2] = TDN[k, 1]
                lm_prev = lm
                if k % rb_every == 0:
                    RB.append(np.concatenate([[t], c.state()]))
                rows = i + 1                 # point k is complete
                self.k = k + 1
                if k == n:
                    break
                c_step(t, h, (k + 1) * h)
                p_step(t, h, (k + 1) * h)
        except CosimError as ex:
            err = str(ex)
        self.wall += time.perf_counter() - t0
        self.lm_prev = lm_prev
        return Yc[:rows], Yp[:rows], AUX[:rows], RB, err


def _start_values(spec: ModelSpec, m, ours: bool, names: dict) -> dict:
    """The FMU's parameter start values: ours by name (our FMU), or through the cosim: maps."""
    init = {}
    if ours or not (m.parameters or m.values or names):
        init = {v.name: v.start for v in spec.vars if v.causality == "parameter"}
    if ours:          # the maps are for a foreign FMU: ours takes our names
        return init
    for our, theirs in m.parameters.items():
        try:
            init[theirs] = spec.by_name(our).start
        except KeyError:
            raise CosimError(f"cosim.{spec.model}.parameters: {our!r} is not a parameter of our {spec.model} (one of "
                             f"{', '.join(v.name for v in spec.vars if v.causality == 'parameter')})") from None
    init.update(m.values)
    return init


#: bounds of an FMU archive read by the master (a zip bomb or a flood of entries is refused)
MAX_ENTRIES = 10_000
MAX_UNZIPPED = 512 * 2 ** 20
MAX_RATIO = 200


def cold_kernels(res, controller=None, plant=None) -> list:
    """The kernels a co-simulation of ``res`` needs that are not compiled yet (the packing's, the
    master's, and the Python side's model functions): ``nfexp cosim`` says so before the wait.
    (``nfexp run``'s loop kernels are never called here: asking about them would announce a
    compile that never comes, at every co-simulation.)"""
    from ..jit import uncached
    from ..models.controller import controller_calculated_parameters
    from ..models.plant import plant_calculated_parameters
    from ..models.reference import path_ref

    ks = [path_ref, controller_calculated_parameters, plant_calculated_parameters, disturbance_table, assemble]
    if (controller if controller is not None else (res.cosim.controller.fmu or "fmu")) == "python":
        ks += [controller_outputs, controller_derivative]
    if (plant if plant is not None else (res.cosim.plant.fmu or "fmu")) == "python":
        ks += [plant_segment, plant_solve, plant_outputs]
    return uncached(*ks)


def check_archive(p: Path, src: str) -> None:
    """Check an FMU archive before anything runs: a zip whose entries stay inside the extraction
    folder (no absolute path, no ``..``, no link), at most :data:`MAX_ENTRIES` entries and
    :data:`MAX_UNZIPPED` bytes unzipped, no entry compressed more than :data:`MAX_RATIO`:1, room
    in the temporary folder, a modelDescription.xml.  :class:`CosimError` names the problem."""
    import os
    import stat
    import zipfile

    try:
        zf = zipfile.ZipFile(p)
    except (zipfile.BadZipFile, OSError) as ex:
        raise CosimError(f"{src}: not an FMU archive (a zip file: {ex})") from None
    with zf:
        infos = zf.infolist()
        if len(infos) > MAX_ENTRIES:
            raise CosimError(f"{src}: {len(infos)} entries (at most {MAX_ENTRIES})")
        total = 0
        for i in infos:
            name = i.filename
            parts = name.replace("\\", "/").split("/")
            if name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":") or ".." in parts:
                raise CosimError(f"{src}: the entry {name!r} leaves the extraction folder")
            if stat.S_ISLNK(i.external_attr >> 16):
                raise CosimError(f"{src}: the entry {name!r} is a symbolic link (not followed)")
            if i.file_size > 2 ** 20 and i.file_size > MAX_RATIO * max(1, i.compress_size):
                raise CosimError(f"{src}: the entry {name!r} is compressed {i.file_size // max(1, i.compress_size)}:1 "
                                 f"(at most {MAX_RATIO}:1)")
            total += i.file_size
        if total > MAX_UNZIPPED:
            raise CosimError(f"{src}: {total / 2 ** 20:.0f} MiB unzipped (at most {MAX_UNZIPPED // 2 ** 20} MiB)")
        try:
            free = shutil.disk_usage(tempfile.gettempdir()).free
        except OSError:
            free = None
        if free is not None and total > free:
            raise CosimError(f"{src}: needs {total / 2 ** 20:.0f} MiB unzipped, {free / 2 ** 20:.0f} MiB free in "
                             f"{tempfile.gettempdir()}")
        names = {i.filename for i in infos}
        if "modelDescription.xml" not in names:
            raise CosimError(f"{src}: no modelDescription.xml in the archive")
        os.fspath(p)


def binary_entry(md) -> str:
    """The archive entry of the FMU's binary for this platform."""
    import fmpy

    fmi = int(str(md.fmiVersion).split(".")[0])
    plat = fmpy.platform if fmi == 2 else fmpy.platform_tuple
    return f"binaries/{plat}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"


#: a GUID as FMI tools write it (ours: cgen's INSTANTIATION_TOKEN, compiled into the binary as a string)
GUID_BYTES = re.compile(rb"\{[0-9A-Fa-f]{8}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{12}\}")


def check_token(p: Path, src: str, md) -> None:
    """The binary was built for the GUID (FMI 3: instantiation token) of its modelDescription.xml.

    Read without running anything: the binary's strings are searched for the description's token.
    An FMU's ``fmi2Instantiate`` compares the token it is given with the one it was compiled with
    (ours do: fmu/fmi2.c, fmu/fmi3.c) and refuses another; an archive that mixes two builds would
    only fail there, after the run folder is made.  Refused here when the description's token is
    not in the binary but a GUID-shaped string is: any, for an FMU nfexp generated (its binary
    always holds its token); exactly one, for another tool's (a binary holding several may use them
    for something else).  A binary holding no GUID-shaped string is left to the FMU's own check."""
    import zipfile

    token = str(md.guid or "").encode()
    entry = binary_entry(md)
    found: set[bytes] = set()
    with zipfile.ZipFile(p) as zf, zf.open(entry) as f:
        tail = b""
        while True:
            chunk = f.read(1 << 22)
            if not chunk:
                break
            buf = tail + chunk
            if token and token in buf:
                return
            found.update(GUID_BYTES.findall(buf))
            tail = buf[-64:]
    ours = str(getattr(md, "generationTool", "") or "").startswith("nfexp")
    if found and (ours or len(found) == 1):
        built = ", ".join(sorted(g.decode() for g in found)[:3])
        what = "GUID" if int(str(md.fmiVersion).split(".")[0]) == 2 else "instantiation token"
        raise CosimError(f"{src}: the binary {entry} was built for the {what} {built} but modelDescription.xml "
                         f"says {md.guid} (the archive mixes two builds: export the FMU again)")


def check_binary(p: Path, src: str, md) -> None:
    """The FMU has a binary for this platform (binaries/<platform>/<modelIdentifier>.so), and it is
    a shared library of this system (not a garbage file)."""
    import zipfile

    import fmpy

    entry = binary_entry(md)
    with zipfile.ZipFile(p) as zf:
        names = zf.namelist()
        if entry not in names:
            have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
            raise CosimError(f"{src}: no binary for this platform ({entry}; the FMU has "
                             f"{', '.join(have) if have else 'no binaries'})")
        with zf.open(entry) as f:
            head = f.read(4)
    magic = {".so": b"\x7fELF", ".dylib": None, ".dll": b"MZ"}.get(fmpy.sharedLibraryExtension)
    if magic is not None and not head.startswith(magic):
        raise CosimError(f"{src}: {entry} is not a shared library of this system")


def check_variables(md, src: str, which: str, mapping: dict, write: list[str], read: list[str]) -> None:
    """Value references in range (FMI: 32-bit unsigned) and causality: what the master writes is an
    input of the FMU, what it reads an output (a plant given as the controller is refused here)."""
    for v in md.modelVariables:
        vr = v.valueReference
        if not isinstance(vr, int) or not 0 <= vr < 2 ** 32:
            raise CosimError(f"{src}: variable {v.name!r} has valueReference {vr} (outside 0 .. 4294967295)")
    by = {v.name: v for v in md.modelVariables}
    for ours, want in [(o, "input") for o in write] + [(o, "output") for o in read]:
        theirs = mapping.get(ours, ours)
        v = by.get(theirs)
        if v is None:
            continue
        if v.type not in _REAL:
            raise CosimError(f"{src}: {theirs!r} is a {v.type} in the FMU but the {which} exchanges {ours} as a Real")
        cz = str(getattr(v, "causality", "") or "")
        ok = cz == want or (want == "output" and cz in ("output", "local"))
        if not ok:
            raise CosimError(f"{src}: {theirs!r} is {cz or 'without causality'} in the FMU but the {which} must take "
                             f"it as {'an' if want == 'input' else 'an'} {want} ({ours})")


def check_sides(res, controller=None, plant=None) -> bool:
    """Check the two choices before anything is written: FMU files exist and are readable, mapped
    names exist.  Returns whether an FMU of ours must be built (a C compiler is needed)."""
    from fmpy import read_model_description

    build = False
    for which, choice in (("controller", controller), ("plant", plant)):
        m = getattr(res.cosim, which)
        choice = choice if choice is not None else (m.fmu or "fmu")
        if choice == "fmu":
            build = True
            continue
        if choice == "python":
            continue
        src = f"--{which} {choice}" if (controller if which == "controller" else plant) is not None else \
            f"cosim.{which}.fmu = {choice!r}"
        p = Path(choice)
        if not p.is_file():
            raise CosimError(f"{src}: no such FMU file")
        check_archive(p, src)
        try:
            md = read_model_description(str(p), validate=False)
        except Exception as ex:  # noqa: BLE001 - any unreadable file is bad input
            raise CosimError(f"{src}: not a readable FMU ({ex})") from None
        if md.coSimulation is None:
            raise CosimError(f"{src}: the FMU has no co-simulation interface")
        check_binary(p, src, md)
        check_token(p, src, md)
        names = {v.name for v in md.modelVariables}
        mapping = dict(m.variables)
        if which == "controller" and int(res.simulation.delay) == 0:
            u1 = mapping.get("u1", "u1")
            outs = [u for u in (md.outputs or []) if u.variable.name == u1]
            if outs and outs[0].dependencies is not None and len(outs[0].dependencies) == 0:
                raise CosimError(f"{src}: this controller holds its outputs over a step (exported with "
                                 "simulation.delay: 1) and cannot give delay 0; export it with delay 0 or set "
                                 "simulation.delay: 1")
        need = (["q1", "q2", "dq1", "dq2", "lam", "u1", "u2"] if mapping else
                (list(PLANT_READ) + list(PLANT_INPUTS.names) if which == "plant" else
                 list(CONTROLLER_INPUTS.names) + ["u1", "u2"]))
        for ours in need + [x for x in mapping if x not in need]:
            theirs = mapping.get(ours, ours) if not mapping else mapping.get(ours)
            if theirs is None:
                raise CosimError(f"cosim.{which}.variables: {ours!r} is not mapped to a variable of {p.name}")
            if theirs not in names:
                raise CosimError(f"cosim.{which}.variables.{ours} = {theirs!r}: {p.name} has no such variable")
        sensed, acted = ["q1", "q2", "dq1", "dq2", "lam"], ["u1", "u2"]
        if which == "plant":
            acted, sensed = acted + [x for x in ("tau_d1", "tau_d2") if x in mapping], \
                sensed + [x for x in PLANT_READ[5:] if x in mapping]
        check_variables(md, src, which, mapping, *((sensed, acted) if which == "controller" else (acted, sensed)))
        for ours, theirs in m.parameters.items():
            if theirs not in names:
                raise CosimError(f"cosim.{which}.parameters.{ours} = {theirs!r}: {p.name} has no such parameter")
        for theirs in m.values:
            if theirs not in names:
                raise CosimError(f"cosim.{which}.values: {p.name} has no parameter {theirs!r}")
        _check_parameter_map(res, which, m, md, p.name)
        if which == "plant" and mapping and _torques(res) and not {"tau_d1", "tau_d2"} <= set(mapping):
            raise CosimError("cosim.plant.variables: the experiment has disturbance torques but tau_d1 and "
                             f"tau_d2 are not both mapped to inputs of {p.name}")
        if which == "plant":
            _check_events(res, m, names, p.name)
            for ours in m.signals:
                if mapping and ours not in mapping:
                    raise CosimError(f"cosim.plant.signals.{ours}: {ours} is not mapped in cosim.plant.variables")
            if m.angles == "relative" and "ddq2" in mapping and "ddq1" not in mapping:
                raise CosimError("cosim.plant.angles: relative: ddq2 = ddq1 + ddq_rel2 needs ddq1 mapped too")
    return build


_REAL = ("Real", "Float64", "Float32")


def _our_parameters(res, which: str) -> list[str]:
    """The parameter names of our FMU of ``which`` for this experiment (what cosim.<which>.parameters
    may map), from its interface (:mod:`nfexp.fmu.interface`)."""
    pk = pack(res)
    NOISE = noise_table(pk, 1)
    spec = (plant_spec if which == "plant" else controller_spec)(res, pk, noise=NOISE)
    return [v.name for v in spec.vars if v.causality == "parameter"]


def _check_parameter_map(res, which: str, m, md, fmu_name: str) -> None:
    """cosim.<which>.parameters: each key one of our parameters, each value a parameter of the FMU
    that takes a number (a Real or an Integer); values: each a parameter of the FMU."""
    if not m.parameters and not m.values:
        return
    ours = _our_parameters(res, which)
    by = {v.name: v for v in md.modelVariables}
    for our, theirs in m.parameters.items():
        if our not in ours:
            hint = " (our plant takes the lumped a1 .. a7 of eq. 2.5, not masses)" if which == "plant" and \
                our in ("m1", "m2", "b1", "b2", "g") else ""
            raise CosimError(f"cosim.{which}.parameters.{our}: {our!r} is not a parameter of our {which}{hint}; "
                             f"one of {', '.join(ours)}")
    for theirs in list(m.parameters.values()) + list(m.values):
        v = by[theirs]
        cz = str(getattr(v, "causality", "") or "")
        if cz not in ("parameter", "input"):
            raise CosimError(f"cosim.{which}: {theirs!r} is {cz or 'without causality'} in {fmu_name}: a value can "
                             "be set on a parameter only")
        if v.type not in _REAL + ("Integer", "Int32", "Int64", "UInt32", "Int16", "UInt16", "Int8", "UInt8"):
            raise CosimError(f"cosim.{which}: {theirs!r} is a {v.type} in {fmu_name}: a number (Real or Integer) is set")


def _check_events(res, m, names: set, fmu_name: str) -> None:
    """A payload or parameter change reaches a plant FMU as the parameters change_<r>.t and
    change_<r>.a1 .. a7 (our plant's segment table): a plant that has them (by our names, or mapped
    in cosim.plant.parameters) takes the event; any other is refused, naming the event."""
    changes = sorted([(d.t, i, d) for i, d in enumerate(res.disturbances) if d.type in ("payload", "parameter_change")],
                     key=lambda z: (z[0], z[1]))
    mapped = bool(m.variables or m.parameters or m.values)
    for r, (t, i, d) in enumerate(changes, start=1):
        want = [f"change_{r}.t"] + [f"change_{r}.a{j}" for j in range(1, 8)]
        lack = [w for w in want if (m.parameters.get(w) if mapped else w) not in names]
        if lack:
            raise CosimError(f"disturbances[{i}] ({d.type} at t = {t:g} s): the plant FMU {fmu_name} cannot take it: "
                             f"it has no parameter for {', '.join(lack)} (the segment table of true lumped parameters "
                             "that switches a1 .. a7 at t); map them in cosim.plant.parameters, or co-simulate "
                             "with our plant")


def _torques(res) -> bool:
    """Does the experiment have disturbance torques (which the plant's tau_d inputs must take)?"""
    return any(d.type in ("torque_step", "torque_sine", "torque_noise") for d in res.disturbances)


def make_setup(res, pk: Packed, controller=None, plant=None, folder: Path | None = None, fmi_version: int | None = None,
               build_dir: Path | None = None, order: str | None = None) -> tuple[CosimSetup, dict]:
    """The two sides: ``controller`` / ``plant`` = "fmu" (ours, built now into ``folder``/fmu), "python",
    or an FMU path; None takes ``cosim.<side>.fmu`` of the experiment (null: "fmu").  ``order``
    "jacobi" or "gauss-seidel" forces an exchange order (no master-side hold), to reproduce what
    another engine does; None chooses the one that realises ``simulation.delay``.

    Returns the setup and the run record of the sides (kind, path, sha256).
    """
    from .export import export_fmu

    cos = res.cosim
    fmi_version = int(fmi_version or cos.fmi)
    delay = int(res.simulation.delay)
    h = pk.dt * pk.ctrl_every
    t_end = res.simulation.t_end
    n = int(round(t_end / h))
    NOISE = noise_table(pk, pk.n_steps)
    start = initial_exchange(pk, NOISE)
    di = pk.disturbances
    # a plant that evaluates its torque events itself starts its tau_d inputs at the rest (torque noise)
    held0 = dict(zip(("tau_d1", "tau_d2"), (float(x) for x in disturbance(0.0, held_disturbances(di.DIST), NOISE,
                                                                           di.noise_dt, 0.0)[:2])))
    where = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="nfexp-cosim-"))
    record = {}

    def fmu_path(which, choice):
        if choice is None:
            choice = getattr(cos, which).fmu or "fmu"
        if choice == "python":
            return None, False
        if choice == "fmu":
            out = where / "fmu" / (("NFController" if which == "controller" else "NFPlant") + ".fmu")
            # the master here loads this machine's binary only: no cross builds (nfexp fmu export makes them)
            export_fmu(res, which, out, fmi_version, build_dir=None if build_dir is None else Path(build_dir) / which,
                       platforms=("host",))
            return out, True
        if not Path(choice).is_file():
            raise CosimError(f"--{which} {choice}: no such FMU file")
        return Path(choice), False

    # --- plant
    path, ours = fmu_path("plant", plant)
    if path is None:
        p_side = PyPlant(pk, res.simulation.limits)
        record["plant"] = {"kind": "python", "model": "nfexp.models.plant"}
    else:
        m = cos.plant
        names = {} if ours else dict(m.variables)
        if names:
            read = [o for o in PLANT_READ if o in names]
            write = [i for i in PLANT_INPUTS.names if i in names]
            if write != list(PLANT_INPUTS.names) and (write != ["u1", "u2"] or _torques(res)):
                raise CosimError("cosim.plant.variables: map u1, u2 and either both tau_d1, tau_d2 or neither "
                                 "(then the experiment must have no disturbance torques)")
        else:
            read, write = list(PLANT_READ), list(PLANT_INPUTS.names)
        for req in REQUIRED_PLANT:
            if req not in read + write:
                raise CosimError(f"cosim.plant.variables: the plant FMU needs a variable for {req!r}")
        if read[:5] != list(PLANT_READ[:5]):
            raise CosimError("cosim.plant.variables: q1, q2, dq1, dq2 and lam must all be mapped")
        if pk.plant.P[PP.sensor_bandwidth] > 0.0:   # the controller measures the plant's force sensor
            if "lam_sensor" not in read:
                raise CosimError(f"constraint.sensor_bandwidth: {pk.plant.P[PP.sensor_bandwidth]:g}: the plant FMU "
                                 "has no force-sensor output lam_sensor (map it in cosim.plant.variables)")
            read = plant_read(read, True)
        p_side = FmuSide(path, "plant", names, read, write)
        p_side.layout_read = read
        init = _start_values(plant_spec(res, pk, noise=NOISE), m, ours, names)
        torque_pars = plant_torque_names(di.DIST)
        mapped = not ours and bool(names or m.parameters or m.values)
        p_side.evaluates_torques = all((m.parameters.get(x) if mapped else x) in p_side.vars for x in torque_pars)
        if not p_side.evaluates_torques:   # it takes every torque through tau_d, held over a step
            init = {k: v for k, v in init.items() if k not in torque_pars}
        # an FMU of ours with torque events this experiment does not set (built for another, or
        # taking them through tau_d): those built into it are switched off
        j = 1 + (len(plant_torque_rows(di.DIST)) if p_side.evaluates_torques else 0)
        while f"torque_{j}.amplitude" in p_side.vars:
            init[f"torque_{j}.amplitude"] = 0.0
            j += 1
        conv = Conventions(m, read, write, float(pk.plant.P[PP.R])) if not ours and Conventions.needed(m) else None
        ins = np.array([held0[i] if p_side.evaluates_torques and i in held0 else start[i] for i in write])
        if conv is not None:              # their inputs and initial state in their convention
            conv.to_theirs(ins.copy(), ins)
            st = conv.start(pk.plant.xp0)
            for x in ("q1", "q2", "dq1", "dq2"):
                if f"{x}_0" in m.parameters:
                    init[m.parameters[f"{x}_0"]] = st[x]
        for i, v in zip(write, ins):
            init[names.get(i, i)] = float(v)
        p_side.initialize(init, t_end)
        record["plant"] = {"kind": "fmu", "path": str(path), "sha256": p_side.sha256,
                           "fmi_version": p_side.fmi, "built_from_config": ours,
                           "variables": names or "ours", "evaluates_torques": bool(p_side.evaluates_torques)}
        if conv is not None:
            record["plant"]["conventions"] = {"angles": m.angles, "torques": m.torques,
                                              "signals": {k: v.model_dump() for k, v in m.signals.items()}}
            p_side = ConvertedPlant(p_side, conv)

    # --- controller
    path, ours = fmu_path("controller", controller)
    n_sub = pk.controller.n_sub
    if path is None:
        c_side = PyController(pk, held=bool(delay), limits=res.simulation.limits)
        record["controller"] = {"kind": "python", "model": "nfexp.models.controller"}
    else:
        m = cos.controller
        names = {} if ours else dict(m.variables)
        read = controller_read(n_sub)
        if names:
            read = [x for x in read if x in names]
            missing = [x for x in ("u1", "u2", "q1", "q2", "dq1", "dq2", "lam") if x not in names]
            if missing:
                raise CosimError(f"cosim.controller.variables: the controller FMU needs a variable for {missing[0]!r}")
        write = list(CONTROLLER_INPUTS.names)
        c_side = FmuSide(path, "controller", names, read, write)
        init = _start_values(controller_spec(res, pk, noise=NOISE), m, ours, names)
        for i in write:
            init[names.get(i, i)] = start[i]
        c_side.initialize(init, t_end)
        sizes = [int(r[NFC.n1] * r[NFC.n2]) for r in pk.controller.NF]
        rb = [names.get(x, x) for x in rulebase_names(sizes)[1:]]
        nz = pk.controller.z0.shape[0]
        if all(x in c_side.vars for x in rb):
            c_side.state = lambda: c_side.read_reals(rb)
        else:
            c_side.state = lambda: np.full(nz, np.nan)
        c_side.co_order = controller_positions(read)
        record["controller"] = {"kind": "fmu", "path": str(path), "sha256": c_side.sha256,
                                "fmi_version": c_side.fmi, "built_from_config": ours,
                                "variables": names or "ours"}
    # the controller reads the plant's first five outputs directly (no copy)
    cin_view = p_side.out[:5]
    if isinstance(c_side, FmuSide):
        c_side.in_buf = (ctypes.c_double * 5).from_address(p_side.out.ctypes.data)
        c_side.inp = cin_view
        c_side._bind()
    else:
        c_side.bind(cin_view)
        c_side.u[:] = [start[x] for x in CONTROLLER_INPUTS.names]
        c_side.initialize()
    p_start = {**start, **(held0 if p_side.evaluates_torques else {})}
    if isinstance(p_side, PyPlant):
        p_side.u[:] = [p_start[x] for x in PLANT_INPUTS.names]
        p_side.inp[:] = [p_start[x] for x in PLANT_INPUTS.names]
    else:
        p_side.inp[:] = [p_start[x] for x in p_side.write]
    cin_view[:] = [start[x] for x in CONTROLLER_INPUTS.names]
    ft = c_side.feedthrough
    if delay == 0 and not ft and order is None:
        c_side.close()
        p_side.close()
        raise CosimError(f"the controller FMU {c_side.path} holds its outputs over a step (exported with "
                         "simulation.delay: 1): it cannot give delay 0; export it with delay 0 or run with delay 1")
    jacobi, hold = (False, False) if delay == 0 else ((False, True) if ft else (True, False))
    if order is not None:
        if order not in ("jacobi", "gauss-seidel"):
            raise ValueError(f"order {order!r}: jacobi or gauss-seidel")
        jacobi, hold = order == "jacobi", False
    setup = CosimSetup(c_side, p_side, delay, jacobi, hold, h, n, max(1, res.output.rulebase_every // pk.ctrl_every),
                       NOISE)
    scheme = ("Jacobi" if jacobi else "Gauss-Seidel, u applied one step later by the master" if hold
              else "Gauss-Seidel")
    record["master"] = {"engine": "nfexp (fmpy)", "scheme": scheme, "delay": delay, "step": h,
                        "fmi_version": fmi_version, "controller_feedthrough": bool(ft)}
    record["controller"]["feedthrough"] = bool(ft)
    return setup, record


class CosimSimulation:
    """A co-simulation with the interface of :class:`nfexp.sim.Simulation` (chunks of communication
    points, status, reason, wall time), so :func:`nfexp.runs.run_to_folder` streams it into the same
    run folder as ``nfexp run``.  ``record`` receives ``cosim``: the scheme and each side."""

    def __init__(self, res, controller=None, plant=None, fmi_version: int | None = None, folder=None,
                 record: dict | None = None, build_dir=None, order: str | None = None):
        self.exp = res
        self.pk = pk = pack(res)
        self.setup, self.rec = make_setup(res, pk, controller, plant, folder, fmi_version, build_dir, order)
        if record is not None:
            record["cosim"] = self.rec
        self.master = Master(self.setup, pk)
        ctl = pk.controller
        self.n_sub = ctl.n_sub
        self.columns = signal_names(ctl.n_sub)
        self.rb_columns = rulebase_names([int(r[NFC.n1] * r[NFC.n2]) for r in ctl.NF])
        self.x = np.concatenate([pk.plant.xp0, ctl.z0])
        order_ = getattr(self.setup.controller, "co_order", None)
        self._co = order_ if order_ is not None else controller_positions(controller_read(ctl.n_sub))
        read = getattr(self.setup.plant, "layout_read", list(PLANT_READ))
        self._po_dst = [PLANT_OUTPUTS.position(x) for x in read]
        self._po_src = list(range(len(read)))      # the plant side's out holds `read`, in its order
        self._a, _, _, _, self._ylog, _ = workspace(ctl.n_rules, ctl.n_sub, 4 + ctl.z0.shape[0])
        self.status, self.reason, self.diverged_on = "running", "", ""
        self.t_reached = 0.0
        self.last_step = -1
        self._closed = False

    @property
    def wall_s(self) -> float:
        return self.master.wall

    @property
    def n_steps(self) -> int:
        return self.setup.n

    @property
    def t_stop(self) -> float:
        return max(self.last_step, 0) * self.setup.h

    @property
    def done(self) -> bool:
        return self.status != "running"

    def steps_for(self, seconds: float) -> int:
        k = self.master.k
        if k == 0 or self.wall_s <= 0:
            return 2000
        return int(min(200_000, max(200, seconds * k / self.wall_s)))

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.setup.controller.close()
            self.setup.plant.close()

    def advance(self, max_steps: int) -> Chunk:
        """The next ``max_steps`` communication points as signal-table and rule-base rows."""
        if self.done:
            return Chunk(np.zeros((0, len(self.columns))), np.zeros((0, len(self.rb_columns))), self.t_reached)
        k0 = self.master.k
        try:
            Yc, Yp, AUX, RB, err = self.master.run(k0 + max(1, int(max_steps)))
        except BaseException:
            self.close()
            raise
        rows = Yc.shape[0]
        ctl, pl = self.pk.controller, self.pk.plant
        Ycl = np.full((rows, CO_N + max(self.n_sub, 1)), np.nan)
        Ycl[:, self._co] = Yc
        Ypl = np.full((rows, len(PLANT_OUTPUTS)), np.nan)
        Ypl[:, self._po_dst] = Yp[:, self._po_src]
        # the force the law read (controller.force_filter), where the controller gives it: what nfexp run logs
        lm = Ycl[:, CO.lam_meas]
        AUX[:, 0] = np.where(np.isnan(lm), AUX[:, 0], lm)
        log = np.full((rows, SG_N + 2 * self.n_sub), np.nan)
        if rows:
            assemble(rows, k0, self.setup.h, Ycl, Ypl, AUX, ctl.P, ctl.NF, pl.P, pl.SEG, self._a, self._ylog, log)
            self.t_reached = float(log[-1, 0])
            self.last_step = k0 + rows - 1
        rb = np.array(RB).reshape(len(RB), -1) if RB else np.zeros((0, len(self.rb_columns)))
        if err is not None:
            self.status, self.diverged_on = "diverged", "fmu" if "fmi" in err else "python"
            self.reason = f"stopped at t = {self.t_stop:.6g} s: {err}; the samples up to there are kept"
            self.close()
        elif self.master.k > self.setup.n:
            self.status = "ok"
            self.reason = (f"co-simulated {self.exp.simulation.t_end:g} s ({self.rec['master']['scheme']}, "
                           f"delay {self.setup.delay})")
            self.close()
        return Chunk(log, rb, self.t_reached)


def cosimulate(res, controller=None, plant=None, fmi_version: int | None = None, folder=None,
               record: dict | None = None, build_dir=None, order: str | None = None) -> SimResult:
    """Co-simulate a *resolved* experiment in memory; returns a :class:`nfexp.sim.result.SimResult`.

    ``controller`` / ``plant``: "fmu" (ours, built from the experiment into ``folder``/fmu), "python"
    (the models of :mod:`nfexp.models`) or the path of an FMU; None: ``cosim.<side>.fmu`` or "fmu".
    The sides' description (FMU paths and sha256) goes into ``record["cosim"]``.
    """
    import pandas as pd

    cs = CosimSimulation(res, controller, plant, fmi_version, folder, record, build_dir, order)
    sigs, rbs = [], []
    try:
        while not cs.done:
            c = cs.advance(cs.steps_for(0.1))
            sigs.append(c.signals)
            rbs.append(c.rulebase)
    finally:
        cs.close()
    sig = np.concatenate(sigs) if sigs else np.zeros((0, len(cs.columns)))
    rb = np.concatenate(rbs) if rbs else np.zeros((0, len(cs.rb_columns)))
    return SimResult(pd.DataFrame(sig, columns=cs.columns), pd.DataFrame(rb, columns=cs.rb_columns), cs.status,
                     cs.reason, cs.t_stop, cs.wall_s, max(cs.last_step, 0), cs.pk)
