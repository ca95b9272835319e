"""The default viewer layout embedded in every recording, laid out like the paper's Figs. 4-6.

Left: the arm on the constraint (links, joints, circle, desired and actual tip, contact force) and,
in tabs, each subsystem's membership functions as they move.  Right, three rows:

* Fig. 4 and 6e-f: the tip's desired speed R dphi_d [m/s], desired force, desired and realised
  force, force error [N/m];
* Fig. 5: total, compensatory, PD and force control [N m];
* Fig. 6a-d: the motion error e [mrad] above its rate de [mrad/s], weights, widths, centres.

The panels plot what the paper's figures plot, in the figures' units (the ``/display/`` entities
of :mod:`nfexp.review.entities`).
"""
from __future__ import annotations

import functools
import inspect

import rerun.blueprint as rrb

from .entities import A_HAT, ARM, DISPLAY, SUMMARY, TIMELINE, rule_entity, signal_entity


#: the time axes run this fraction of the run past its end, so that the viewer's last tick label
#: (centred on its tick, e.g. "+10s" at the end of a 10 s run) is not cut off by the plot's edge
TIME_MARGIN = 0.08


def _ts_view(name: str, columns, extra=(), legend: bool = True, t_end: float | None = None) -> rrb.TimeSeriesView:
    kw = {}
    if t_end is not None and t_end > 0:
        kw["axis_x"] = rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
                                                             end=rrb.TimeRangeBoundary.absolute(
                                                                 seconds=(1.0 + TIME_MARGIN) * float(t_end))))
    return rrb.TimeSeriesView(origin="/", contents=[signal_entity(c) for c in columns] + list(extra), name=name,
                              plot_legend=rrb.PlotLegend(visible=legend), **kw)


def default_blueprint(n_sub: int, n_rule_sub: int, arm_bounds: float, estimate: bool = False,
                      t_end: float | None = None) -> rrb.Blueprint:
    """The layout for a run with ``n_sub`` subsystem outputs and ``n_rule_sub`` learning subsystems;
    ``arm_bounds`` [m] is the half-width of the arm view (the reach l1 + l2, with a margin);
    ``estimate``: a regressor-law run, whose learning panel (6b) shows a_hat instead of weights;
    ``t_end`` [s], the last sample's time, sets the time axes (with :data:`TIME_MARGIN`)."""
    subs = range(1, n_rule_sub + 1)
    _ts = functools.partial(_ts_view, t_end=t_end)
    fig4 = rrb.Horizontal(
        _ts("4a desired velocity", [], [DISPLAY["R_dphi_d"]]),
        _ts("4c desired force", ["lam_d"]),
        _ts("6e desired and realised force", ["lam_d", "lam"]),
        _ts("6f force error", ["lam_err"]), name="Fig. 4 and 6e-f")
    fig5 = rrb.Horizontal(
        _ts("5a total control", ["u1", "u2"]),
        _ts("5b compensatory control", ["uc1", "uc2"]),
        _ts("5c PD control", ["upd1", "upd2"]),
        _ts("5d force control", ["uf1", "uf2"]), name="Fig. 5")
    fig6 = rrb.Horizontal(
        rrb.Vertical(_ts("6a motion error", [], [DISPLAY["e"]]), _ts("6a motion error rate", [], [DISPLAY["de"]]),
                     name="6a"),
        _ts("6b estimate a_hat", [], [A_HAT], legend=True) if estimate else
        _ts("6b weights", [], [rule_entity(k, "W") for k in subs] or [signal_entity("W_norm")], legend=False),
        _ts("6c widths", [], [rule_entity(k, b) for k in subs for b in ("r1", "r2")], legend=False),
        _ts("6d centres", [], [rule_entity(k, b) for k in subs for b in ("c1", "c2")], legend=False),
        name="Fig. 6a-d")
    b = float(arm_bounds)
    arm = rrb.Spatial2DView(origin=ARM, name="arm on the constraint: tip (blue), desired (green), force (red)",
                            visual_bounds=rrb.VisualBounds2D(x_range=[-b, b], y_range=[-b, b]))
    left = [arm]
    if n_rule_sub:
        left.append(rrb.Tabs(*[rrb.Spatial2DView(origin=f"/nf/g{k}/mf", name=f"membership functions, subsystem {k}",
                                                 visual_bounds=rrb.VisualBounds2D(x_range=[-0.1, 2.4],
                                                                                  y_range=[-1.15, 0.15]))
                               for k in subs]))
    left.append(rrb.TextDocumentView(origin=SUMMARY, name="run"))
    shares = [3, 2, 1.3] if n_rule_sub else [3, 1.3]
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*left, row_shares=shares), rrb.Vertical(fig4, fig5, fig6), column_shares=[1, 2.6]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        time_panel(state="collapsed", timeline=TIMELINE),
        collapse_panels=False,
    )


def time_panel(**kw) -> rrb.TimePanel:
    """The time panel, following the data where the SDK still lets a blueprint say so (rerun-sdk
    0.45 removed ``play_state`` from :class:`rrb.TimePanel`; the viewer then starts at the end of a
    file it opens, which shows the same)."""
    if "play_state" in inspect.signature(rrb.TimePanel.__init__).parameters:
        kw["play_state"] = "following"
    return rrb.TimePanel(**kw)
