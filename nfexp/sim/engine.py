"""A run advanced chunk by chunk: bounded memory whatever t_end, progress, and a chance to stop.

:class:`Simulation` holds both models' states, the loop's carried values, the noise streams and the
scratch arrays; :meth:`Simulation.advance` runs the compiled loop for a bounded number of steps and
returns that chunk's rows.  A run's numbers do not depend on how it is cut into chunks (the states
carry over exactly and the noise is streamed in order): the tests check a chunked run against one
made in a single chunk, bit for bit.
"""
from __future__ import annotations

import time

import numpy as np

from ..prepare.pack import Packed, pack
from ..layout import DIVERGENCE, NF as NFC, SAMPLED_CARRY, rulebase_names, signal_names
from .chunked import Chunk, ChunkedSimulation, empty_chunk, paced_steps, run_to_end
from .ivp import IvpStalled, run_solve_ivp
from .loops import limit_array, run_continuous, run_sampled, workspace


class Simulation(ChunkedSimulation):
    """One run of a *resolved* experiment, advanced in chunks (:class:`~nfexp.sim.chunked.ChunkedSimulation`).

    ``status`` is "running" until the last step is done ("ok"), a limit is crossed ("diverged", with
    ``reason`` and ``diverged_on``) or the solver stalls ("failed"); ``wall_s`` sums the kernel's
    time over the chunks (compile excluded); ``t_stop`` is the simulated time reached.
    """

    def __init__(self, exp, packed: Packed | None = None):
        self.exp = exp
        self.pk = pk = packed if packed is not None else pack(exp)
        sim, out = exp.simulation, exp.output
        ctl, pl = pk.controller, pk.plant
        self.mode = "ivp" if sim.integrator == "solve_ivp" else sim.controller
        self.columns = signal_names(ctl.n_sub)
        self.rb_columns = rulebase_names([int(r[NFC.n1] * r[NFC.n2]) for r in ctl.NF])
        self.x = np.concatenate([pl.xp0, ctl.z0])
        self.carry = np.zeros(len(SAMPLED_CARRY))
        self.ws = workspace(ctl.n_rules, ctl.n_sub, self.x.shape[0])
        self.LIM = limit_array(sim.limits)
        self.every, self.rb_every = out.every, out.rulebase_every
        self.n = 0                        # the next step to process
        self.status = "running"
        self.reason = ""
        self.wall_s = 0.0
        self.t_reached = 0.0              # the time of the last row written [s]
        self.last_step = -1               # the last step processed (its row exists if it is a sample)
        self.diverged_on = ""
        self._noise_last = None
        self._warm = False

    @property
    def n_steps(self) -> int:
        return self.pk.n_steps

    @property
    def t_stop(self) -> float:
        return max(self.last_step, 0) * self.pk.dt

    @property
    def n_states(self) -> int:
        return int(self.x.shape[0])

    def close(self) -> None:
        """The compiled loop holds nothing to release."""

    def _noise(self, n0: int, n_end: int) -> np.ndarray:
        """The noise table of steps n0 <= n < n_end: grid points 2 n0 .. 2 n_end (spacing dt / 2)."""
        streams = self.pk.disturbances.streams
        if not streams:
            return np.zeros((0, 1))
        if self._noise_last is None:
            self._noise_last = np.array([s.take(1)[0] for s in streams])
        k = 2 * (n_end - n0)
        tab = np.empty((len(streams), k + 1))
        tab[:, 0] = self._noise_last
        for i, s in enumerate(streams):
            tab[i, 1:] = s.take(k)
        self._noise_last = tab[:, -1].copy()
        return tab

    def _blocks(self, NOISE):
        c, p, d = self.pk.controller, self.pk.plant, self.pk.disturbances
        return c.P, c.NF, p.P, p.SEG, d.DIST, NOISE, d.noise_dt

    def warm_up(self) -> None:
        """Compile (or load from the cache) the loop's kernel on copies, so no chunk pays for it."""
        if self._warm or self.mode == "ivp":
            self._warm = True
            return
        x, carry = self.x.copy(), self.carry.copy()
        ws = workspace(self.pk.controller.n_rules, self.pk.controller.n_sub, x.shape[0])
        log = np.zeros((1, len(self.columns)))
        rb = np.zeros((1, len(self.rb_columns)))
        self._call(x, carry, 0, 0, np.zeros((len(self.pk.disturbances.streams), 3)), log, rb, ws)
        self._warm = True

    def _call(self, x, carry, n0, n1, NOISE, log, rb, ws):
        pk, sim = self.pk, self.exp.simulation
        if self.mode == "sampled":
            return run_sampled(x, carry, n0, n1, pk.n_steps, pk.ctrl_every, sim.delay, pk.dt, self.every,
                               self.rb_every, self.LIM, *self._blocks(NOISE), log, rb, *ws)
        if self.mode == "ivp":
            return run_solve_ivp(x, n0, n1, pk.n_steps, pk.dt, self.every, self.rb_every, sim.rtol, sim.atol,
                                 self.LIM, *self._blocks(NOISE), log, rb, ws)
        return run_continuous(x, n0, n1, pk.n_steps, pk.dt, self.every, self.rb_every, self.LIM,
                              *self._blocks(NOISE), log, rb, *ws)

    def advance(self, max_steps: int) -> Chunk:
        """Run up to ``max_steps`` more steps; returns their rows.  Sets ``status`` when the run ends."""
        if self.done:
            return empty_chunk(self)
        self.warm_up()
        n0 = self.n
        n1 = n0 + max(1, int(max_steps))
        n_end = min(n1, self.n_steps + 1)
        log = np.full(((n_end - n0 + self.every - 1) // self.every + 1, len(self.columns)), np.nan)
        rb = np.full(((n_end - n0 + self.rb_every - 1) // self.rb_every + 1, len(self.rb_columns)), np.nan)
        NOISE = self._noise(n0, n_end)
        t0 = time.perf_counter()
        try:
            rows, rrows, code, n_next = self._call(self.x, self.carry, n0, n1, NOISE, log, rb, self.ws)
        except IvpStalled as ex:
            rows, rrows, n_next = ex.rows, ex.rb_rows, ex.n
            self.status, self.reason = "failed", str(ex)
            code = 0
        self.wall_s += time.perf_counter() - t0
        self.n = n_next
        self.last_step = n_next if code != 0 else min(n_next, self.n_steps + 1) - 1
        sig = log[:rows]
        if rows:
            self.t_reached = float(sig[-1, 0])
        if code != 0:
            name = DIVERGENCE.names[code]
            self.status = "diverged"
            self.reason = (f"diverged at t = {self.last_step * self.pk.dt:.6g} s: "
                           f"{DIVERGENCE.descriptions[name]}; the samples up to there are kept")
            self.diverged_on = name
        elif self.status == "running" and self.n > self.n_steps:
            self.status = "ok"
            self.reason = f"simulated {self.exp.simulation.t_end:g} s"
        return Chunk(sig, rb[:rrows], self.t_reached)

    def steps_for(self, seconds: float) -> int:
        """How many steps take about ``seconds`` of wall time, judged from the chunks so far."""
        if self.mode == "ivp":
            return max(1, int(round(0.1 / self.pk.dt)))     # fixed simulated time: DOP853 restarts per chunk
        return paced_steps(seconds, self.n, self.wall_s)


def run_in_memory(exp, packed: Packed | None = None, chunk_seconds: float = 0.1):
    """Run to the end, keeping every row: (Simulation, signals array, rulebase array)."""
    s = Simulation(exp, packed)
    sig, rb = run_to_end(s, chunk_seconds)
    return s, sig, rb

