"""Disturbance studies: a base experiment under a battery of scenarios, for each controller.

A battery (:class:`nfexp.studies.schemas.Battery`, default :data:`DEFAULT_BATTERY`) maps scenario and
controller names to YAML fragments: overrides of the base, as nested sections
(``{controller: {compensator: {type: none}}}``, each leaf one override; a list is one value, so a
scenario's ``disturbances`` replace the base's) or as ``path=value`` items.  Each run is the base,
then the fixed ``--set`` items, then the controller's fragment, then the scenario's; its experiment
name is ``<controller>.<scenario>``.  Every run is built and checked before any starts; the study
runs through the same executor as sweeps, with the same resume and failure policy, into a folder
with ``study.json``, ``study.parquet`` (scenario, controller, the metrics, status, run folder) and
``study.md``: per metric, a table of scenarios x controllers with each value's ratio to the
baseline controller (PD) under the same scenario.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

from ..config.errors import ConfigError, ConfigProblem, MISSING
from ..metricdefs import STUDY_DEFAULT, metric_scale, metric_title
from .expand import Point, set_item
from .plan import Base, Blame, Note, RunSpec, build_runs, line_of, read_spec
from .schemas import DEFAULT_DECIMATE_HZ, Battery

DEFAULT_BATTERY = Path(__file__).with_name("battery.yaml")

#: the metrics of the readable table: (column, title, scale)
TABLE_METRICS = tuple((m, metric_title(m), metric_scale(m)) for m in STUDY_DEFAULT)


def fragment_sets(frag, prefix: str = "") -> list[str]:
    """A fragment as ``path=value`` items: each leaf of the nested sections one item (lists are
    values); a list of strings is taken as the items themselves."""
    if frag is None:
        return []
    if isinstance(frag, list):
        return [str(x) for x in frag]
    out = []
    for k, v in frag.items():
        path = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict) and v:
            out += fragment_sets(v, path)
        elif isinstance(v, dict):
            continue
        else:
            out.append(set_item(path, v))
    return out


@dataclass
class Study:
    name: str
    description: str
    base: Base
    fixed: list[str]
    scenarios: dict               # name -> fragment
    controllers: dict
    baseline: str
    runs: list[RunSpec]
    sources: dict                 # "scenarios" / "controllers" -> the file each came from
    keep: str = "full"            # what a run leaves (--keep): full | decimated | summary, as a sweep's
    decimate_hz: float = DEFAULT_DECIMATE_HZ

    label_columns = ["scenario", "controller"]

    def definition(self) -> dict:
        return {"base_source": self.base.source, "base_text": self.base.text, "set": list(self.fixed),
                "scenarios": self.scenarios, "controllers": self.controllers, "baseline": self.baseline,
                "sources": self.sources, "keep": self.keep, "decimate_hz": self.decimate_hz}


def _read_battery(path: Path, shown: str) -> tuple[Battery, dict]:
    r = read_spec(path, Battery, shown)
    if r.problems:
        raise ConfigError(r.problems)
    return r.spec, r.lines


def _select(known: dict, names: str, what: str, source: str) -> dict:
    want = [n.strip() for n in names.split(",") if n.strip()]
    if not want:
        raise ConfigError([Note(source, f"give a battery file or {what} names (known: {', '.join(known)})", names)])
    bad = [n for n in want if n not in known]
    if bad:
        raise ConfigError([Note(source, f"no such {what} (known: {', '.join(known)})", ", ".join(bad))])
    twice = [n for n in dict.fromkeys(want) if want.count(n) > 1]
    if twice:
        raise ConfigError([Note(source, f"{what} {', '.join(twice)} given more than once", names)])
    return {n: known[n] for n in want}


def _is_file(arg: str) -> bool:
    """A battery file, not names (an empty argument is neither: it is not the current folder)."""
    return bool(arg.strip()) and (Path(arg).exists() or arg.endswith((".yaml", ".yml")))


def load_study(base_file: Path, scenarios: str | None = None, controllers: str | None = None,
               sets: list[str] | None = None, name: str | None = None) -> Study:
    """Build every run of a disturbance study (``ConfigError`` with every problem located).

    ``scenarios`` / ``controllers``: a battery file (its ``scenarios`` / ``controllers``; the other
    section, if the file has it, too) or comma-separated names from the battery in use.
    """
    default, dlines = _read_battery(DEFAULT_BATTERY, str(DEFAULT_BATTERY))
    scen, ctrl = dict(default.scenarios), dict(default.controllers)
    where = {(sec, n): (str(DEFAULT_BATTERY), line_of(dlines, (sec, n)))
             for sec, d in (("scenarios", scen), ("controllers", ctrl)) for n in d}
    baseline, description = default.baseline, default.description
    baseline_at = None                   # (file, line) when a given battery file names the baseline
    sources = {"scenarios": "default", "controllers": "default"}

    def take(spec, lines, arg, sec):
        got = dict(getattr(spec, sec))
        where.update({(sec, n): (arg, line_of(lines, (sec, n))) for n in got})
        sources[sec] = arg
        return got

    for arg, sec in ((scenarios, "scenarios"), (controllers, "controllers")):
        if arg is None or not _is_file(arg):
            continue
        spec, lines = _read_battery(Path(arg), arg)
        if getattr(spec, sec) is None:
            raise ConfigError([ConfigProblem(sec, MISSING, "the file has none", None, arg)])
        if sec == "scenarios":
            scen = take(spec, lines, arg, "scenarios")
            if spec.controllers is not None and controllers is None:      # a whole battery
                ctrl = take(spec, lines, arg, "controllers")
        else:
            ctrl = take(spec, lines, arg, "controllers")
        if spec.baseline:
            baseline, baseline_at = spec.baseline, (arg, line_of(lines, ("baseline",)))
        description = spec.description or description
    if scenarios is not None and not _is_file(scenarios):
        scen = _select(scen, scenarios, "scenario", "--scenarios")
    if baseline_at is not None and baseline not in ctrl:   # a file named it: a misspelt name is not replaced
        raise ConfigError([ConfigProblem("baseline", baseline, f"no such controller (known: {', '.join(ctrl)})",
                                         baseline_at[1], baseline_at[0])])
    if controllers is not None and not _is_file(controllers):
        ctrl = _select(ctrl, controllers, "controller", "--controllers")
    if baseline not in ctrl:              # not among the controllers selected: the first is the baseline
        baseline = next(iter(ctrl))
    base = Base.read(Path(base_file), str(base_file))
    hint = _not_an_experiment(base.text)
    if hint:
        raise ConfigError([Note(str(base_file), hint)])
    fixed = list(sets or [])
    points, k = [], 0
    for c, cfrag in ctrl.items():
        for s, sfrag in scen.items():
            csets, ssets = fragment_sets(cfrag), fragment_sets(sfrag)
            blames = {}
            for sec, nm, items in (("controllers", c, csets), ("scenarios", s, ssets)):
                src, line = where[(sec, nm)]
                for it in items:
                    blames[it.split("=", 1)[0].strip()] = Blame(src, line, f"{sec}.{nm}")
            points.append(Point(k, {"scenario": s, "controller": c}, csets + ssets, blames))
            k += 1
    runs = build_runs(base, fixed, points, {}, name_of=lambda pt: f"{pt.labels['controller']}.{pt.labels['scenario']}"[:100],
                      dup_path="scenarios x controllers")
    if name is None:
        plain = sources == {"scenarios": "default", "controllers": "default"} and scenarios is None \
            and controllers is None and not fixed
        base_exp_name = _base_name(base)
        if plain:
            name = f"{base_exp_name}-disturb"
        else:
            blob = json.dumps([fixed, scen, ctrl], sort_keys=True, default=str)
            name = f"{base_exp_name}-disturb-{hashlib.sha256(blob.encode()).hexdigest()[:8]}"
    return Study(name, description, base, fixed, scen, ctrl, baseline, runs, sources)


def _not_an_experiment(text: str) -> str | None:
    """A hint when the base given is a study file."""
    from ..config.yamlread import parse

    data = parse(text).data
    if isinstance(data, dict) and "base" in data:
        for key, what, cmd in (("axes", "a sweep file", "nfexp sweep"), ("params", "a tuning file", "nfexp tune")):
            if key in data:
                return f"{what}, not an experiment: run it with {cmd}"
    if isinstance(data, dict) and "scenarios" in data and "base" not in data:
        return "a battery, not an experiment: give it with --scenarios, and an experiment as the base"
    return None


def _base_name(base: Base) -> str:
    exp, _ = base.prepare([], {})
    return exp.name


def run_disturb(study: Study, folder: Path, opts, stop=None, progress=None, on_event=None):
    """Run (or resume) the study in ``folder``; writes study.md at the end; returns (outcome, rows)."""
    from .runner import StudyRun, definition_hash, kept_of, run_study
    from .store import StudyFolder

    store = StudyFolder(folder, "study")
    dh = definition_hash("study", study.label_columns, study.runs, kept_of(study.keep, study.decimate_hz))
    sr = StudyRun("study", study.name, study.label_columns, dh, what="disturbance study", extra={
        "description": study.description, "scenarios": list(study.scenarios), "controllers": list(study.controllers),
        "baseline": study.baseline, "definition": study.definition(), "keep": study.keep},
        keep=study.keep, decimate_hz=study.decimate_hz)
    outcome, rows = run_study(store, sr, study.runs, opts, stop=stop, progress=progress, on_event=on_event)
    from ..runs.files import write_text

    write_text(folder / "study.md", markdown(rows, list(study.scenarios), list(study.controllers), study.baseline,
                                            title=study.name))
    return outcome, rows


def cell(rows: list[dict], scenario: str, controller: str, metric: str):
    r = next((r for r in rows if r["scenario"] == scenario and r["controller"] == controller), None)
    v = None if r is None else r.get(metric)
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else float(v)


def pivots(rows: list[dict], scenarios: list[str], controllers: list[str], baseline: str):
    """Per metric of :data:`TABLE_METRICS`: (title, header, rows of cells 'value (ratio x)')."""
    from .tables import fmt

    out = []
    for metric, title, scale in TABLE_METRICS:
        header = ["scenario"] + controllers
        body = []
        for s in scenarios:
            ref = cell(rows, s, baseline, metric)
            line = [s]
            for c in controllers:
                v = cell(rows, s, c, metric)
                st = next((r["status"] for r in rows if r["scenario"] == s and r["controller"] == c), None)
                if v is None:
                    line.append("-" if st is None else st)
                    continue
                txt = fmt(v * scale, 3)
                if c != baseline and ref not in (None, 0.0):
                    txt += f" ({fmt(v / ref, 2)}x)"
                if st not in (None, "ok"):
                    txt += f" [{st}]"
                line.append(txt)
            body.append(line)
        out.append((title, header, body))
    return out


def markdown(rows: list[dict], scenarios: list[str], controllers: list[str], baseline: str, title: str = "") -> str:
    """study.md: one table per metric, scenarios x controllers, with the ratio to the baseline."""
    from .tables import markdown_table

    parts = [f"# {title}\n" if title else "",
             f"Each cell: the metric, and in parentheses its ratio to `{baseline}` under the same scenario.\n"]
    for t, header, body in pivots(rows, scenarios, controllers, baseline):
        parts.append(f"\n## {t}\n\n" + markdown_table(header, body))
    return "".join(parts)


__all__ = ["DEFAULT_BATTERY", "Study", "fragment_sets", "load_study", "markdown", "pivots", "run_disturb"]
