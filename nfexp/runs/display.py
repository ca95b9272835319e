"""How metrics are shown to a reader: one set of display units (mrad, %, N m) and short names.

``metrics.json`` and the tables keep SI units (rad); everything a person reads (figures, reports,
terminal tables) converts with :func:`metric_scale` and names the column with
:func:`metric_label`, so the CLI, the figures and the reports show the same numbers in the same
units.  The metrics, their units and names are declared in :mod:`nfexp.metricdefs` (re-exported
here); this module adds the number format and the short names of config paths.
"""
from __future__ import annotations

import math

from ..metricdefs import (BY_KEY, STUDY_DEFAULT, SWEEP_DEFAULT, metric_label, metric_scale,  # noqa: F401 - re-exported
                          metric_title, metric_unit)

#: signal-table columns a reader sees in another unit than the table's SI one (the motion errors
#: in mrad, as their metrics): column -> (display unit, factor from the SI value)
SIGNAL_SHOWN = {"e": ("mrad", 1e3), "de": ("mrad/s", 1e3)}


def signal_scale(column: str) -> float:
    """Factor from a signal-table column's SI value to the unit a figure or panel shows it in."""
    return SIGNAL_SHOWN.get(column, ("", 1.0))[1]


def signal_shown_unit(column: str, si: str) -> str:
    """The unit a figure or panel shows a column in (``si``, the layout's unit, unless converted)."""
    return SIGNAL_SHOWN.get(column, (si, 1.0))[0]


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
