"""Disturbance events: joint torques tau_d (eq. 2.5), force-sensor noise, plant changes.

:func:`build_tables` turns the experiment's ``disturbances`` list into the kernel tables
(see :mod:`nfexp.params`); :func:`disturbance` evaluates them at time t inside the kernel.

* torque_step / torque_sine / torque_noise add to tau_d1 or tau_d2 while t_start <= t < t_end;
* force_noise adds to the *measured* lambda (the controller sees it, the plant does not);
* payload adds a point mass m_p at the tip from time t: a1 += m_p l1^2, a2 += m_p l1 l2,
  a3 += m_p l2^2, a6 += m_p g l1, a7 += m_p g l2 (the tip's kinetic and potential energy);
* parameter_change multiplies chosen a_i from time t.
Plant changes accumulate in time order; the controller's nominal model never changes.

Band-limited noise: seeded white Gaussian noise (numpy Generator seeded with
[seed, event index]) on a grid of dt/2 (the RK4 stage times), shaped by a 4th-order
Butterworth low-pass (scipy ``sosfiltfilt``) and scaled to the requested RMS; linear
interpolation between grid points.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import jit
from .params import DIST_NOISE, DIST_SINE, DIST_STEP, NOISE_DT, TGT_FORCE, TGT_JOINT1, TGT_JOINT2


def band_limited_noise(n: int, dt: float, bandwidth: float, rng: np.random.Generator) -> np.ndarray:
    """Unit-RMS noise of n samples at spacing dt, low-passed at ``bandwidth`` Hz."""
    white = rng.standard_normal(n + 64)
    nyq = 0.5 / dt
    if bandwidth < 0.95 * nyq:
        from scipy.signal import butter, sosfiltfilt

        sos = butter(4, bandwidth, fs=1.0 / dt, output="sos")
        white = sosfiltfilt(sos, white)
    x = white[32:32 + n]
    rms = float(np.sqrt(np.mean(x * x)))
    return x / rms if rms > 0 else x


def build_tables(exp, a_nominal: np.ndarray):
    """(PLANT, DIST, NOISE, noise_dt) for the experiment; see :mod:`nfexp.params`."""
    pl, sim = exp.plant, exp.simulation
    R = exp.constraint.radius
    a = np.array(a_nominal, dtype=float)
    changes = sorted(
        [(d.t, i, d) for i, d in enumerate(exp.disturbances) if d.type in ("payload", "parameter_change")],
        key=lambda z: (z[0], z[1]))
    rows = [np.concatenate([[-np.inf], a])]
    for t, _, d in changes:
        a = a.copy()
        if d.type == "payload":
            m = d.mass
            a[0] += m * pl.l1 ** 2
            a[1] += m * pl.l1 * pl.l2
            a[2] += m * pl.l2 ** 2
            a[5] += m * pl.g * pl.l1
            a[6] += m * pl.g * pl.l2
        else:
            for name, f in d.scale.items():
                a[int(name[1]) - 1] *= f
        rows.append(np.concatenate([[t], a]))
    PLANT = np.array(rows)

    noise_dt = sim.dt / 2.0
    n_noise = int(math.ceil(sim.t_end / noise_dt)) + 3
    dist, noise = [], []
    for i, d in enumerate(exp.disturbances):
        t1 = np.inf if getattr(d, "t_end", None) is None else d.t_end
        if d.type == "torque_step":
            dist.append([DIST_STEP, d.joint - 1, d.t_start, t1, d.amplitude, 0.0, 0.0, -1])
        elif d.type == "torque_sine":
            dist.append([DIST_SINE, d.joint - 1, d.t_start, t1, d.amplitude, d.frequency, d.phase, -1])
        elif d.type in ("torque_noise", "force_noise"):
            rng = np.random.default_rng([exp.seed, i])
            noise.append(band_limited_noise(n_noise, noise_dt, d.bandwidth, rng))
            if d.type == "torque_noise":
                tgt, rms = d.joint - 1, d.rms
            else:
                tgt, rms = TGT_FORCE, d.rms / (2.0 * R) if d.unit == "N" else d.rms
            dist.append([DIST_NOISE, tgt, d.t_start, t1, rms, 0.0, 0.0, len(noise) - 1])
    DIST = np.array(dist, dtype=float).reshape(-1, 8)
    NOISE = np.array(noise, dtype=float).reshape(len(noise), n_noise) if noise else np.zeros((0, 1))
    return PLANT, DIST, NOISE, noise_dt


@jit
def disturbance(t, DIST, NOISE, P):
    """(tau_d1, tau_d2, force-measurement noise) at time t; torques in N m, noise in N/m."""
    td1 = 0.0
    td2 = 0.0
    nl = 0.0
    ndt = P[NOISE_DT]
    for i in range(DIST.shape[0]):
        if t < DIST[i, 2] or t >= DIST[i, 3]:
            continue
        kind = int(DIST[i, 0])
        amp = DIST[i, 4]
        if kind == DIST_STEP:
            val = amp
        elif kind == DIST_SINE:
            val = amp * math.sin(2.0 * math.pi * DIST[i, 5] * (t - DIST[i, 2]) + DIST[i, 6])
        else:
            row = int(DIST[i, 7])
            z = t / ndt
            k = int(math.floor(z))
            last = NOISE.shape[1] - 1
            if k >= last:
                val = amp * NOISE[row, last]
            else:
                fr = z - k
                val = amp * ((1.0 - fr) * NOISE[row, k] + fr * NOISE[row, k + 1])
        tgt = int(DIST[i, 1])
        if tgt == TGT_JOINT1:
            td1 += val
        elif tgt == TGT_JOINT2:
            td2 += val
        else:
            nl += val
    return td1, td2, nl
