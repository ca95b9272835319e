"""Every metric of nfexp, declared once: key, SI unit, display unit and scale, names, description.

As :mod:`nfexp.layout` is for the signal table, this module is the only place where a metric is
given a unit or a name a reader sees.  ``metrics.json``, the sweep and study tables keep the SI
value under the key; everything a person reads (the CLI summary, the terminal tables, the figures,
the reports, ``study.md``) multiplies by :attr:`Metric.scale` and writes :attr:`Metric.shown`.
The study schemas take the rankable keys from here, the campaign tables their column order, the
review code what it draws first, the manual its metrics reference (docs/runs.md).

Imports nothing of nfexp (the bottom of the import graph).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Metric:
    """One metric.

    ``unit``: SI unit of the stored value; ``shown``: the display unit, ``scale`` the factor from
    the stored value to it; ``name``: the short display name (figures, terminal tables); ``title``:
    the long one (the ratio tables of ``study.md``), ``{window}`` standing for the last window [s];
    ``source``: who writes it: ``signals`` (:mod:`nfexp.runs.metrics`, from the signal table
    alone), ``run`` (the run folder, from the simulation), ``study`` (a study's table);
    ``rank``: a sweep may rank by it and a tuning minimise it or bound it; ``needs``: the
    signal-table columns a ``signals`` metric is computed from (a signal never recorded - no finite
    sample in the whole table, such as an output a co-simulated third-party plant does not map -
    makes it null, with that reason, rather than a number made of nothing).
    """

    key: str
    unit: str
    shown: str
    scale: float
    name: str
    title: str
    description: str
    source: str = "signals"
    rank: bool = False
    needs: tuple[str, ...] = ()


#: the run's real-time factor and a study table's copy of the kernel wall time: the keys other
#: modules write by name (records, result rows), spelled here only
REALTIME_FACTOR = "realtime_factor"
KERNEL_WALL = "kernel_wall_s"


_M = Metric
#: every metric, in the order of a study table's columns
METRICS: tuple[Metric, ...] = (
    _M("e_rms", "rad", "mrad", 1e3, "e RMS", "e RMS",
       "motion error e = theta_d - theta over the whole run (theta_d is the controller's: its inverse "
       "kinematics, with its nominal geometry)", rank=True, needs=("e",)),
    _M("e_max", "rad", "mrad", 1e3, "e max", "e max", "max |e| over the whole run", rank=True, needs=("e",)),
    _M("e_rms_last", "rad", "mrad", 1e3, "e RMS last", "e RMS, last {window} s",
       "RMS of e over the last metrics.last_window seconds", rank=True, needs=("e",)),
    _M("e_max_last", "rad", "mrad", 1e3, "e max last", "e max, last {window} s",
       "max |e| over the last window", rank=True, needs=("e",)),
    _M("tip_err_rms_last", "rad", "mrad", 1e3, "tip err RMS last", "tip error RMS, last {window} s",
       "RMS of the true tip error phi_d - phi (the tip's polar angle against the reference) over the "
       "last window; equals e when the controller's model is the plant's, shows a calibration error "
       "when it is not", rank=True, needs=("phi", "phi_d")),
    _M("tip_err_max_last", "rad", "mrad", 1e3, "tip err max last", "tip error max, last {window} s",
       "max |phi_d - phi| over the last window", rank=True, needs=("phi", "phi_d")),
    _M("force_err_rms_pct", "%", "%", 1.0, "force err RMS", "force error RMS",
       "100 rms(lam_d - lam) / rms(lam_d) for t >= metrics.force_from", rank=True, needs=("lam_err", "lam_d")),
    _M("force_err_max_pct", "%", "%", 1.0, "force err max", "force error max",
       "100 max|lam_d - lam| / max|lam_d| for t >= metrics.force_from", rank=True, needs=("lam_err", "lam_d")),
    _M("h_max", "m^2", "m^2", 1.0, "h max", "h max", "max |h(q)|, the constraint drift", rank=True, needs=("h",)),
    _M("effort_rms", "N m", "N m", 1.0, "effort RMS", "effort RMS", "RMS of ||u||", rank=True, needs=("u1", "u2")),
    _M("contact_time_s", "s", "s", 1.0, "contact time", "time in contact",
       "time the surface pushed (column contact = 1: lam > 0)", rank=True, needs=("contact",)),
    _M("contact_losses", "", "", 1.0, "contact losses", "contact losses",
       "times contact was lost (contact 1 -> 0)", rank=True, needs=("contact",)),
    _M("lam_peak", "N/m", "N/m", 1.0, "lam peak", "peak contact force",
       "the largest contact force lam (the impact peak)", rank=True, needs=("lam",)),
    _M("penetration_max", "m", "m", 1.0, "penetration max", "penetration max",
       "the deepest penetration R - |tip| (compliant contact; rigid: the drift)", rank=True, needs=("penetration",)),
    _M("sim_s", "s", "s", 1.0, "simulated", "simulated time", "simulated time reached"),
    _M("samples", "", "", 1.0, "samples", "samples", "rows of the signal table"),
    _M("steps", "", "", 1.0, "steps", "steps", "simulation steps run", source="run"),
    _M(REALTIME_FACTOR, "", "x", 1.0, "real-time factor", "real-time factor",
       "simulated time / kernel wall time", source="run"),
    _M("wall_s", "s", "s", 1.0, "wall", "wall time",
       "kernel wall time, compile excluded (in a study table: the whole run's)", source="run"),
    _M(KERNEL_WALL, "s", "s", 1.0, "kernel wall", "kernel wall time",
       "a study table's copy of the run's kernel wall time", source="study"),
    _M("objective", "", "", 1.0, "objective", "objective",
       "a tuning trial's weighted sum of its metrics", source="study"),
)
del _M

#: key -> Metric
BY_KEY: dict[str, Metric] = {m.key: m for m in METRICS}
#: the keys :mod:`nfexp.runs.metrics` writes (from the signal table alone)
SIGNAL_METRICS = tuple(m.key for m in METRICS if m.source == "signals")
#: the keys a run's ``metrics.json`` holds
RUN_METRICS = tuple(m.key for m in METRICS if m.source in ("signals", "run"))
#: the metrics a sweep can rank by or a tuning minimise or bound
RANKABLE = tuple(m.key for m in METRICS if m.rank)
#: the metric columns of a study table in their order (the run's wall_s there is the whole run's)
TABLE_ORDER = tuple(k for k in RUN_METRICS if k != "wall_s")
#: the metric a sweep ranks by unless it says otherwise
DEFAULT_RANK = "force_err_rms_pct"
#: the metrics a sweep shows by default: the force error, the real tip's error, the effort
SWEEP_DEFAULT = ("force_err_rms_pct", "tip_err_rms_last", "effort_rms")
#: the metrics of a disturbance study's ratio tables and figure (those of ``study.md``)
STUDY_DEFAULT = ("e_rms_last", "tip_err_rms_last", "force_err_rms_pct", "force_err_max_pct")
#: the metrics drawn first for sweeps and studies, in this order, when present
DRAWN_FIRST = ("e_rms", "e_rms_last", "e_max", "tip_err_rms_last", "force_err_rms_pct",
               "force_err_max_pct", "effort_rms", "h_max")
#: the rows of ``nfexp run``'s summary
SUMMARY = ("e_rms", "e_max", "e_rms_last", "e_max_last", "force_err_rms_pct", "force_err_max_pct",
           "h_max", "effort_rms", "sim_s", "wall_s", REALTIME_FACTOR)

def _of(m: str) -> Metric:
    """The declared metric, or a plain one named by its key (a metric a run wrote that is not ours)."""
    return BY_KEY.get(m) or Metric(m, "", "", 1.0, m, m, "")


def metric_scale(m: str) -> float:
    """Factor from the stored (SI) value of metric ``m`` to its display unit."""
    return _of(m).scale


def metric_unit(m: str) -> str:
    """The display unit of metric ``m`` (``mrad``)."""
    return _of(m).shown


def si_unit(m: str) -> str:
    """The SI unit of metric ``m``'s stored value (``rad``)."""
    return _of(m).unit


def metric_label(m: str, last_window: float | None = None) -> str:
    """``force err RMS [%]``; ``e RMS last 2 s [mrad]`` when the window is known."""
    d = _of(m)
    name = d.name
    if last_window is not None and name.endswith(" last"):
        name = f"{name} {last_window:g} s"
    return f"{name} [{d.shown}]" if d.shown else name


def metric_title(m: str, last_window: float = 2.0) -> str:
    """The long name with its display unit: ``e RMS, last 2 s [mrad]``, ``force error RMS [%]``."""
    d = _of(m)
    title = d.title.format(window=f"{last_window:g}")
    return f"{title} [{d.shown}]" if d.shown else title


def metrics_markdown() -> str:
    """The manual's metrics reference (docs/runs.md): one row per metric."""
    lines = ["| metric | stored in | shown in | written by | meaning |", "|---|---|---|---|---|"]
    who = {"signals": "the signal table (`nfexp.runs.metrics`)", "run": "the run", "study": "a study's table"}
    for m in METRICS:
        desc = m.description.replace("|", "\\|")
        lines.append(f"| `{m.key}` | {m.unit or '-'} | {m.shown or '-'} | {who[m.source]} | "
                     f"{desc}{' (rankable)' if m.rank else ''} |")
    return "\n".join(lines) + "\n"
