"""The metrics are declared once (nfexp/metricdefs.py): what runs/metrics.py writes is declared and
what is declared is written, and no other module spells a metric's unit, scale or display name."""
from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from nfexp import metricdefs as md
from nfexp.layout import SIGNAL_TABLE

PKG = Path(__file__).resolve().parents[1] / "nfexp"


def _table(n: int = 400, dt: float = 0.01) -> pd.DataFrame:
    """A signal table with every column, lam_d not zero (so every metric is defined)."""
    rng = np.random.default_rng(3)
    cols = [v.name for v in SIGNAL_TABLE.vars]
    df = pd.DataFrame(rng.normal(size=(n, len(cols))), columns=cols)
    df["t"] = np.arange(n) * dt
    df["lam_d"] = 5.0 + df["lam_d"]
    return df


def test_every_metric_written_is_declared_and_every_declared_one_written():
    from nfexp.runs.metrics import compute_metrics

    m = compute_metrics(_table())
    assert "nulls" not in m                                    # every one defined on this table
    assert set(m) == set(md.SIGNAL_METRICS)
    assert all(m[k] is not None and math.isfinite(m[k]) for k in m)


def test_the_run_metrics_are_added_once_for_every_run():
    """add_run_metrics adds exactly the declared ``run`` metrics (the real-time factor is the
    simulated time over the kernel wall time, none without a wall time); the run folder and a
    study's lean run both call it and add none of their own."""
    from nfexp.runs.metrics import add_run_metrics

    m = add_run_metrics({"sim_s": 3.0}, 0.5, 7)
    added = set(m) - {"sim_s"}
    assert added == {k.key for k in md.METRICS if k.source == "run"}
    assert set(md.RUN_METRICS) == set(md.SIGNAL_METRICS) | added
    assert m[md.REALTIME_FACTOR] == 6.0 and m["wall_s"] == 0.5 and m["steps"] == 7
    assert add_run_metrics({"sim_s": 3.0}, 0.0, 0)[md.REALTIME_FACTOR] is None
    for mod in ("runs/folder.py", "studies/worker.py"):
        tree = ast.parse((PKG / mod).read_text())
        called = [n for n in ast.walk(tree)
                  if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "add_run_metrics"]
        updates = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
                   and n.func.attr == "update" and getattr(n.func.value, "id", None) == "metrics"]
        assert called and not updates, mod


def test_a_signal_never_recorded_nulls_the_metrics_that_need_it():
    """Each signal the declarations name, all NaN in an otherwise good table: exactly the metrics
    that declare it (Metric.needs) are null as 'not recorded', and nothing else is null (a metric
    that reads the signal but does not declare it would be null as non-finite)."""
    from nfexp.runs.metrics import compute_metrics

    signals = sorted({s for m in md.METRICS for s in m.needs})
    assert set(signals) <= set(SIGNAL_TABLE.names)
    for s in signals:
        df = _table()
        df[s] = np.nan
        nulls = compute_metrics(df).get("nulls", {})
        want = {m.key for m in md.METRICS if s in m.needs}
        assert set(nulls) == want, (s, nulls)
        assert all(f"{s}" in why and "not recorded" in why for why in nulls.values()), (s, nulls)


def test_the_two_bookkeeping_names_are_spelled_once():
    """realtime_factor and kernel_wall_s appear as strings in metricdefs.py only (the other modules
    import REALTIME_FACTOR, KERNEL_WALL)."""
    bad = []
    for p in sorted(PKG.rglob("*.py")):
        if p.name == "metricdefs.py":
            continue
        for n in ast.walk(ast.parse(p.read_text())):
            if isinstance(n, ast.Constant) and n.value in (md.REALTIME_FACTOR, md.KERNEL_WALL):
                bad.append(f"{p.relative_to(PKG.parent)}:{n.lineno}")
            if isinstance(n, ast.keyword) and n.arg in (md.REALTIME_FACTOR, md.KERNEL_WALL):
                bad.append(f"{p.relative_to(PKG.parent)}:{n.value.lineno} (keyword)")
    assert not bad, bad


