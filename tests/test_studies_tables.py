"""The terminal tables of sweeps and tuning studies: display units named in the headers, short
names, the rank metric first and sorted, feasible trials first with the limit an infeasible one broke."""
from __future__ import annotations

import math

import pandas as pd

from nfexp.studies.tables import best_table, broken_limit, rich_table


def _sweep_table():
    return pd.DataFrame({"controller.gains.K_F": [0.5, 1.0, 2.0], "plant.m2": [0.8, 0.8, 0.9],
                         "force_err_rms_pct": [3.0, 1.0, math.nan], "tip_err_rms_last": [2e-3, 1e-3, 4e-3],
                         "effort_rms": [3.1, 3.0, 3.2], "e_max": [7e-3, 8e-3, 9e-3],
                         "status": ["ok", "ok", "diverged"], "run_id": ["a" * 16, "b" * 16, "c" * 16]})


def test_sweep_table_rank_first_sorted_display_units():
    header, rows, right = best_table(_sweep_table(), "force_err_rms_pct", ["controller.gains.K_F", "plant.m2"], 10)
    assert header == ["force err RMS [%]", "K_F", "m2", "tip err RMS last [mrad]", "effort RMS [N m]", "status", "run id"]
    assert [r[0] for r in rows] == ["1", "3", "-"]                  # sorted, the missing value last
    assert [r[3] for r in rows] == ["1", "2", "4"]                  # rad shown in mrad
    assert rows[0][-1] == "b" * 16 and 0 in right and header.index("status") not in right
    header, rows, _ = best_table(_sweep_table(), "e_max", ["controller.gains.K_F"], 2, metrics=["e_max", "effort_rms"])
    assert header[:3] == ["e max [mrad]", "K_F", "effort RMS [N m]"] and [r[0] for r in rows] == ["7", "8"]


def test_tuning_table_feasible_first_with_the_broken_limit():
    t = pd.DataFrame({"trial": [0, 1, 2, 3], "controller.gains.K_F": [1.0, 0.5, 0.2, 0.1],
                      "objective": [0.5, 2.0, 1.0, None], "feasible": [False, True, True, False],
                      "force_err_rms_pct": [0.5, 2.0, 1.0, None], "e_rms_last": [9e-3, 1e-3, 2e-3, None],
                      "status": ["ok", "ok", "ok", "diverged"], "run_id": ["a", "b", "c", "d"]})
    info = {"objective": {"force_err_rms_pct": 1.0}, "limits": {"e_rms_last": 0.005}, "require_ok": True}
    header, rows, _ = best_table(t, "objective", ["controller.gains.K_F"], 10, info=info)
    assert header[:5] == ["trial", "objective", "feasible", "broke", "K_F"]
    assert "force err RMS [%]" not in header                          # it is the objective
    assert [r[0] for r in rows] == ["2", "1", "0", "3"]               # feasible by objective, then the rest
    assert [r[2] for r in rows] == ["yes", "yes", "no", "no"]
    assert rows[2][3] == "e_rms_last > 0.005" and rows[3][3] == "status diverged"
    assert broken_limit({"feasible": True}, info) == ""


def test_rich_tables_keep_units_in_brackets():
    from rich.console import Console

    con = Console(width=200, record=True)
    con.print(rich_table("tip error RMS [mrad] (ratio to pd)", ["scenario", "pd [mrad]"], [["none", "21.5 [failed]"]]))
    text = con.export_text()
    assert "tip error RMS [mrad]" in text and "pd [mrad]" in text and "[failed]" in text
