"""Axes to points: the runs of a sweep as (swept values, overrides), before any config is built.

Each axis expands to a list of *positions*; a position is a list of (column, paths, value).  The
sweep is the cartesian product of the axes' positions, the last axis fastest (as
``itertools.product``).  Random samples and repeat seeds come from :class:`numpy.random.SeedSequence`:

* a random parameter's samples depend only on the axis seed and the parameter's path (its stream is
  ``SeedSequence([seed, crc32(path)])``), so reordering or adding parameters changes no other's;
* repeat i's seed is the first 32-bit word of ``SeedSequence(base seed).spawn(n)[i]`` (its spawn
  key is ``(i,)``: adding repeats keeps the seeds of the first ones).
"""
from __future__ import annotations

import itertools
import json
import math
import zlib
from dataclasses import dataclass, field

import numpy as np

from ..config.errors import ConfigProblem, MISSING
from .schemas import MAX_RUNS, GridAxis, RandomAxis, RepeatsAxis, ZipAxis, values_expression


@dataclass
class Column:
    """One column of the summary: its name, the config paths it sets, the axis it comes from."""

    name: str
    paths: list[str]
    kind: str                     # grid | zip | random | repeats
    axis: int                     # index of the axis in the file
    values: list = field(default_factory=list)
    seeds: list = field(default_factory=list)    # repeats: the seed of each repeat


@dataclass
class Point:
    """One run before its config is built: the swept values (column -> value) and the overrides."""

    index: int
    labels: dict
    sets: list[str]
    blames: dict = field(default_factory=dict)   # where this point's overrides come from (path -> Blame)
    at: dict = field(default_factory=dict)       # column index -> the index of its value in the column


def set_item(path: str, value) -> str:
    """``path=value`` with the value written so that the --set parser reads it back exactly (JSON is
    YAML flow; floats keep every digit)."""
    return f"{path}={json.dumps(value, allow_nan=True)}"


def _values(ax, where: str, problems: list, line) -> list:
    v = ax.values
    if isinstance(v, str):
        try:
            v = values_expression(v)
        except ValueError as ex:
            problems.append(ConfigProblem(f"{where}.values", ax.values, str(ex), line))
            return []
    if not v:
        problems.append(ConfigProblem(f"{where}.values", v, "empty: an axis needs at least one value", line))
    return list(v)


def repeat_seeds(base_seed: int, n: int) -> list[int]:
    """Seeds of n repeats: the first 32-bit word of each child of ``SeedSequence(base_seed)``."""
    children = np.random.SeedSequence(int(base_seed)).spawn(int(n))
    return [int(c.generate_state(1, np.uint32)[0]) for c in children]


def random_samples(p, n: int, seed: int) -> list:
    """n samples of a random parameter (uniform or log-uniform on [low, high]; integers rounded)."""
    stream = np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(p.paths[0].encode())]))
    u = stream.random(n)
    if p.scale == "log":
        lo, hi = math.log(p.low), math.log(p.high)
        x = np.exp(lo + (hi - lo) * u)
    else:
        x = p.low + (p.high - p.low) * u
    if p.integer:
        lo, hi = math.ceil(p.low), math.floor(p.high)
        return [int(min(hi, max(lo, round(float(v))))) for v in x]
    return [float(v) for v in x]


def expand(axes: list, base_seed: int, where: str = "axes", line_at=None) -> tuple[list[Column], list[Point], list[ConfigProblem]]:
    """Columns and points of the axes, and every problem (empty axes, zip lengths, repeated
    column names, too many runs).  ``line_at(loc)`` gives the file line of a location such as
    ``("axes", 0, "values")`` (for the messages)."""
    line_at = line_at or (lambda loc: None)

    def lines(i, *rest):
        return line_at(("axes", i) + rest)
    problems: list[ConfigProblem] = []
    columns: list[Column] = []
    positions: list[list] = []             # per axis: list of [(column index, value), ...]
    for i, ax in enumerate(axes):
        at = f"{where}[{i}]"
        line = lines(i)
        if isinstance(ax, GridAxis):
            vals = _values(ax, at, problems, lines(i, "values"))
            columns.append(Column(ax.column, ax.paths, "grid", i, vals))
            c = len(columns) - 1
            positions.append([[(c, k)] for k in range(len(vals))])
        elif isinstance(ax, ZipAxis):
            lists, cols = [], []
            for j, m in enumerate(ax.axes):
                vals = _values(m, f"{at}.axes[{j}]", problems, lines(i, "axes", j, "values"))
                columns.append(Column(m.column, m.paths, "zip", i, vals))
                cols.append(len(columns) - 1)
                lists.append(vals)
            if len({len(v) for v in lists}) > 1:
                problems.append(ConfigProblem(f"{at}.axes", MISSING, "zip members need the same number of values "
                                              f"(got {', '.join(str(len(v)) for v in lists)})", line))
                lists = []
            n = len(lists[0]) if lists else 0
            positions.append([[(c, r) for c in cols] for r in range(n)])
        elif isinstance(ax, RandomAxis):
            seed = base_seed if ax.seed is None else ax.seed
            cols = []
            for p in ax.params:
                columns.append(Column(p.column, p.paths, "random", i, random_samples(p, ax.n, seed)))
                cols.append(len(columns) - 1)
            positions.append([[(c, r) for c in cols] for r in range(ax.n)])
        elif isinstance(ax, RepeatsAxis):
            seeds = repeat_seeds(base_seed, ax.n)
            columns.append(Column("repeat", ["seed"], "repeats", i, list(range(ax.n)), seeds))
            c = len(columns) - 1
            positions.append([[(c, r)] for r in range(ax.n)])
    seen_names: dict[str, Column] = {}
    for col in columns:            # (a path set twice is reported by the caller, with the fixed overrides)
        other = seen_names.get(col.name)
        if other is not None and not set(other.paths) & set(col.paths):
            problems.append(ConfigProblem(f"{where}[{col.axis}]", col.name, f"the column name is also used by "
                                          f"{where}[{other.axis}]: give one a name", lines(col.axis)))
        seen_names.setdefault(col.name, col)
    n_runs = math.prod(len(p) for p in positions) if positions else 0
    if n_runs > MAX_RUNS:
        problems.append(ConfigProblem(where, MISSING, f"the axes make {n_runs:,} runs (more than {MAX_RUNS:,})",
                                      line_at((where,))))
    if problems:
        return columns, [], problems
    points = []
    for k, combo in enumerate(itertools.product(*positions)):
        labels, sets, at = {}, [], {}
        for pos in combo:
            for c, r in pos:
                col = columns[c]
                labels[col.name] = col.values[r]
                at[c] = r
                if col.kind == "repeats":
                    sets.append(set_item("seed", col.seeds[r]))
                else:
                    sets += [set_item(p, col.values[r]) for p in col.paths]
        points.append(Point(k, labels, sets, at=at))
    return columns, points, problems
