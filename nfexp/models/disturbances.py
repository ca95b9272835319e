"""Disturbances: torques tau_d on the joints (eq. 2.5) and noise on the force sensor.

The events are a table (layout :data:`nfexp.layout.DT`), evaluated at any time t by
:func:`disturbance` inside the kernels.  Noise events read a table of unit-RMS noise on the
grid ``noise_dt`` (dt / 2: the RK4 stage times), made by :class:`NoiseStream`.

* torque_step / torque_sine / torque_noise add to tau_d1 or tau_d2 while t_start <= t < t_end;
* force_noise adds to the *measured* force (the controller sees it, the plant does not).

Band-limited noise (our choice): seeded white Gaussian noise through a causal 4th-order
Butterworth low-pass, started in its stationary state and scaled by the filter's exact noise
gain, so its RMS is the requested one in expectation.  It is causal and streamed: a realisation
depends only on its seeds, the grid and the bandwidth, so a shorter run sees a prefix of a longer
one, and a run can be made chunk by chunk.
"""
from __future__ import annotations

import math

import numpy as np

from ..jit import jit
from ..layout import DISTURBANCE_KINDS, DISTURBANCE_TARGETS, DT

_K = DISTURBANCE_KINDS.code
_T = DISTURBANCE_TARGETS.code


@jit
def disturbance(t, DIST, NOISE, noise_dt, noise_k0):
    """(tau_d1, tau_d2, force-measurement noise) at time t (right-continuous: an event at t is on)."""
    return disturbance_on(t, t, DIST, NOISE, noise_dt, noise_k0)


@jit
def disturbance_on(t, tb, DIST, NOISE, noise_dt, noise_k0):
    """(tau_d1, tau_d2, force-measurement noise) at time t on the side of the events that time tb is on;
    torques in N m, noise in N/m.

    Which events are on is decided at tb (t_start <= tb < t_end), their values are taken at t: an
    RK4 piece passes its midpoint as tb, so its end stage sees the left limit of an event at its end
    (:func:`event_in`).

    NOISE[row, k] is the unit-RMS noise of row ``row`` at time (noise_k0 + k) noise_dt (linear
    interpolation between grid points; an uncut RK4 step's stage times are grid points).  The table's start is
    an integer grid index, so t / noise_dt - noise_k0 is exact and a run cut into chunks gives the
    same numbers as one in a single chunk.
    """
    td1 = 0.0
    td2 = 0.0
    nl = 0.0
    for i in range(DIST.shape[0]):
        if tb < DIST[i, DT.t_start] or tb >= DIST[i, DT.t_end]:
            continue
        kind = int(DIST[i, DT.kind])
        amp = DIST[i, DT.amplitude]
        if kind == _K.torque_step:
            val = amp
        elif kind == _K.torque_sine:
            val = amp * math.sin(2.0 * math.pi * DIST[i, DT.frequency] * (t - DIST[i, DT.t_start])
                                 + DIST[i, DT.phase])
        else:
            row = int(DIST[i, DT.noise_row])
            zz = t / noise_dt - noise_k0
            k = int(math.floor(zz))
            last = NOISE.shape[1] - 1
            if k >= last:
                val = amp * NOISE[row, last]
            elif k < 0:
                val = amp * NOISE[row, 0]
            else:
                fr = zz - k
                val = amp * ((1.0 - fr) * NOISE[row, k] + fr * NOISE[row, k + 1])
        tgt = int(DIST[i, DT.target])
        if tgt == _T.joint1:
            td1 += val
        elif tgt == _T.joint2:
            td2 += val
        else:
            nl += val
    return td1, td2, nl


@jit
def event_in(t0, t1, DIST, SEG, plant_only):
    """The first event time e with t0 < e < t1, or t1 if none (s): a disturbance switching on or off
    (t_start, t_end of a row of DIST; with ``plant_only`` only the torque rows, the ones the plant
    sees) or a plant segment starting (SEG[i, 0], i >= 1: payloads, parameter changes).

    An RK4 step is integrated piecewise between these times, each piece with its inputs on the side
    of the events its interior is on (:func:`disturbance_on`), so that inputs that jump keep RK4's
    fourth order.  The noise's interpolation nodes are not events (it is continuous).
    """
    e = t1
    for i in range(1, SEG.shape[0]):
        s = SEG[i, 0]
        if t0 < s < e:
            e = s
    for i in range(DIST.shape[0]):
        if plant_only and int(DIST[i, DT.target]) == _T.force_sensor:
            continue
        s = DIST[i, DT.t_start]
        if t0 < s < e:
            e = s
        s = DIST[i, DT.t_end]
        if t0 < s < e:
            e = s
    return e


@jit
def step_piece(s, tj, hs, DIST, SEG, plant_only):
    """The piece from s of the RK4 step [tj, tj + hs] cut at the events inside it (:func:`event_in`):
    (e, h, tb, last): its end, its length (hs itself for a step not cut), its midpoint (the side of
    the events its stages take) and whether it is the step's last piece."""
    t1 = tj + hs
    e = event_in(s, t1, DIST, SEG, plant_only)
    h = hs if (s == tj and e == t1) else e - s
    return e, h, s + 0.5 * h, e == t1


class NoiseStream:
    """Unit-RMS band-limited Gaussian noise on a grid of spacing ``dt``, generated in order.

    ``seed`` is a sequence of ints (numpy ``SeedSequence`` entropy); ``bandwidth`` the cut-off of
    the 4th-order Butterworth in Hz (at or above 0.95 x Nyquist the noise is white).  The filter
    starts in its stationary state (a burn-in of 23 of its slowest time constants) and the output is divided by
    the filter's noise gain sqrt(sum h_n^2), so E[x^2] = 1.  ``take(n)`` returns the next n samples.
    """

    def __init__(self, seed, bandwidth: float, dt: float):
        self.rng = np.random.default_rng(np.random.SeedSequence(list(seed)))
        nyq = 0.5 / dt
        self.sos = None
        self.zi = None
        self.gain = 1.0
        if bandwidth < 0.95 * nyq:
            from scipy.signal import butter, sosfilt

            self._sosfilt = sosfilt
            self.sos = butter(4, bandwidth, fs=1.0 / dt, output="sos")
            # the slowest pole of a 4th-order Butterworth decays at 2 pi bandwidth sin(pi/8):
            # 60 / (2 pi bandwidth) seconds are 23 of its time constants, so the impulse response
            # over that span holds all of the filter's energy to round-off, and a burn-in as long
            # leaves the state stationary
            n_tail = int(math.ceil(60.0 / (2.0 * math.pi * bandwidth * dt))) + 64
            imp = np.zeros(n_tail)
            imp[0] = 1.0
            h = sosfilt(self.sos, imp)
            self.gain = float(np.sqrt(np.sum(h * h)))
            self.zi = np.zeros((self.sos.shape[0], 2))
            self._burn_in(n_tail)

    def _burn_in(self, n: int) -> None:
        _, self.zi = self._sosfilt(self.sos, self.rng.standard_normal(n), zi=self.zi)

    def take(self, n: int) -> np.ndarray:
        white = self.rng.standard_normal(n)
        if self.sos is None:
            return white
        out, self.zi = self._sosfilt(self.sos, white, zi=self.zi)
        return out / self.gain
