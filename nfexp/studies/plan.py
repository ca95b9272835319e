"""From a study file to its runs: every run's config built and validated before anything runs.

Each run is the base experiment with overrides (the ``--set`` items of the fixed ``set`` list and of
its point), built by :func:`nfexp.prepare.prepare` exactly as ``nfexp run --set`` would build it, so a
bad value is reported with the same reasons, located in the study file (or the ``-p`` option).

A run's **id** is a content hash of its resolved config: the first 16 hex digits of the sha256 of
the resolved experiment as canonical JSON (sorted keys), leaving out ``name``, ``description``,
``output.dir`` and ``output.flush_seconds``, which do not change what is computed.  The same config gives the same id in any
sweep, from any axis order, in any process.
"""
from __future__ import annotations

import hashlib
import json
import pickle
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import BaseModel

from ..prepare.fromfile import prepare
from ..config.errors import ConfigError, ConfigProblem, MISSING, escape, fmt_loc
from ..config.loader import problems_from_validation
from ..config.yamlread import parse, read_text

#: reasons that are about the path, not the value (reported once per path, not once per value)
PATH_PROBLEMS = ("no such setting", "unknown key")

#: fields of the resolved experiment left out of the run id (they do not change the result)
ID_EXCLUDES = ("name", "description", "output.dir", "output.flush_seconds")


def _by_section(keys) -> dict[str, frozenset]:
    """``section.field`` keys by section: a section -> the fields named in it (empty: the whole section)."""
    out: dict[str, frozenset] = {}
    for key in keys:
        head, _, last = key.partition(".")
        out[head] = out.get(head, frozenset()) | ({last} if last else set())
    return out


#: :data:`ID_EXCLUDES` by section
_EXCLUDED = _by_section(ID_EXCLUDES)


def run_id(exp) -> str:
    """The run's id: 16 hex digits of the sha256 of its resolved config minus :data:`ID_EXCLUDES`,
    as canonical JSON (sorted keys, no spaces): ``json.dumps(exp.model_dump(mode="json") minus the
    excludes, sort_keys=True, separators=(",", ":"))``, built section by section (:func:`_canonical`:
    the sections a sweep leaves alone are written once, not at every run; the same bytes)."""
    parts = []
    for name in sorted(type(exp).model_fields):
        if name in _EXCLUDED and not _EXCLUDED[name]:
            continue
        parts.append(json.dumps(name) + ":" + _canonical(getattr(exp, name), _EXCLUDED.get(name, frozenset())))
    blob = "{" + ",".join(parts) + "}"
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


#: canonical JSON of config sections by (their type, exclusions, their JSON): see :func:`_canonical`
_CANONICAL: dict = {}


def _canonical(v, exclude: frozenset = frozenset()) -> str:
    """``v`` (a config section, a list of them, or a plain value) as canonical JSON; a section's is
    memoised on its own JSON (pydantic's, in Rust: a tenth of the cost of sorting it in Python)."""
    if isinstance(v, BaseModel):
        key = (type(v), exclude, v.model_dump_json(exclude=set(exclude) or None))
        hit = _CANONICAL.get(key)
        if hit is None:
            hit = json.dumps(v.model_dump(mode="json", exclude=set(exclude) or None), sort_keys=True,
                             separators=(",", ":"), allow_nan=False)
            if len(_CANONICAL) >= 4096:
                _CANONICAL.clear()
            _CANONICAL[key] = hit
        return hit
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_canonical(x) for x in v) + "]"
    return json.dumps(v, sort_keys=True, separators=(",", ":"), allow_nan=False)


def lean_blob(exp, packed) -> bytes:
    """What a lean run reads of a resolved experiment, pickled by the plan for
    :func:`nfexp.studies.worker.execute_lean`: the packed blocks and the sections
    :class:`nfexp.sim.engine.Simulation` and the metrics read (``name``, ``simulation``, ``output``,
    ``metrics``).  Unpickling them costs a tenth of validating the config JSON and packing it again."""
    return pickle.dumps((packed, exp.name, exp.simulation, exp.output, exp.metrics), protocol=pickle.HIGHEST_PROTOCOL)


