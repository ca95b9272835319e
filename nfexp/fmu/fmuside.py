"""An FMU (FMI 2 or 3 co-simulation) as a side of the co-simulation, driven through fmpy with direct
ctypes calls on preallocated buffers (:class:`FmuSide`), and a plant FMU of other conventions seen
in ours (:class:`Conventions`, :class:`ConvertedPlant`)."""
from __future__ import annotations

import ctypes
import shutil
from pathlib import Path

import numpy as np

from .sides import CONTROL, CosimError, Side


class FmuSide(Side):
    """An FMU (FMI 2 or 3 co-simulation) driven through fmpy, with direct calls on ctypes buffers.

    ``names`` maps our signal names to the FMU's variable names; ``read`` / ``write`` are the
    (our) names read every step and written every step; ``state_names`` (ours) are the rule base
    state() reads, when the FMU has every one of them (else state() is ``n_state`` NaN).
    """

    def __init__(self, path, instance: str, names: dict[str, str], read: list[str], write: list[str],
                 state_names: list[str] = (), n_state: int = 0):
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
        self.feedthrough = self._feedthrough(names.get(CONTROL[0], CONTROL[0]))
        theirs = [names.get(x, x) for x in state_names]
        self._state_names = theirs if all(x in self.vars for x in theirs) else None
        self._n_state = n_state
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
        for u in self.md.outputs or []:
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

    def state(self) -> np.ndarray:
        if self._state_names is None:
            return np.full(self._n_state, np.nan)
        return self.read_reals(self._state_names)

    def alias_inputs(self, view: np.ndarray) -> None:
        self.in_buf = (ctypes.c_double * view.shape[0]).from_address(view.ctypes.data)
        self.inp = view
        self._bind()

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


class ConvertedPlant(Side):
    """A plant FMU seen in our conventions (:class:`Conventions`): ``out`` and ``inp`` are ours, in
    the order of the FMU's ``read`` and ``write``."""

    def __init__(self, inner: FmuSide, conv: Conventions):
        self.inner, self.conv = inner, conv
        self.out = np.zeros(inner.out.shape[0])
        self.inp = np.zeros(inner.inp.shape[0])
        self.path, self.sha256, self.feedthrough = inner.path, inner.sha256, inner.feedthrough
        self.read, self.write = inner.read, inner.write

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

