"""Metrics of a run, from its signal table alone (so they can be recomputed from the Parquet file).

:class:`MetricsAccumulator` takes the table chunk by chunk (a run of any length keeps only the
last window in memory); :func:`compute_metrics` is the same on a whole table.

e_rms, e_max             motion error e = theta_d - theta over the whole run [rad] (theta_d is the
                         controller's: its inverse kinematics, with its nominal geometry)
e_rms_last, e_max_last   the same over the last ``last_window`` seconds [rad]
tip_err_rms_last, tip_err_max_last
                         the true tip error phi_d - phi (the tip's polar angle against the
                         reference) over the last window [rad]; equals e when the controller's model
                         is the plant's, and shows a calibration error when it is not
force_err_rms_pct        100 rms(lam_d - lam) / rms(lam_d) for t >= force_from
force_err_max_pct        100 max|lam_d - lam| / max|lam_d| for t >= force_from
h_max                    max |h(q)|, the constraint drift [m^2]
effort_rms               rms of ||u|| [N m]
contact_time_s           time the surface pushed (column contact = 1: lam > 0) [s]
contact_losses           times contact was lost (contact 1 -> 0)
lam_peak                 the largest contact force lam [N/m] (the impact peak)
penetration_max          the deepest penetration R - |tip| [m] (compliant contact; rigid: the drift)
sim_s                    simulated time reached [s];  samples: rows
A metric that cannot be computed is null, and ``nulls`` says why.  The metrics' units, names,
descriptions and the signals each needs are declared in :mod:`nfexp.metricdefs` (the keys this
module writes are its ``SIGNAL_METRICS``; a test checks both ways); :func:`add_run_metrics` adds the
run's own (``wall_s``, ``steps``, the real-time factor), for the run folder and a study's lean run alike.
"""
from __future__ import annotations

import math

import numpy as np

from ..layout import SG
from ..metricdefs import BY_KEY, REALTIME_FACTOR, SIGNAL_METRICS

_NEEDED = ("t", "e", "lam_err", "lam_d", "u1", "u2", "h", "phi", "phi_d")


