"""Metrics of a run, computed from its signal table alone (so they can be recomputed later)."""
from __future__ import annotations

import math

import numpy as np


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if len(x) else float("nan")


def _max(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if len(x) else float("nan")


def compute_metrics(sig, last_window: float = 2.0, force_from: float = 2.0) -> dict:
    """The run's metrics (SI units; percentages where named ``_pct``).

    e_rms, e_max             motion error e = theta_d - theta over the whole run [rad] (theta_d is
                             the controller's: its inverse kinematics, with its nominal geometry)
    e_rms_last, e_max_last   the same over the last ``last_window`` seconds [rad]
    tip_err_rms_last, tip_err_max_last
                             the true tip error phi_d - phi (the tip's polar angle against the
                             reference) over the last window [rad]; equals e when the controller's
                             model is the plant's, and shows a calibration error when it is not
    force_err_rms_pct        100 rms(lam_d - lam) / rms(lam_d) for t >= force_from
    force_err_max_pct        100 max|lam_d - lam| / max|lam_d| for t >= force_from
    h_max                    max |h(q)|, the constraint drift [m^2]
    effort_rms               rms of ||u|| [N m]
    sim_s                    simulated time reached [s]
    """
    t = sig["t"].to_numpy()
    e = sig["e"].to_numpy()
    if len(t) == 0:
        return {"samples": 0}
    t_last = t[-1]
    last = t >= t_last - last_window - 1e-12
    f = t >= force_from - 1e-12
    tip = (sig["phi_d"] - sig["phi"]).to_numpy()
    lam_err = sig["lam_err"].to_numpy()[f]
    lam_d = sig["lam_d"].to_numpy()[f]
    u = np.hypot(sig["u1"].to_numpy(), sig["u2"].to_numpy())
    rms_d, max_d = _rms(lam_d), _max(lam_d)
    m = {
        "e_rms": _rms(e),
        "e_max": _max(e),
        "e_rms_last": _rms(e[last]),
        "e_max_last": _max(e[last]),
        "tip_err_rms_last": _rms(tip[last]),
        "tip_err_max_last": _max(tip[last]),
        "force_err_rms_pct": 100.0 * _rms(lam_err) / rms_d if rms_d > 0 else float("nan"),
        "force_err_max_pct": 100.0 * _max(lam_err) / max_d if max_d > 0 else float("nan"),
        "h_max": _max(sig["h"].to_numpy()),
        "effort_rms": _rms(u),
        "sim_s": float(t_last),
        "samples": int(len(t)),
    }
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in m.items()}