def test_the_declarations_are_consistent():
    keys = [m.key for m in md.METRICS]
    assert len(keys) == len(set(keys))
    for sel in (md.SIGNAL_METRICS, md.RANKABLE, md.TABLE_ORDER, md.SWEEP_DEFAULT, md.STUDY_DEFAULT,
                md.DRAWN_FIRST, md.SUMMARY, (md.DEFAULT_RANK,)):
        assert set(sel) <= set(keys), sel
    assert md.DEFAULT_RANK in md.RANKABLE and set(md.SWEEP_DEFAULT) <= set(md.RANKABLE)
    for m in md.METRICS:
        assert m.source in ("signals", "run", "study") and m.description
        # the display unit is the SI unit scaled: rad -> mrad by 1e3, anything else unscaled
        if m.unit == "rad":
            assert (m.shown, m.scale) == ("mrad", 1e3)
        else:
            assert m.scale == 1.0


def test_the_readers_take_the_declaration():
    """The study schemas, the campaign tables, the review code, the disturbance study and the CLI
    summary read these names (the same objects, not copies that could drift)."""
    from nfexp.review import folders
    from nfexp.runs import display
    from nfexp.studies import disturb, frames, schemas as spec
    from nfexp.studies.schemas import SweepSpec

    assert spec.METRICS == md.RANKABLE
    assert frames.METRIC_ORDER == md.TABLE_ORDER
    assert folders.MAIN_METRICS == md.DRAWN_FIRST
    assert folders.METRIC_UNITS == {m.key: m.unit for m in md.METRICS}
    assert display.metric_label is md.metric_label and display.SWEEP_DEFAULT is md.SWEEP_DEFAULT
    assert [k for k, _, _ in disturb.TABLE_METRICS] == list(md.STUDY_DEFAULT)
    assert SweepSpec.model_fields["rank"].default == md.DEFAULT_RANK


def test_labels():
    assert md.metric_label("tip_err_rms_last") == "tip err RMS last [mrad]"
    assert md.metric_label("e_rms_last", 2.5) == "e RMS last 2.5 s [mrad]"
    assert md.metric_title("e_rms_last") == "e RMS, last 2 s [mrad]"
    assert md.metric_title("force_err_rms_pct") == "force error RMS [%]"
    assert md.metric_label("not_ours") == "not_ours" and md.metric_scale("not_ours") == 1.0


# ---------------------------------------------------------------- nobody else spells them

UNITS = {m.shown for m in md.METRICS if m.shown} | {m.unit for m in md.METRICS if m.unit}
#: the display names of the measured metrics (those of the bookkeeping ones, "wall time", are ordinary words)
NAMES = sorted({s for m in md.METRICS if m.rank for s in (m.name, m.title.split(",")[0])})


def _spelled(tree: ast.AST) -> list[str]:
    """Where a module pairs a metric key with a unit or a scale (a tuple, list or dict entry), or
    writes a metric's display name in a string that is not a docstring."""
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and n.body
            and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    keys = set(md.BY_KEY)

    def const(n):
        return n.value if isinstance(n, ast.Constant) else None

    out = []
    for n in ast.walk(tree):
        groups = []
        if isinstance(n, (ast.Tuple, ast.List)):
            groups.append(n.elts)
        elif isinstance(n, ast.Dict):
            for k, v in zip(n.keys, n.values):
                groups.append([k] + (list(v.elts) if isinstance(v, (ast.Tuple, ast.List)) else [v]))
        for g in groups:
            vals = [const(e) for e in g if e is not None]
            named = [v for v in vals if isinstance(v, str) and v in keys]
            if named and any(isinstance(v, str) and v in UNITS for v in vals):
                out.append(f"line {n.lineno}: {named[0]} paired with a unit")
            if named and any(isinstance(v, float) and v == 1e3 for v in vals):
                out.append(f"line {n.lineno}: {named[0]} paired with a scale")
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs:
            hit = [s for s in NAMES if s in n.value]
            if hit:
                out.append(f"line {n.lineno}: display name {hit[0]!r} in {n.value!r}")
    return out


def test_no_module_but_the_declaration_spells_a_unit_or_display_name():
    bad = []
    for p in sorted(PKG.rglob("*.py")):
        if p.name == "metricdefs.py":
            continue
        bad += [f"{p.relative_to(PKG.parent)}: {w}" for w in _spelled(ast.parse(p.read_text()))]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("src", [
    'rows = [("e_rms", 1e3, "mrad")]',
    'U = {"e_max": "rad"}',
    'T = (("force_err_rms_pct", "force error RMS [%]", 1.0),)',
    'def f():\n    """doc"""\n    return "tip err RMS last [mrad]"',
])
def test_the_check_sees_a_spelling(src):
    """The scan above is not blind: each way the code base used to spell a metric is reported."""
    assert _spelled(ast.parse(src))