def lean_view(blob: bytes):
    """(a read-only view of the experiment with the sections of :func:`lean_blob`, the packed blocks)."""
    from types import SimpleNamespace

    packed, name, simulation, output, metrics = pickle.loads(blob)
    return SimpleNamespace(name=name, simulation=simulation, output=output, metrics=metrics), packed


def loop_mode(exp) -> str:
    """The compiled loop a run uses: continuous, sampled, or ivp (solve_ivp, no kernel to warm)."""
    return "ivp" if exp.simulation.integrator == "solve_ivp" else exp.simulation.controller


class Note(ConfigProblem):
    """A problem that is about an option or a whole file, not a config path: ``source: reason``."""

    def __init__(self, source: str, reason: str, value=MISSING):
        super().__init__("", value, reason, None, source)

    def __str__(self) -> str:
        val = "" if self.value is MISSING else f" {self.value}"
        return escape(f"{self.source}{val}: {self.reason}".replace("\n", " "))


@dataclass
class RunSpec:
    """One planned run: its swept values, overrides, id, name and resolved config (JSON); ``lean``:
    the blocks the plan packed from it and the sections a lean run reads, pickled
    (:func:`lean_blob`: a local worker of a lean study runs them as they are)."""

    index: int
    labels: dict
    sets: list[str]
    run_id: str
    name: str
    seed: int
    config: str = field(repr=False)
    mode: str = "continuous"
    lean: bytes | None = field(default=None, repr=False, compare=False)


@dataclass
class Blame:
    """Where an override came from, for the messages: ``source`` (a file or an option), ``line``, ``note``."""

    source: str
    line: int | None = None
    note: str = ""


@dataclass
class Base:
    """The base experiment: its text and the name to give it in messages."""

    source: str
    text: str

    @classmethod
    def read(cls, path: Path, shown: str | None = None) -> "Base":
        text, why = read_text(path)
        if text is None:
            raise ConfigError([ConfigProblem("", MISSING, why, source=shown or str(path))])
        return cls(shown or str(path), text)

    @classmethod
    def read_after(cls, path, problems: list) -> "Base":
        """The base of a command-line study (``path`` as typed), or :class:`ConfigError` with the
        command line's ``problems`` found so far and the base's own, all in one report."""
        try:
            base = cls.read(Path(path), str(path))
        except ConfigError as err:
            raise ConfigError(problems + err.problems) from None
        if problems:
            raise ConfigError(problems)
        return base

    def prepare(self, sets: list[str], blames: dict[str, Blame]):
        """(resolved experiment, packed) of the base with ``sets``, or :class:`ConfigError` located."""
        try:
            return prepare(text=self.text, sets=sets)
        except ConfigError as err:
            raise ConfigError([self._locate(p, blames) for p in err.problems]) from None

    def _locate(self, p: ConfigProblem, blames: dict[str, Blame]) -> ConfigProblem:
        if p.source == "<text>":
            return ConfigProblem(p.path, p.value, p.reason, p.line, self.source)
        if p.source.startswith("--set "):
            key = p.source[len("--set "):]
            b = blames.get(key)
            if b is not None:
                return ConfigProblem(p.path, p.value, p.reason + (f" ({b.note})" if b.note else ""), b.line, b.source)
        elif p.source == "--set":          # an item the loader could not parse: its path is the key as typed
            b = blames.get(str(p.path))
            if b is not None:
                return ConfigProblem(p.path, p.value, p.reason + (f" ({b.note})" if b.note else ""), b.line, b.source)
        return p


def overlapping(a: str, b: str) -> bool:
    """Whether two config paths touch the same setting (equal, or one inside the other)."""
    return a == b or b.startswith(a + ".") or b.startswith(a + "[") or a.startswith(b + ".") or a.startswith(b + "[")


#: a plan of at least this many runs is built by several processes (forks of this one), in chunks
PARALLEL_FROM = 200
#: runs per chunk of a parallel plan
PLAN_CHUNK = 64


def _build_one(base: Base, fixed: list[str], pt, blames: dict[str, Blame], name_of):
    """(RunSpec, []) of one point, or (None, its problems)."""
    sets = list(fixed) + list(pt.sets)
    if name_of is not None:
        sets.append(f"name={json.dumps(name_of(pt))}")
    try:
        exp, pk = base.prepare(sets, {**blames, **pt.blames} if pt.blames else blames)
    except ConfigError as err:
        return None, err.problems
    return RunSpec(pt.index, dict(pt.labels), list(pt.sets), run_id(exp), exp.name, int(exp.seed),
                   exp.model_dump_json(), loop_mode(exp), lean_blob(exp, pk)), []


