"""How metrics are shown to a reader: one set of display units (mrad, %, N m) and short names.

``metrics.json`` and the tables keep SI units (rad); everything a person reads (figures, reports,
terminal tables) converts with :func:`metric_scale` and names the column with
:func:`metric_label`, so the CLI, the figures and the reports show the same numbers in the same
units.  Imports nothing of nfexp.
"""
from __future__ import annotations

import math

#: metric -> (short name, display unit, factor from the stored SI value to the display unit)
METRICS = {
    "e_rms": ("e RMS", "mrad", 1e3),
    "e_max": ("e max", "mrad", 1e3),
    "e_rms_last": ("e RMS last", "mrad", 1e3),
    "e_max_last": ("e max last", "mrad", 1e3),
    "tip_err_rms_last": ("tip err RMS last", "mrad", 1e3),
    "tip_err_max_last": ("tip err max last", "mrad", 1e3),
    "force_err_rms_pct": ("force err RMS", "%", 1.0),
    "force_err_max_pct": ("force err max", "%", 1.0),
    "effort_rms": ("effort RMS", "N m", 1.0),
    "h_max": ("h max", "m^2", 1.0),
    "objective": ("objective", "", 1.0),
    "wall_s": ("wall", "s", 1.0),
    "kernel_wall_s": ("kernel wall", "s", 1.0),
    "sim_s": ("simulated", "s", 1.0),
    "realtime_factor": ("real-time factor", "", 1.0),
}

#: the metrics a sweep shows by default: the force error, the real tip's error, the effort
SWEEP_DEFAULT = ("force_err_rms_pct", "tip_err_rms_last", "effort_rms")

#: the metrics of a disturbance study's ratio tables and figure (those of ``study.md``)
STUDY_DEFAULT = ("e_rms_last", "tip_err_rms_last", "force_err_rms_pct", "force_err_max_pct")


def metric_scale(m: str) -> float:
    """Factor from the stored (SI) value of metric ``m`` to its display unit."""
    return METRICS.get(m, (m, "", 1.0))[2]


def metric_unit(m: str) -> str:
    return METRICS.get(m, (m, "", 1.0))[1]


def metric_label(m: str, last_window: float | None = None) -> str:
    """``force err RMS [%]``; ``e RMS last 2 s [mrad]`` when the window is known."""
    name, unit, _ = METRICS.get(m, (m, "", 1.0))
    if last_window is not None and name.endswith(" last"):
        name = f"{name} {last_window:g} s"
    return f"{name} [{unit}]" if unit else name


def fmt(v) -> str:
    """A number as a reader wants it: 3 significant digits (``%.3g``); text as it is."""
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            return "n/a" if math.isnan(v) else str(v)
        return f"{v:.3g}" if isinstance(v, float) else str(v)
    try:
        x = float(v)
    except (TypeError, ValueError):
        return str(v)
    return f"{x:.3g}" if math.isfinite(x) else ("n/a" if math.isnan(x) else str(x))


def short_names(paths: list[str]) -> dict[str, str]:
    """Each config path by its last component (``controller.gains.K_F`` -> ``K_F``), with as many
    more components as it takes to tell the paths apart."""
    out = {}
    for p in paths:
        parts = str(p).split(".")
        n = 1
        while n < len(parts) and sum(1 for q in paths if str(q).split(".")[-n:] == parts[-n:]) > 1:
            n += 1
        out[p] = ".".join(parts[-n:])
    return out
