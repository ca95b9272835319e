"""``nfexp cosim``'s fixed-step master loop (:class:`Master`) over the controller and the plant sides.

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
force-sensor noise is added to the measured lam (the connections of :mod:`nfexp.wiring`).  An FMU
side's buffers are preallocated ctypes arrays and its FMI calls go straight to the binary's
functions (:mod:`nfexp.fmu.fmuside`); the signal table is assembled after the loop by one compiled
kernel (:mod:`nfexp.fmu.tables`), with the same columns as ``nfexp run``; the sides are set up and
the loop is run chunk by chunk by :mod:`nfexp.fmu.cosim`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..prepare.pack import Packed
from ..wiring import DISTURBANCE_OUTPUTS, feeding
from .interface import held_disturbances
from .sides import CosimError, Side
from .tables import disturbance_table


@dataclass
class CosimSetup:
    """What a co-simulation runs: the two sides, the exchange scheme, the step."""

    controller: Side
    plant: Side
    delay: int
    jacobi: bool     # read every output, then set every input (else Gauss-Seidel: plant, controller, plant)
    hold: bool       # apply the controller's outputs one step after reading them (the master's own delay)
    h: float
    n: int
    rb_every: int
    plant_evaluates_torques: bool   # the plant evaluates the torque events itself (its tau_d inputs take the rest)
    NOISE: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)))   # noise_table(pk, n_steps)


class Master:
    """The fixed-step master loop, resumable: :meth:`run` does the communication points k0 <= k < k1.

    Each point records the controller's outputs as applied (Yc), the plant's outputs under them
    (Yp), the force measurement behind u and the disturbance torques (AUX) and, every
    ``rb_every`` points, the rule base; the buffers persist between calls.

    Which value goes where is the declared wiring (:mod:`nfexp.wiring`), by position in each side's
    ``read`` / ``write``: the controller's inputs are the first entries of the plant's ``out`` (it
    reads them there), the measured force gets the force-sensor noise, the plant's control inputs
    take the controller's control outputs and its tau_d inputs the disturbance torques.
    """

    def __init__(self, setup: CosimSetup, pk: Packed):
        self.s, self.pk = setup, pk
        n, h = setup.n, setup.h
        di = pk.disturbances
        self.TDN = np.zeros((n + 1, 3))           # every disturbance at t_k (logged)
        disturbance_table(n, h, di.DIST, setup.NOISE, di.noise_dt, self.TDN)
        if setup.plant_evaluates_torques:
            # the plant evaluates its torque events itself at its stage times: its tau_d inputs
            # take the rest (torque noise), held over the step
            self.TIN = np.zeros((n + 1, 3))
            disturbance_table(n, h, held_disturbances(di.DIST), setup.NOISE, di.noise_dt, self.TIN)
        else:
            self.TIN = self.TDN
        self.has_td = bool(np.any(self.TIN[:, :2]))
        self.has_noise = bool(np.any(self.TDN[:, 2]))
        self.held = np.array(setup.controller.out, dtype=float)
        c, p = setup.controller, setup.plant
        measured = dict(feeding("controller", "plant"))
        (noisy, noise), = feeding("controller", "disturbances")
        # where the measured force is in the plant's out: the plant's out begins with the controller's
        # inputs, in their order (plant.lam, or with a force-sensor model its lam_sensor: sides.plant_read)
        self.lam_at = c.write.index(noisy)
        if p.read[self.lam_at] not in (measured[noisy], "lam_sensor"):
            raise CosimError(f"the plant side reads {p.read[self.lam_at]!r} where the controller's {noisy} is")
        self.noise_col = DISTURBANCE_OUTPUTS.position(noise)
        self.u_links = tuple((p.write.index(i), c.read.index(o)) for i, o in feeding("plant", "controller"))
        self.td_links = tuple((p.write.index(i), DISTURBANCE_OUTPUTS.position(o))
                              for i, o in feeding("plant", "disturbances") if i in p.write)
        self.lm_prev = float(c.inp[c.write.index(noisy)])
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
        lam_at, noise_col, u_links, td_links = self.lam_at, self.noise_col, self.u_links, self.td_links
        rows = 0
        err = None
        t0 = time.perf_counter()
        try:
            for k in range(k0, k_end):
                i = k - k0
                t = k * h
                if has_td:
                    for j, col in td_links:
                        pin[j] = TIN[k, col]
                    p_put()
                if jacobi:
                    c_get()                  # the controller's outputs before its inputs change
                p_get()                      # q, dq, lam under the held u
                if has_noise:
                    pout[lam_at] += TDN[k, noise_col]
                lm = float(pout[lam_at])
                c_put()                      # the controller's inputs alias the first entries of pout
                if not jacobi:
                    c_get()                  # Gauss-Seidel: the outputs at the new inputs
                if hold:                     # delay 1 with a feedthrough controller: apply the last read u
                    if k == 0:
                        held[:] = cout
                    for j, col in u_links:
                        pin[j] = held[col]
                    Yc[i] = held
                    held[:] = cout
                else:
                    for j, col in u_links:
                        pin[j] = cout[col]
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

