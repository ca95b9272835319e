"""``nfexp cosim``'s front: the two sides set up from the experiment and the ``cosim:`` section
(:func:`make_setup`), the co-simulation as a chunked simulation (:class:`CosimSimulation`, streamed
into a run folder as ``nfexp run``'s) and in memory (:func:`cosimulate`).  The master loop is
:mod:`nfexp.fmu.master`, the sides :mod:`nfexp.fmu.sides` and :mod:`nfexp.fmu.fmuside`, the checks of
a third-party FMU :mod:`nfexp.fmu.checks`."""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ..prepare.pack import Packed, pack
from ..layout import CO, CO_N, CONTROLLER_INPUTS, NF as NFC, PLANT_INPUTS, PLANT_OUTPUTS, PP, SG_N, rulebase_names, signal_names
from ..models.controller import controller_derivative, controller_outputs
from ..models.disturbances import disturbance
from ..models.plant import plant_outputs, plant_segment, plant_solve
from ..sim.chunked import Chunk, ChunkedSimulation, empty_chunk, paced_steps, result_of, run_to_end
from ..sim.loops import approach_detect, approach_law, approach_start, workspace
from ..sim.result import SimResult
from .checks import has_torques
from .fmuside import Conventions, ConvertedPlant, FmuSide
from .interface import ModelSpec, controller_spec, held_disturbances, initial_exchange, noise_table, plant_spec, \
    plant_torque_names, plant_torque_rows
from .master import CosimSetup, Master
from ..wiring import DISTURBANCE_OUTPUTS, feeding
from .sides import CONTROL, MEASURED, PLANT_READ, REQUIRED_PLANT, CosimError, PyController, PyPlant, controller_positions, \
    controller_read, plant_read