#: what the plan's forked processes build from (set before they are forked, read by :func:`_build_chunk`)
_PLAN: dict = {}


def _build_chunk(bounds: tuple[int, int]) -> list | None:
    """The RunSpecs of points [start, stop) of the plan in :data:`_PLAN`; None if any has a problem
    (the parent then builds the plan itself, so that every problem is reported as a serial plan
    reports it)."""
    base, fixed, points, blames, name_of = _PLAN["args"]
    out = []
    for pt in points[bounds[0]:bounds[1]]:
        spec, probs = _build_one(base, fixed, pt, blames, name_of)
        if probs:
            return None
        out.append(spec)
    return out


def _build_parallel(base: Base, fixed: list[str], points, blames, name_of, progress, jobs: int) -> list[RunSpec] | None:
    """Every point's RunSpec built by ``jobs`` forked processes, in order; None if a point has a problem."""
    import multiprocessing as mp

    bounds = [(i, min(i + PLAN_CHUNK, len(points))) for i in range(0, len(points), PLAN_CHUNK)]
    _PLAN["args"] = (base, fixed, points, blames, name_of)
    runs: list[RunSpec] = []
    try:
        with mp.get_context("fork").Pool(jobs) as pool:
            for got in pool.imap(_build_chunk, bounds):
                if got is None:
                    pool.terminate()
                    return None
                runs += got
                if progress is not None:
                    progress(len(runs), len(points))
    finally:
        _PLAN.clear()
    return runs


