"""Sweeps: a base experiment, fixed overrides and axes; every run built, validated and identified first.

:func:`load_sweep` reads a sweep file (:class:`nfexp.studies.schemas.SweepSpec`) or the quick form
(a base experiment and ``-p PATH=VALUES`` grid axes), expands the axes and builds every run
(:func:`nfexp.studies.plan.build_runs`); any problem is a :class:`nfexp.config.ConfigError` with one
located line each, before anything is written.  :func:`run_sweep` runs it into its folder
(``summary.parquet``, ``sweep.json``, ``plan.json``, ``runs/``) and :func:`status` reads one.

The definition stored in ``sweep.json`` (the base experiment's text, the fixed overrides, the axes)
is enough to resume a sweep (``--resume DIR``) even if the files it came from changed or moved.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from ..config.errors import ConfigError, ConfigProblem, MISSING
from ..config.yamlread import Surprise, parse_value
from ..metricdefs import DEFAULT_RANK
from .expand import Column, expand
from .plan import Base, Blame, Note, RunSpec, build_runs, check_overlaps, line_of, parse_set_key, read_spec
from .schemas import DEFAULT_DECIMATE_HZ, DEFAULT_KEEP, MAX_RUNS, PATH_RE, GridAxis, RepeatsAxis, SweepSpec, split_values, values_expression


@dataclass
class Sweep:
    name: str
    description: str
    base: Base
    fixed: list[str]
    axes: list                     # the axis models
    columns: list[Column]
    runs: list[RunSpec]
    rank: str
    source: str                    # the sweep file, or "command line"
    keep: str = DEFAULT_KEEP
    decimate_hz: float = DEFAULT_DECIMATE_HZ
    batch_runs: int | None = None

    @property
    def label_columns(self) -> list[str]:
        return [c.name for c in self.columns]

    def definition(self) -> dict:
        """Everything needed to build the same runs again (stored in sweep.json)."""
        return {"source": self.source, "base_source": self.base.source, "base_text": self.base.text,
                "set": list(self.fixed), "axes": [a.model_dump(mode="json") for a in self.axes],
                "name": self.name, "description": self.description, "rank": self.rank,
                "keep": self.keep, "decimate_hz": self.decimate_hz, "batch_runs": self.batch_runs}

    def axes_info(self) -> list[dict]:
        """``axes`` of sweep.json: one entry per column (name, paths, kind, values)."""
        out = []
        for c in self.columns:
            d = {"name": c.name, "paths": c.paths, "type": c.kind, "axis": c.axis}
            if c.kind == "repeats":
                d["seeds"] = c.seeds
            d["values"] = c.values if len(c.values) <= 1000 else f"{len(c.values)} values (plan.json lists every run)"
            out.append(d)
        return out


def _inject_grid(data: dict) -> None:
    axes = data.get("axes")
    if isinstance(axes, list):
        for a in axes:
            if isinstance(a, dict) and "type" not in a:
                a["type"] = "grid"


def _build(spec: SweepSpec, base: Base, fixed_blames: dict, axis_blame, source: str, extra_sets: list[str],
           line_at=None, progress=None, value_blame=None) -> Sweep:
    """Check overlaps, expand and build a validated sweep (``ConfigError`` with every problem).

    ``axis_blame(i, member)`` says where axis i's values (zip member or random parameter
    ``member``) come from, ``value_blame(i, member, k)`` where its k-th value does; ``line_at(loc)``
    gives the file line of a location."""
    fixed = list(spec.set) + list(extra_sets)
    problems: list[ConfigProblem] = []
    targets = []
    for i, item in enumerate(spec.set):
        b = fixed_blames.get(i, Blame(source))
        targets.append((parse_set_key(item), b.source, b.line, f"set[{i}]"))
    for item in extra_sets:
        targets.append((parse_set_key(item), f"--set {parse_set_key(item)}", None, "--set"))
    repeats = []
    for i, ax in enumerate(spec.axes):
        b = axis_blame(i)
        if isinstance(ax, RepeatsAxis):       # its seeds derive from the base's seed, fixed overrides included
            repeats.append(("seed", b.source, b.line, f"axes[{i}]"))
            continue
        for m in (ax.axes if ax.type == "zip" else ax.params if ax.type == "random" else [ax]):
            for p in m.paths:
                targets.append((p, b.source, b.line, f"axes[{i}]"))
    axes_only = [t for t in targets if t[3].startswith("axes[")] + repeats
    problems += list({str(p): p for p in check_overlaps(targets) + check_overlaps(axes_only)}.values())
    # the base with the fixed overrides: its problems, and its seed (the repeats derive from it)
    blames = {parse_set_key(item): fixed_blames.get(i, Blame(source, None, f"set[{i}]"))
              for i, item in enumerate(spec.set)}
    try:
        base_exp, _ = base.prepare(fixed, blames)
    except ConfigError as err:
        raise ConfigError(problems + err.problems) from None
    columns, points, eprobs = expand(spec.axes, base_exp.seed, line_at=line_at)
    problems += [ConfigProblem(p.path, p.value, p.reason, p.line, source) for p in eprobs]
    if problems:
        raise ConfigError(problems)
    members: dict[int, int] = {}
    member_of = []
    for c in columns:
        j = members.get(c.axis, 0)
        members[c.axis] = j + 1
        member_of.append(j)
        for p in c.paths:
            blames[p] = axis_blame(c.axis, j)
    if value_blame is not None:          # each value's own line
        for pt in points:
            for ci, r in pt.at.items():
                c = columns[ci]
                b = value_blame(c.axis, member_of[ci], r)
                pt.blames.update({p: b for p in c.paths})
    runs = build_runs(base, fixed, points, blames, progress=progress)
    name = spec.name or ""
    return Sweep(name, spec.description, base, fixed, list(spec.axes), columns, runs, spec.rank, source,
                 getattr(spec, "keep", DEFAULT_KEEP), float(getattr(spec, "decimate_hz", DEFAULT_DECIMATE_HZ)),
                 getattr(spec, "batch_runs", None))


def load_sweep_file(path: Path, extra_sets: list[str] | None = None, shown: str | None = None,
                    progress=None) -> Sweep:
    """A sweep file: its spec, base experiment and every run (``ConfigError`` with every problem)."""
    path = Path(path)
    src = shown or str(path)
    r = read_spec(path, SweepSpec, src, inject=_inject_grid)
    if r.problems:
        raise ConfigError(r.problems)
    spec: SweepSpec = r.spec
    base_path = (path.parent / spec.base) if not Path(spec.base).is_absolute() else Path(spec.base)
    try:
        base = Base.read(base_path, str(base_path))
    except ConfigError as err:
        raise ConfigError([ConfigProblem("base", spec.base, p.reason, line_of(r.lines, ("base",)), src)
                           for p in err.problems]) from None
    fixed_blames = {i: Blame(src, line_of(r.lines, ("set", i)), f"set[{i}]") for i in range(len(spec.set))}

    def axis_blame(i, j=0):
        ax = spec.axes[i]
        loc = {"grid": ("axes", i, "values"), "zip": ("axes", i, "axes", j, "values"),
               "random": ("axes", i, "params", j)}.get(ax.type, ("axes", i))
        return Blame(src, line_of(r.lines, loc), f"axes[{i}]")

    def value_blame(i, j, k):
        ax = spec.axes[i]
        loc = {"grid": ("axes", i, "values", k), "zip": ("axes", i, "axes", j, "values", k),
               "random": ("axes", i, "params", j)}.get(ax.type, ("axes", i))
        return Blame(src, line_of(r.lines, loc), f"axes[{i}]")

    sw = _build(spec, base, fixed_blames, axis_blame, src, extra_sets or [],
                line_at=lambda loc: line_of(r.lines, loc), progress=progress, value_blame=value_blame)
    sw.name = spec.name or path.stem
    return sw


def quick_axes(params: list[str], flag: str = "-p") -> tuple[list[GridAxis], list[ConfigProblem]]:
    """``-p PATH=VALUES`` items as grid axes (VALUES: ``a,b,c`` parsed as YAML, or an expression)."""
    import re

    axes, problems = [], []
    for item in params:
        src = f"{flag} {item}"
        if "=" not in item:
            problems.append(Note(src, "expected PATH=VALUES (e.g. controller.gains.K_F=0.5,1,2 "
                                      "or controller.adaptation.F_W=logspace(0,2,5))"))
            continue
        key, raw = (s.strip() for s in item.split("=", 1))
        if not re.fullmatch(PATH_RE, key):
            problems.append(ConfigProblem(key, raw, "not a valid path (use a.b.c or a.b[0])", source=src))
            continue
        if re.fullmatch(r"\s*(linspace|logspace|geomspace|range)\s*\(.*\)\s*", raw):
            try:
                values = values_expression(raw)
            except ValueError as ex:
                problems.append(ConfigProblem(key, raw, str(ex), source=src))
                continue
        else:
            values = []
            for tok in split_values(raw) if raw else []:
                try:
                    v = parse_value(tok)
                except ValueError as ex:
                    problems.append(ConfigProblem(key, tok, f"not a YAML value ({ex})", source=src))
                    continue
                if isinstance(v, Surprise):
                    problems.append(ConfigProblem(key, v.text, v.reason, source=src))
                    continue
                values.append(v)
        if not values and not any(p.source == src for p in problems):
            problems.append(ConfigProblem(key, raw, "no values", source=src))
            continue
        try:
            axes.append(GridAxis(path=key, values=values))
        except Exception as ex:  # noqa: BLE001 - pydantic's message, one line
            problems.append(ConfigProblem(key, raw, str(ex).splitlines()[-1].strip(), source=src))
    return axes, problems


def load_quick(base_file: Path, params: list[str], repeats: int | None = None, extra_sets: list[str] | None = None,
               name: str | None = None, progress=None, zips: list[str] | None = None) -> Sweep:
    """The quick form: the base experiment and ``-p`` grid axes (and ``--repeats``); the ``-z``
    items make one zip axis (their lists advanced together, after the grid axes)."""
    from .schemas import ZipAxis, ZipMember

    axes, problems = quick_axes(params)
    zips = zips or []
    if zips:
        members, zprobs = quick_axes(zips, "-z")
        problems += zprobs
        lengths = {len(m.values) if isinstance(m.values, list) else None for m in members}
        if members and not zprobs:
            if len(lengths) > 1:
                problems.append(Note("-z", "the -z lists must have the same length (they are advanced together)",
                                     ", ".join(f"{m.path}: {len(m.values)}" for m in members)))
            else:
                axes.append(ZipAxis(type="zip", axes=[ZipMember(path=m.path, values=m.values) for m in members]))
    if repeats is not None:
        if repeats < 1:
            problems.append(Note("--repeats", "must be at least 1", repeats))
        elif repeats > MAX_RUNS:
            problems.append(Note("--repeats", f"at most {MAX_RUNS:,} runs", repeats))
        else:
            axes.append(RepeatsAxis(type="repeats", n=repeats))
    base = Base.read_after(base_file, problems)
    if not axes:
        raise ConfigError([Note(str(base_file), "no axes: give -p PATH=VALUES (repeatable), or a sweep file")])
    spec = SweepSpec.model_construct(name=None, description="", base=str(base_file), set=[], axes=axes,
                                     rank=DEFAULT_RANK, keep=DEFAULT_KEEP, decimate_hz=DEFAULT_DECIMATE_HZ,
                                     batch_runs=None)
    srcs = [f"-p {p}" for p in params] + (["-z " + " -z ".join(zips)] if zips else []) + (
        ["--repeats"] if repeats is not None else [])
    sw = _build(spec, base, {}, lambda i, j=0: Blame(srcs[i] if i < len(srcs) else "-p"), "command line",
                extra_sets or [], progress=progress)
    if name is None:
        d = sw.definition()
        d.pop("name")
        digest = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:8]
        base_name = json.loads(sw.runs[0].config)["name"] if sw.runs else "sweep"
        name = f"{base_name}-{digest}"
    sw.name = name
    return sw


def from_definition(defn: dict, shown: str) -> Sweep:
    """A sweep rebuilt from the definition stored in its sweep.json (for ``--resume DIR``)."""
    try:
        spec = SweepSpec.model_validate({"name": defn.get("name"), "description": defn.get("description", ""),
                                         "base": defn.get("base_source") or "base", "set": defn.get("set", []),
                                         "axes": defn.get("axes", []), "rank": defn.get("rank", DEFAULT_RANK),
                                         # (a sweep.json without keep was written before keep: a run folder each)
                                         "keep": defn.get("keep", "full"),
                                         "decimate_hz": defn.get("decimate_hz", DEFAULT_DECIMATE_HZ),
                                         "batch_runs": defn.get("batch_runs")})
        base = Base(defn.get("base_source") or "base", defn["base_text"])
    except Exception as ex:  # noqa: BLE001 - a damaged or foreign sweep.json
        raise ConfigError([ConfigProblem("definition", MISSING, f"not a sweep definition nfexp can read ({ex})".replace("\n", " "),
                                         source=shown)]) from None
    sw = _build(spec, base, {i: Blame(shown, None, f"set[{i}]") for i in range(len(spec.set))},
                lambda i, j=0: Blame(shown, None, f"axes[{i}]"), defn.get("source", shown), [])
    sw.name = defn.get("name") or spec.name or "sweep"
    sw.source = defn.get("source", shown)
    return sw


# ----------------------------------------------------------------------------- running and status


def default_folder(sweep: Sweep, kind: str = "sweeps") -> Path:
    """``<output.dir of the base>/<kind>/<name>``."""
    out_dir = json.loads(sweep.runs[0].config)["output"]["dir"] if sweep.runs else "results"
    return Path(out_dir) / kind / sweep.name


def run_sweep(sweep: Sweep, folder: Path, opts, stop=None, progress=None, on_event=None):
    """Run (or resume) the sweep in ``folder``; returns (outcome, rows).  :class:`Refused` if the
    folder holds another sweep (``opts.force`` starts over) or something else."""
    from .runner import StudyRun, definition_hash, kept_of, run_study
    from .store import StudyFolder

    store = StudyFolder(folder, "sweep")
    dh = definition_hash("sweep", sweep.label_columns, sweep.runs, kept_of(sweep.keep, sweep.decimate_hz))
    study = StudyRun("sweep", sweep.name, sweep.label_columns, dh, what="sweep", extra={
        "description": sweep.description, "axes": sweep.axes_info(), "rank": sweep.rank,
        "definition": sweep.definition(), "keep": sweep.keep}, keep=sweep.keep, decimate_hz=sweep.decimate_hz,
        batch_runs=sweep.batch_runs)
    return run_study(store, study, sweep.runs, opts, stop=stop, progress=progress, on_event=on_event)


def status(folder: Path, stale_after: float = 3600.0) -> dict:
    """What a study folder says now (it may be running elsewhere): its description, the counts of
    finished, running, stale, interrupted and not started runs, and its table."""
    from .store import KINDS, StudyFolder, _read_json, state_of

    folder = Path(folder)
    kind = next((k for k, (j, _) in KINDS.items() if (folder / j).exists()), None)
    if kind is None:
        raise FileNotFoundError(f"{folder}: not a sweep, tuning or study folder (no sweep.json or study.json)")
    info = _read_json(folder / KINDS[kind][0]) or {}
    kind = info.get("kind", kind) if info.get("kind") in KINDS else kind
    store = StudyFolder(folder, kind)
    table = store.read_table()
    plan = _read_json(folder / "plan.json") or {}
    done = set(table["run_id"].astype(str)) if "run_id" in table.columns else set()
    states = {"running": 0, "stale": 0, "interrupted": 0, "not started": 0}
    for r in plan.get("runs", []):
        if r.get("run_id") in done:
            continue
        atts = store.attempts(r.get("name", ""), r.get("run_id", ""))
        st = [state_of(a, stale_after) for a in atts]
        if "finished" in st:
            states.setdefault("finished, not in the table yet", 0)
            states["finished, not in the table yet"] += 1
        elif "live" in st:
            states["running"] += 1
        elif "stale" in st:
            states["stale"] += 1
        elif "interrupted" in st:
            states["interrupted"] += 1
        else:
            states["not started"] += 1
    by_status = table["status"].astype(str).value_counts().to_dict() if "status" in table.columns else {}
    return {"kind": kind, "info": info, "table": table, "busy": store.is_busy(), "by_status": by_status,
            "states": states, "planned": len(plan.get("runs", [])) or (info.get("progress") or {}).get("total")}


def best(table, metric: str, columns: list[str], top: int = 10):
    """The ``top`` rows with the lowest ``metric`` (rows without it last)."""
    if metric not in table.columns or not len(table):
        return table.head(0)
    t = table.sort_values(metric, na_position="last", kind="stable")
    keep = [c for c in columns if c in t.columns] + [metric] + [c for c in ("status", "run_id") if c in t.columns]
    return t[list(dict.fromkeys(keep))].head(top)


def find_run(folder: Path, run_id: str) -> tuple[str, str]:
    """(the run's full id, its stored resolved config as JSON) of ``run_id`` (the id or a unique
    prefix of it, as the table of best runs shows) in the sweep ``folder``: from the dataset
    (``keep: summary | decimated``) or the run folder (``keep: full``).  :class:`LookupError`
    with one line if there is no such run, or several."""
    from .store import StudyFolder

    folder = Path(folder)
    if not (folder / "sweep.json").exists():
        raise LookupError(f"{folder}: not a sweep folder (no sweep.json)")
    table = StudyFolder(folder, "sweep").read_table()
    ids = [str(i) for i in table["run_id"]] if "run_id" in table.columns else []
    hits = [i for i in ids if i.startswith(run_id)] if run_id else []
    if not hits:
        raise LookupError(f"{folder}: no finished run {run_id!r} in its table (give a run_id of "
                          f"summary, or a prefix of one)")
    if len(set(hits)) > 1:
        raise LookupError(f"{folder}: {run_id!r} is the start of {len(set(hits))} run ids ({', '.join(sorted(set(hits))[:3])}"
                          f"{' ...' if len(set(hits)) > 3 else ''}): give more of it")
    rid = hits[0]
    from .dataset import read_config

    cfg = read_config(folder, rid) if (folder / "configs").is_dir() else None
    if cfg is None:                          # keep: full: the run folder's resolved config
        row = table[table["run_id"].astype(str) == rid].iloc[0]
        rd = str(row.get("run_dir") or "")
        f = folder / rd / "config.resolved.yaml"
        if not rd or not f.exists():
            raise LookupError(f"{folder}: run {rid} has no stored config (no configs/ part, no run folder)")
        import yaml

        from ..config import Experiment

        cfg = Experiment.model_validate(yaml.safe_load(f.read_text())).model_dump_json()
    return rid, cfg


def full_run_of(folder: Path, run_id: str):
    """What runs ``run_id`` of the sweep in ``folder`` again from its stored config, in full (as
    ``keep: full`` makes it): ``(experiment, base, attempt)``, the run folder to be
    ``<base>/<name>/<attempt>``, the next free attempt ``<id>[-k]`` (nothing overwritten).
    :class:`LookupError` if the run cannot be found or its config does not hash to its id."""
    from ..config import Experiment
    from .plan import run_id as id_of
    from .worker import attempt_name, next_attempt

    rid, cfg = find_run(folder, run_id)
    exp = Experiment.model_validate_json(cfg)
    if id_of(exp) != rid:
        raise LookupError(f"{folder}: the stored config of run {rid} hashes to {id_of(exp)} "
                          f"(written by another nfexp version?)")
    runs = Path(folder) / "runs"
    return exp, runs, attempt_name(rid, next_attempt(runs / exp.name, rid))