class MetricsAccumulator:
    def __init__(self, last_window: float = 2.0, force_from: float = 2.0, columns=None):
        self.last_window, self.force_from = float(last_window), float(force_from)
        idx = {c: (list(columns).index(c) if columns is not None else int(SG[c])) for c in _NEEDED}
        self.idx = idx
        self.n = 0
        self.e_sq = 0.0
        self.e_max = 0.0
        self.f_n = 0
        self.f_err_sq = 0.0
        self.f_d_sq = 0.0
        self.f_err_max = 0.0
        self.f_d_max = 0.0
        self.h_max = 0.0
        self.u_sq = 0.0
        self.t_last = math.nan
        self.nonfinite = False
        self.recorded: dict[str, bool] = {}     # signal -> has had a finite sample
        self._tail: list[np.ndarray] = []      # rows (t, e, tip) of the trailing window
        # contact metrics (tables written before the contact columns existed have none: null)
        cols = list(columns) if columns is not None else None
        self.cidx = {c: (cols.index(c) if cols is not None and c in cols else (int(SG[c]) if cols is None else None))
                     for c in ("contact", "penetration", "lam")}
        self.c_time = 0.0
        self.c_losses = 0
        self.c_prev = math.nan
        self.t_prev = math.nan
        self.lam_peak = -math.inf
        self.pen_max = -math.inf
        # the columns update reads: their places in a chunk, and each one's row in update's gathered block
        read = {**idx, **{k: v for k, v in self.cidx.items() if v is not None}}
        self._cols = list(read.values())
        self._row = {k: i for i, k in enumerate(read)}

    def update(self, rows: np.ndarray) -> None:
        if rows.shape[0] == 0:
            return
        # the columns read, gathered once into contiguous rows (the sums and maxima below read each
        # column in the table's order, as a strided column would be read: the same results, bit for bit)
        X = np.ascontiguousarray(rows[:, self._cols].T)
        r = self._row
        fin = np.isfinite(X)
        for name, i in r.items():
            if not self.recorded.get(name):
                self.recorded[name] = bool(fin[i].any())
        t, e = X[r["t"]], X[r["e"]]
        self.n += len(t)
        self.e_sq += float(np.sum(e * e))
        self.e_max = max(self.e_max, float(np.max(np.abs(e))))
        f = t >= self.force_from - 1e-12
        every = bool(f.all())
        if every or f.any():
            le, ld = (X[r["lam_err"]], X[r["lam_d"]]) if every else (X[r["lam_err"], f], X[r["lam_d"], f])
            self.f_n += len(le)
            self.f_err_sq += float(np.sum(le * le))
            self.f_d_sq += float(np.sum(ld * ld))
            self.f_err_max = max(self.f_err_max, float(np.max(np.abs(le))))
            self.f_d_max = max(self.f_d_max, float(np.max(np.abs(ld))))
        self.h_max = max(self.h_max, float(np.max(np.abs(X[r["h"]]))))
        self.u_sq += float(np.sum(X[r["u1"]] ** 2 + X[r["u2"]] ** 2))
        self.nonfinite |= not bool(fin[[r[k] for k in _NEEDED if self.recorded.get(k)]].all())
        if "contact" in r:
            on = X[r["contact"]]
            tt = np.concatenate([[self.t_prev], t]) if math.isfinite(self.t_prev) else t
            oo = np.concatenate([[self.c_prev], on]) if math.isfinite(self.t_prev) else on
            self.c_time += float(np.sum(np.diff(tt) * (oo[:-1] > 0.5)))
            self.c_losses += int(np.sum((oo[:-1] > 0.5) & (oo[1:] <= 0.5)))
            self.c_prev = float(on[-1])
            self.t_prev = float(t[-1])
        if "lam" in r:
            self.lam_peak = max(self.lam_peak, float(np.max(X[r["lam"]])))
        if "penetration" in r:
            self.pen_max = max(self.pen_max, float(np.max(X[r["penetration"]])))
        self.t_last = float(t[-1])
        self._tail.append(np.stack([t, e, X[r["phi_d"]] - X[r["phi"]]], axis=1))
        keep_from = self.t_last - self.last_window - 1e-12
        while self._tail and self._tail[0][-1, 0] < keep_from:
            self._tail.pop(0)

    def result(self) -> dict:
        nulls: dict[str, str] = {}
        if self.n == 0:
            return {"samples": 0, "nulls": {"*": "no samples"}}
        tail = np.concatenate(self._tail)
        last = tail[tail[:, 0] >= self.t_last - self.last_window - 1e-12]

        def rms(sq, n):
            return math.sqrt(sq / n) if n else math.nan

        m = {
            "e_rms": rms(self.e_sq, self.n),
            "e_max": self.e_max,
            "e_rms_last": float(np.sqrt(np.mean(last[:, 1] ** 2))),
            "e_max_last": float(np.max(np.abs(last[:, 1]))),
            "tip_err_rms_last": float(np.sqrt(np.mean(last[:, 2] ** 2))),
            "tip_err_max_last": float(np.max(np.abs(last[:, 2]))),
            "force_err_rms_pct": math.nan,
            "force_err_max_pct": math.nan,
            "h_max": self.h_max,
            "effort_rms": rms(self.u_sq, self.n),
            "sim_s": self.t_last,
            "samples": int(self.n),
            "contact_time_s": self.c_time if self.cidx["contact"] is not None else math.nan,
            "contact_losses": self.c_losses if self.cidx["contact"] is not None else math.nan,
            "lam_peak": self.lam_peak,
            "penetration_max": self.pen_max,
        }
        if self.f_n == 0:
            nulls["force_err_rms_pct"] = nulls["force_err_max_pct"] = f"no samples at t >= force_from = {self.force_from:g} s"
        else:
            d_rms = rms(self.f_d_sq, self.f_n)
            if d_rms > 0:
                m["force_err_rms_pct"] = 100.0 * rms(self.f_err_sq, self.f_n) / d_rms
            else:
                nulls["force_err_rms_pct"] = "lam_d is zero over the force window"
            if self.f_d_max > 0:
                m["force_err_max_pct"] = 100.0 * self.f_err_max / self.f_d_max
            else:
                nulls["force_err_max_pct"] = "lam_d is zero over the force window"
        for k in SIGNAL_METRICS:      # a signal never recorded makes the metrics that need it null
            lack = [x for x in BY_KEY[k].needs if x in self.recorded and not self.recorded[x]]
            if lack and k in m:
                nulls[k] = (f"{' and '.join(lack)} not recorded (no finite sample in the run: a signal the "
                            "co-simulated plant does not give)")
                m[k] = math.nan
        out = {}
        for k, v in m.items():
            if isinstance(v, float) and not math.isfinite(v):
                nulls.setdefault(k, "non-finite (the run diverged)" if self.nonfinite else "not defined")
                v = None
            out[k] = v
        if nulls:
            out["nulls"] = nulls
        return out


def add_run_metrics(metrics: dict, wall_s: float, steps: int) -> dict:
    """``metrics`` (of the signal table) with the run's own added, in place: the kernel wall time
    ``wall_s`` [s] (compile excluded), the ``steps`` run and the real-time factor, simulated time /
    kernel wall time (None when no wall time was measured)."""
    metrics.update(wall_s=wall_s, steps=steps,
                   **{REALTIME_FACTOR: (metrics.get("sim_s") or 0.0) / wall_s if wall_s > 0 else None})
    return metrics


def compute_metrics(sig, last_window: float = 2.0, force_from: float = 2.0) -> dict:
    """The run's metrics from a whole signal table (a pandas DataFrame); see the module docstring."""
    acc = MetricsAccumulator(last_window, force_from, columns=list(sig.columns))
    acc.update(sig.to_numpy(dtype=float))
    return acc.result()