def plan_jobs(n_points: int) -> int:
    """How many processes build a plan of ``n_points`` runs: the cores, from :data:`PARALLEL_FROM` runs on."""
    import multiprocessing as mp
    import os

    if n_points < PARALLEL_FROM or mp.current_process().daemon:     # (a daemon process may not fork workers)
        return 1
    return max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1,
                      -(-n_points // PLAN_CHUNK)))


def build_runs(base: Base, fixed: list[str], points, blames: dict[str, Blame], name_of=None,
               progress=None, dup_path: str = "axes") -> list[RunSpec]:
    """Build and validate every point's config; :class:`ConfigError` with every problem (each once).

    ``fixed`` are the overrides of every run, ``points`` the :class:`nfexp.studies.expand.Point`
    list; ``blames`` maps an override's path (as typed) to where it came from; ``name_of(point)``
    gives a run's experiment name (default: the base's).  A plan of :data:`PARALLEL_FROM` runs or
    more is built by one forked process per core (:func:`plan_jobs`), each config exactly as the
    serial plan builds it; a plan with a problem is built again serially, for its messages.
    """
    jobs = plan_jobs(len(points))
    if jobs > 1:
        runs = _build_parallel(base, fixed, points, blames, name_of, progress, jobs)
        if runs is not None:
            return _no_duplicates(runs, blames, dup_path)
    problems: dict = {}
    runs = []
    for k, pt in enumerate(points):
        spec, probs = _build_one(base, fixed, pt, blames, name_of)
        for p in probs:
            # an unknown setting is one problem whatever the value; a bad value one per value
            key = ((p.source, p.line, p.path, p.reason) if p.reason.startswith(PATH_PROBLEMS)   # (did you mean)
                   else str(p))
            problems.setdefault(key, p)
        if spec is not None and not problems:
            runs.append(spec)
        if progress is not None:
            progress(k + 1, len(points))
    if problems:
        raise ConfigError(list(problems.values()))
    return _no_duplicates(runs, blames, dup_path)


def _no_duplicates(runs: list[RunSpec], blames: dict[str, Blame], dup_path: str) -> list[RunSpec]:
    """``runs``, or :class:`ConfigError` naming every pair of runs that are the same experiment."""
    seen: dict[str, RunSpec] = {}
    dups = []
    for r in runs:
        if r.run_id in seen:
            a = seen[r.run_id]
            dups.append(ConfigProblem(dup_path, MISSING, f"runs {a.index + 1} ({_labels(a.labels)}) and {r.index + 1} "
                                      f"({_labels(r.labels)}) are the same experiment (run id {r.run_id}): "
                                      f"remove the duplicate", source=_first_source(blames)))
        else:
            seen[r.run_id] = r
    if dups:
        raise ConfigError(dups[:10] + ([ConfigProblem(dup_path, MISSING, f"... and {len(dups) - 10} more duplicates",
                                                      source=_first_source(blames))] if len(dups) > 10 else []))
    return runs


def _labels(labels: dict) -> str:
    return ", ".join(f"{k} = {json.dumps(v)}" for k, v in labels.items()) or "no swept values"


def _first_source(blames: dict[str, Blame]) -> str:
    return next((b.source for b in blames.values()), "")


def _fixed(where: str) -> bool:
    return where.startswith("set[") or where == "--set"


def check_overlaps(targets: list[tuple[str, str, int | None, str]]) -> list[ConfigProblem]:
    """Problems for paths set twice: ``targets`` are (path, source, line, where) of every override.

    Fixed overrides (a file's ``set`` items, then the command line's ``--set``) may overlap each
    other: the later one wins, as with ``nfexp run --set``; a swept path may not be fixed too."""
    out = []
    for i, (p, src, line, where) in enumerate(targets):
        for q, src2, line2, where2 in targets[:i]:
            if overlapping(p, q) and where != where2 and not (_fixed(where) and _fixed(where2)):
                out.append(ConfigProblem(where, p, f"also set by {where2} ({q})", line, src))
                break
    return out


# ----------------------------------------------------------------------------- study files


@dataclass
class Read:
    spec: object
    text: str
    lines: dict
    problems: list


def read_spec(path: Path, model, shown: str | None = None, inject=None) -> Read:
    """Read and validate a study file (sweep, tuning, battery) with the experiment files' rules
    (safe YAML, every problem located by line); ``inject(data)`` may fill defaults in the raw data
    (e.g. an axis' ``type: grid``) before validation."""
    from pydantic import ValidationError

    source = shown or str(path)
    text, why = read_text(path)
    if text is None:
        return Read(None, "", {}, [ConfigProblem("", MISSING, why, source=source)])
    parsed = parse(text)
    problems = [ConfigProblem(fmt_loc(p), v if v is not None else MISSING, r, line, source)
                for p, v, r, line in parsed.problems]
    data = parsed.data
    if problems:
        return Read(None, text, parsed.lines, problems)
    if not isinstance(data, dict):
        return Read(None, text, parsed.lines, [ConfigProblem("", MISSING if data is None else data,
                                                             "the file must be a mapping", 1, source)])
    hint = _kind_hint(data, model.__name__)
    if hint:
        return Read(None, text, parsed.lines, [Note(source, hint)])
    if inject is not None:
        inject(data)
    try:
        spec = model.model_validate(data)
    except ValidationError as err:
        return Read(None, text, parsed.lines, problems_from_validation(err, data, parsed.lines, source, {}))
    return Read(spec, text, parsed.lines, [])


#: what each kind of file has that the others do not: (key, the file it makes, the command for it)
_KINDS = {"SweepSpec": ("axes", "a sweep file", "nfexp sweep"), "TuneSpec": ("params", "a tuning file", "nfexp tune"),
          "Battery": ("scenarios", "a battery", "nfexp disturb --scenarios")}


def _kind_hint(data: dict, model: str) -> str | None:
    """A hint when a study file of another kind (or an experiment) is given."""
    own = _KINDS.get(model)
    if own is None or own[0] in data:
        return None
    for key, what, cmd in _KINDS.values():
        if key in data and key != own[0]:
            return f"{what}, not {own[1]}: give it to {cmd}"
    if {"plant", "controller", "simulation", "reference"} & set(data) and "base" not in data:
        return f"an experiment, not {own[1]}" + (": give axes with -p PATH=VALUES (e.g. -p controller.gains.K_F=0.5,1,2)"
                                                  if model == "SweepSpec" else "")
    return None


def line_of(lines: dict, loc: tuple) -> int | None:
    for n in range(len(loc), 0, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def parse_set_key(item: str) -> str:
    """The path of a ``path=value`` item as typed (the loader's key)."""
    return item.split("=", 1)[0].strip()
