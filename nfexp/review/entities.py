"""Where every column of a run folder goes in a Rerun recording (the entity tree).

Names, units and descriptions come from :mod:`nfexp.layout`: the signal table's columns
(:data:`~nfexp.layout.SIGNAL_TABLE`, :func:`~nfexp.layout.signal_names`) and the rule-base table's
(:func:`~nfexp.layout.rulebase_names`, in the blocks of :data:`~nfexp.layout.RULE_STATE`).  This
module only says which *group* (first path component) a quantity belongs to; a column it does not
place still goes into the recording, under ``/other/``.

Tree::

    /joint/q1 ... /joint/ddtheta_d, /joint/v, /joint/dv     joint-space motion and references
    /error/e, /error/de, /error/s                           motion errors (eq. 3.1)
    /force/lam, lam_meas, lam_d, lam_err, F_tip             contact force
    /control/u1 ... /control/ur2                            the parts of u (eq. 3.5)
    /disturbance/tau_d1, tau_d2
    /tip/x, y, phi, phi_d, h                                the tip and the constraint residual
    /nf/W_norm, /nf/E1, /nf/E2                              the rule base as a whole, learning signal
    /nf/g<k>/ghat, /nf/g<k>/g                               subsystem k's output and the true g_k
    /nf/g<k>/W, c1, c2, r1, r2                              its weights, centres, widths (one series a rule)
    /nf/g<k>/mf/x1, /nf/g<k>/mf/x2                          its membership functions as curves
    /nf/a_hat                                               the regressor law's estimate a_hat1..7
                                                            (instead of the rule base it does not use)
    /display/R_dphi_d, /display/e, /display/de              as the paper's figures plot them: R dphi_d
                                                            [m/s] (Fig. 4a), e [mrad], de [mrad/s] (6a)
    /arm/plane/...                                          the arm as it moves (links, joints, circle,
                                                            desired and actual tip, contact force)
    /run                                                    a text summary (name, status, metrics)
"""
from __future__ import annotations

import re

from ..layout import GHAT_DOC, G_TRUE_DOC, RULE_STATE, SIGNAL_TABLE

#: group of each signal-table quantity (checked against the layout by the tests: every column of
#: SIGNAL_TABLE except t is placed exactly once)
GROUPS: dict[str, str] = {}
for _group, _names in (
        ("joint", "q1 q2 dq1 dq2 ddq1 ddq2 theta dtheta theta_d dtheta_d ddtheta_d v dv"),
        ("error", "e de s"),
        ("force", "lam lam_meas lam_d lam_err F_tip penetration contact phase"),
        ("control", "u1 u2 uc1 uc2 upd1 upd2 uf1 uf2 ur1 ur2"),
        ("disturbance", "tau_d1 tau_d2"),
        ("tip", "x y phi phi_d h"),
        ("nf", "W_norm E1 E2")):
    for _n in _names.split():
        GROUPS[_n] = _group

TIMELINE = "t"
APP_ID = "nfexp"
#: the regressor law's estimate (the first seven W columns of the rule-base table)
A_HAT = "/nf/a_hat"


def signal_entity(column: str) -> str:
    """Entity path of a signal-table column."""
    m = re.fullmatch(r"(ghat|g)_(\d+)", column)
    if m:
        return f"/nf/g{m.group(2)}/{m.group(1)}"
    return f"/{GROUPS.get(column, 'other')}/{column}"


def signal_unit(column: str) -> tuple[str, str]:
    """(unit, description) of a signal-table column, from the layout."""
    if column in SIGNAL_TABLE:
        v = SIGNAL_TABLE[column]
        return v.unit, v.description
    if column.startswith("ghat_"):
        return GHAT_DOC
    if re.fullmatch(r"g_\d+", column):
        return G_TRUE_DOC
    return "", ""


def signal_label(column: str) -> str:
    """Series name shown in a plot legend: ``name [unit]``."""
    unit, _ = signal_unit(column)
    return f"{column} [{unit}]" if unit else column


def rule_entity(k: int, block: str) -> str:
    """Entity of subsystem k's (1-based) rule-base block (a RULE_STATE name: W, c1, c2, r1, r2)."""
    assert block in RULE_STATE.names
    return f"/nf/g{k}/{block}"


def rule_columns(k: int, n_rules: int, block: str) -> list[str]:
    """The rule-base table's columns of subsystem k's block, rule 1..n (as :func:`nfexp.layout.rulebase_names`)."""
    pat = {"W": "W_{k}_{j}", "c1": "c_{k}_{j}_1", "c2": "c_{k}_{j}_2", "r1": "r_{k}_{j}_1", "r2": "r_{k}_{j}_2"}[block]
    return [pat.format(k=k, j=j) for j in range(1, n_rules + 1)]


def mf_entity(k: int, i: int) -> str:
    """Entity of subsystem k's membership functions on input i (1 or 2)."""
    return f"/nf/g{k}/mf/x{i}"


ARM = "/arm"
PLANE = "/arm/plane"           # carries the display transform (y up); the data below it is in metres
ARM_ENTITIES = {
    "constraint": f"{PLANE}/constraint",
    "path": f"{PLANE}/tip_path",
    "links": f"{PLANE}/links",
    "joints": f"{PLANE}/joints",
    "tip": f"{PLANE}/tip",
    "tip_desired": f"{PLANE}/tip_desired",
    "force": f"{PLANE}/force",
}
SUMMARY = "/run"

#: the display entities (the panels' quantities in the figures' units, besides the SI columns):
#: name -> entity; ``R_dphi_d`` is the tip's desired speed R dphi_d = R dtheta_d (theta - phi is
#: constant on the constraint, eq. 2.7), the rest the signal columns scaled to their display unit
DISPLAY = {"R_dphi_d": "/display/R_dphi_d", "e": "/display/e", "de": "/display/de"}