from .tables import assemble, disturbance_table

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
        ks += [controller_outputs, approach_law, approach_detect, approach_start, controller_derivative]
    if (plant if plant is not None else (res.cosim.plant.fmu or "fmu")) == "python":
        ks += [plant_segment, plant_solve, plant_outputs]
    return uncached(*ks)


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
    rest0 = disturbance(0.0, held_disturbances(di.DIST), NOISE, di.noise_dt, 0.0)
    held0 = {i: float(rest0[DISTURBANCE_OUTPUTS.position(o)]) for i, o in feeding("plant", "disturbances")}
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
        evaluates_torques = True
        record["plant"] = {"kind": "python", "model": "nfexp.models.plant"}
    else:
        m = cos.plant
        names = {} if ours else dict(m.variables)
        if names:
            read = [o for o in PLANT_READ if o in names]
            write = [i for i in PLANT_INPUTS.names if i in names]
            if write != list(PLANT_INPUTS.names) and (write != list(CONTROL) or has_torques(res)):
                raise CosimError("cosim.plant.variables: map u1, u2 and either both tau_d1, tau_d2 or neither "
                                 "(then the experiment must have no disturbance torques)")
        else:
            read, write = list(PLANT_READ), list(PLANT_INPUTS.names)
        for req in REQUIRED_PLANT:
            if req not in read + write:
                raise CosimError(f"cosim.plant.variables: the plant FMU needs a variable for {req!r}")
        if read[:len(MEASURED)] != list(MEASURED):
            raise CosimError(f"cosim.plant.variables: {', '.join(MEASURED)} must all be mapped")
        if pk.plant.P[PP.sensor_bandwidth] > 0.0:   # the controller measures the plant's force sensor
            if "lam_sensor" not in read:
                raise CosimError(f"constraint.sensor_bandwidth: {pk.plant.P[PP.sensor_bandwidth]:g}: the plant FMU "
                                 "has no force-sensor output lam_sensor (map it in cosim.plant.variables)")
            read = plant_read(read, True)
        p_side = FmuSide(path, "plant", names, read, write)
        init = _start_values(plant_spec(res, pk, noise=NOISE), m, ours, names)
        torque_pars = plant_torque_names(di.DIST)
        mapped = not ours and bool(names or m.parameters or m.values)
        evaluates_torques = all((m.parameters.get(x) if mapped else x) in p_side.vars for x in torque_pars)
        if not evaluates_torques:   # it takes every torque through tau_d, held over a step
            init = {k: v for k, v in init.items() if k not in torque_pars}
        # an FMU of ours with torque events this experiment does not set (built for another, or
        # taking them through tau_d): those built into it are switched off
        j = 1 + (len(plant_torque_rows(di.DIST)) if evaluates_torques else 0)
        while f"torque_{j}.amplitude" in p_side.vars:
            init[f"torque_{j}.amplitude"] = 0.0
            j += 1
        conv = Conventions(m, read, write, float(pk.plant.P[PP.R])) if not ours and Conventions.needed(m) else None
        ins = np.array([held0[i] if evaluates_torques and i in held0 else start[i] for i in write])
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
                           "variables": names or "ours", "evaluates_torques": bool(evaluates_torques)}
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
            missing = [x for x in CONTROL + MEASURED if x not in names]
            if missing:
                raise CosimError(f"cosim.controller.variables: the controller FMU needs a variable for {missing[0]!r}")
        write = list(CONTROLLER_INPUTS.names)
        sizes = [int(r[NFC.n1] * r[NFC.n2]) for r in pk.controller.NF]
        c_side = FmuSide(path, "controller", names, read, write, state_names=rulebase_names(sizes)[1:],
                         n_state=pk.controller.z0.shape[0])
        init = _start_values(controller_spec(res, pk, noise=NOISE), m, ours, names)
        for i in write:
            init[names.get(i, i)] = start[i]
        c_side.initialize(init, t_end)
        record["controller"] = {"kind": "fmu", "path": str(path), "sha256": c_side.sha256,
                                "fmi_version": c_side.fmi, "built_from_config": ours,
                                "variables": names or "ours"}
    # the controller reads the measured signals where the plant puts them (no copy): the plant's
    # first outputs (read[:len(MEASURED)] == MEASURED, checked above) are the controller's inputs
    cin_view = p_side.out[:len(MEASURED)]
    c_side.alias_inputs(cin_view)
    if isinstance(c_side, PyController):
        c_side.u[:] = [start[x] for x in CONTROLLER_INPUTS.names]
        c_side.initialize()
    p_start = {**start, **(held0 if evaluates_torques else {})}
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
                       evaluates_torques, NOISE)
    scheme = ("Jacobi" if jacobi else "Gauss-Seidel, u applied one step later by the master" if hold
              else "Gauss-Seidel")
    record["master"] = {"engine": "nfexp (fmpy)", "scheme": scheme, "delay": delay, "step": h,
                        "fmi_version": fmi_version, "controller_feedthrough": bool(ft)}
    record["controller"]["feedthrough"] = bool(ft)
    return setup, record


class CosimSimulation(ChunkedSimulation):
    """A co-simulation advanced in chunks of communication points
    (:class:`~nfexp.sim.chunked.ChunkedSimulation`, as :class:`nfexp.sim.Simulation`), so
    :func:`nfexp.runs.run_to_folder` streams it into the same run folder as ``nfexp run``.
    ``record`` receives ``cosim``: the scheme and each side."""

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
        self._co = controller_positions(self.setup.controller.read)
        read = self.setup.plant.read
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

    def steps_for(self, seconds: float) -> int:
        return paced_steps(seconds, self.master.k, self.wall_s)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.setup.controller.close()
            self.setup.plant.close()

    def advance(self, max_steps: int) -> Chunk:
        """The next ``max_steps`` communication points as signal-table and rule-base rows."""
        if self.done:
            return empty_chunk(self)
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
        if self.exp.simulation.initial.gap == 0:   # a controller without a phase output (not ours): in contact
            Ycl[:, CO.phase] = np.where(np.isnan(Ycl[:, CO.phase]), 1.0, Ycl[:, CO.phase])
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
    cs = CosimSimulation(res, controller, plant, fmi_version, folder, record, build_dir, order)
    sig, rb = run_to_end(cs)
    return result_of(cs, sig, rb)
