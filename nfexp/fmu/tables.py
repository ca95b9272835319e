"""The co-simulation's compiled table kernels: the disturbances at every communication point, and
the signal table assembled from what the master recorded (the same columns as ``nfexp run``)."""
from __future__ import annotations

from ..jit import jit
from ..layout import PO
from ..models.controller import tracking_signals
from ..models.disturbances import disturbance
from ..models.plant import plant_segment
from ..sim.loops import log_row


@jit
def disturbance_table(n, h, DIST, NOISE, noise_dt, out):
    """tau_d1, tau_d2 and the force-sensor noise (the columns of :data:`nfexp.wiring.DISTURBANCE_OUTPUTS`)
    at t_k = k h, k = 0..n (rows of out)."""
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

