"""Loading an experiment: YAML in, ``--set`` overrides, validation, every problem located.

Loading never raises a traceback at the user: :func:`read_experiment` collects every problem as a
:class:`~nfexp.config.errors.ConfigProblem` (path, value, reason, file line) in one pass - the
file's (read by :mod:`nfexp.config.yamlread`), the overrides', the schema's, and the cross-field
checks' - and :func:`load_experiment` raises one :class:`~nfexp.config.errors.ConfigError` holding
them all.  To find the cross-field problems behind a broken field, the loader sets the broken
fields aside and validates again; a cross-field check that reads a section set aside is not
reported (it would judge a default the user never chose).
"""
from __future__ import annotations

import copy
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from .errors import MISSING, ConfigError, ConfigProblem, PathError, PathErrors, fmt_loc
from .schema import Experiment, _Bool, paper_subsystems
from .yamlread import Surprise, parse, parse_value, read_text

#: lists whose null in a file means a default that --set may reach into (path -> its default)
LIST_DEFAULTS = {("controller", "compensator", "subsystems"): lambda: [s.model_dump(mode="json")
                                                                       for s in paper_subsystems()]}


def _lookup(data: Any, loc: tuple) -> Any:
    cur = data
    for part in loc:
        try:
            cur = cur[part]
        except (KeyError, IndexError, TypeError):
            return MISSING
    return cur


@dataclass
class Locator:
    """Turns a config location into a located problem: the file and line, or the --set that made it."""

    source: str
    lines: dict = field(default_factory=dict)
    set_paths: dict = field(default_factory=dict)          # parts -> (key as typed, value)
    data: Any = None

    def line_of(self, loc: tuple):
        for n in range(len(loc), 0, -1):
            if loc[:n] in self.lines:
                return self.lines[loc[:n]]
        return None

    def problem(self, loc: tuple, value: Any, reason: str, unknown_key: bool = False) -> ConfigProblem:
        path, src, line = fmt_loc(loc), self.source, self.line_of(loc)
        sp = self.set_paths
        # a problem inside a --set value, in a section only a --set created, or in a list whose
        # element a --set replaced
        key = next((loc[:n] for n in range(len(loc), 0, -1) if loc[:n] in sp), None)
        if key is None and loc and (loc not in self.lines or not isinstance(_lookup(self.data, loc), dict)):
            key = next((k for k in sp if k[:len(loc)] == loc), None)
            if key is not None and loc not in self.lines:
                path, value = sp[key][0], sp[key][1]
        if key is not None:
            src, line = "--set " + sp[key][0], None
            if unknown_key:
                reason = "no such setting" + reason[len("unknown key"):]       # keeps a "did you mean"
        return ConfigProblem(path, value, reason, line, src)


def _entries(err: ValidationError, data: Any) -> list[tuple]:
    """(loc, value, reason, kind, depends) for every error; kind: 'field', 'unknown' or 'cross'."""
    out = []
    for e in err.errors(include_url=False):
        # drop the union-tag part pydantic adds for discriminated unions (e.g. 'torque_step')
        # and the '[key]' it adds for a bad dict key
        loc, raw = [], tuple(e["loc"])
        for i, part in enumerate(raw):
            if part == "[key]":
                continue
            if isinstance(part, str) and i > 0 and isinstance(raw[i - 1], int):
                here = _lookup(data, tuple(loc))
                if isinstance(here, dict) and here.get("type") == part:
                    continue
            loc.append(part)
        loc = tuple(loc)
        ctx_err = (e.get("ctx") or {}).get("error")
        if isinstance(ctx_err, PathErrors):
            out += [(loc + pe.loc, pe.value, pe.msg, "cross", pe.depends) for pe in ctx_err.errors]
            continue
        if isinstance(ctx_err, PathError):
            kind = "cross" if not loc else "field"
            out.append((loc + ctx_err.loc, ctx_err.value, ctx_err.msg, kind, ctx_err.depends))
            continue
        value = e.get("input", MISSING)
        reason = e["msg"]
        kind = "field"
        if reason.startswith("Value error, "):
            reason = reason[len("Value error, "):]
        if isinstance(value, _Bool):
            value, reason = value.value, "true/false is not allowed here (YAML reads yes/no/on/off as booleans)"
        elif isinstance(value, Surprise):
            value, reason = value.text, value.reason
        elif e["type"] == "extra_forbidden":
            reason, kind = "unknown key" + did_you_mean(loc, data), "unknown"
            value = _lookup(data, loc)
        elif e["type"] == "missing":
            value = MISSING
            reason = "required"
        elif e["type"] in ("union_tag_invalid", "union_tag_not_found"):
            ctx = e.get("ctx") or {}
            loc = loc + (ctx.get("discriminator", "type").strip("'"),)
            value = _lookup(data, loc)
            reason = (f"unknown type (expected one of: {ctx['expected_tags']})"
                      if e["type"] == "union_tag_invalid" else "required")
        elif isinstance(value, dict) and len(loc) and e["type"] not in ("model_type", "dict_type"):
            value = MISSING  # whole-section validators: the section is not a useful 'value'
        out.append((loc, value, reason, kind, ()))
    return out


def _keys_at(tp, loc: tuple, data: Any) -> list[str]:
    """The keys the schema allows in the section at ``loc`` of type ``tp`` (an item of a tagged list
    by its ``type``; every member's keys where the type is not known)."""
    import types
    import typing

    from pydantic import BaseModel

    def members(t):
        o = typing.get_origin(t)
        if o is typing.Annotated:
            return members(typing.get_args(t)[0])
        if o in (typing.Union, types.UnionType):
            return [m for a in typing.get_args(t) for m in members(a)]
        return [t]

    cur = [tp]
    for i, part in enumerate(loc):
        nxt = []
        for t in (m for c in cur for m in members(c)):
            if isinstance(part, int) and typing.get_origin(t) in (list, tuple) and typing.get_args(t):
                nxt.append(typing.get_args(t)[0])
            elif isinstance(part, str) and isinstance(t, type) and issubclass(t, BaseModel) and part in t.model_fields:
                nxt.append(t.model_fields[part].annotation)
            elif isinstance(part, str) and typing.get_origin(t) is dict:
                nxt.append(typing.get_args(t)[1])
        cur = nxt
    models = [m for c in cur for m in members(c) if isinstance(m, type) and issubclass(m, BaseModel)]
    here = _lookup(data, loc) if data is not None else None
    tag = here.get("type") if isinstance(here, dict) else None
    if tag is not None:
        tagged = [m for m in models if "type" in m.model_fields
                  and tag in (typing.get_args(m.model_fields["type"].annotation) or (m.model_fields["type"].default,))]
        models = tagged or models
    return list(dict.fromkeys(k for m in models for k in m.model_fields))


def did_you_mean(loc: tuple, data: Any = None) -> str:
    """`` (did you mean controller.gains.K_F?)`` for a key that is close to one the schema has; '' otherwise."""
    import difflib

    if not loc or not isinstance(loc[-1], str):
        return ""
    keys = _keys_at(Experiment, tuple(loc[:-1]), data)
    close = difflib.get_close_matches(loc[-1], keys, n=1, cutoff=0.6) or \
        [k for k in keys if k.lower() == loc[-1].lower()]
    return f" (did you mean {fmt_loc(tuple(loc[:-1]) + (close[0],))}?)" if close else ""


def problems_from_validation(err: ValidationError, data: Any, lines: dict, source: str,
                             set_paths: dict[tuple, tuple[str, Any]]) -> list[ConfigProblem]:
    """The located problems of one validation error."""
    loc8 = Locator(source, lines, set_paths, data)
    return [loc8.problem(loc, v, r, kind == "unknown") for loc, v, r, kind, _ in _entries(err, data)]


def _aside(loc: tuple) -> tuple:
    """What to set aside for a broken field: the key itself, or the list it sits in (indices stay put)."""
    for i, part in enumerate(loc):
        if isinstance(part, int):
            return loc[:i]
    return loc


def _remove(data: Any, loc: tuple) -> bool:
    parent = _lookup(data, loc[:-1]) if loc else MISSING
    if isinstance(parent, dict) and loc[-1] in parent:
        del parent[loc[-1]]
        return True
    return False


def validate(data: dict, loc8: Locator) -> tuple[Experiment | None, list[ConfigProblem]]:
    """Validate, setting broken fields aside until the cross-field problems behind them show."""
    problems: list[ConfigProblem] = []
    seen: set = set()
    aside: list[tuple] = []
    cur = data
    for _ in range(6):
        try:
            exp = Experiment.model_validate(cur)
        except ValidationError as err:
            entries = _entries(err, cur)
        else:
            return (exp if not problems else None), problems
        fix = []
        for loc, value, reason, kind, depends in entries:
            # a problem in (or around) a field set aside, or a check that reads one, is an effect of
            # setting it aside, not the user's
            touched = depends if kind == "cross" else (loc,)
            if any(a[:len(d)] == d or d[:len(a)] == a for a in aside for d in touched):
                continue
            key = (loc, reason)
            if key not in seen:
                seen.add(key)
                problems.append(loc8.problem(loc, value, reason, kind == "unknown"))
            if kind != "cross":
                fix.append(_aside(loc))
        fix = [f for f in dict.fromkeys(fix) if f]
        if not fix:
            break
        cur = copy.deepcopy(cur) if cur is data else cur
        if not any([_remove(cur, f) for f in fix]):
            break
        aside += fix
    return None, problems


# ----------------------------------------------------------------------------- --set


#: a --set path: names, [index], and "quoted" keys that hold any character but a double quote
_PATH = r'[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+|\.("[^"]+")|\[[0-9]+\])*'


def parse_set(items: list[str]) -> tuple[list[tuple[tuple, Any, str]], list[ConfigProblem]]:
    """Parse ``path.to.key=value`` items (values read as YAML, with the file's rules)."""
    out, probs = [], []
    for item in items:
        if "=" not in item:
            probs.append(ConfigProblem(item, MISSING, "expected path.to.key=value", source="--set"))
            continue
        # a key with dots (or any character but a double quote) is one segment in double quotes:
        # cosim.plant.values."solver.substeps"=10 (the = after the quoted part ends the path)
        lead = re.match(r'\s*((?:[^"=]|"[^"]*")*)=', item)
        key = (lead.group(1) if lead else item.split("=", 1)[0]).strip()
        raw = item[lead.end():] if lead else item.split("=", 1)[1]
        # ASCII only: \w and \d would take any letter or digit (plant.йm1 read as plant.m1)
        if not re.fullmatch(_PATH, key):
            probs.append(ConfigProblem(key, raw, 'not a valid path (use a.b.c, a.b[0], or a."key.with.dots")',
                                       source="--set"))
            continue
        parts: list[Any] = []
        for tok in re.findall(r'"[^"]+"|[A-Za-z_][A-Za-z0-9_]*|[0-9]+', key):
            parts.append(tok[1:-1] if tok.startswith('"') else int(tok) if tok.isdigit() else tok)
        try:
            val = parse_value(raw)
        except ValueError as ex:
            probs.append(ConfigProblem(key, raw, f"value is not valid YAML ({ex})", source="--set"))
            continue
        if isinstance(val, Surprise):
            probs.append(ConfigProblem(key, val.text, val.reason, source="--set"))
            continue
        out.append((tuple(parts), val, key))
    return out, probs


def apply_sets(data: dict, sets: list[tuple[tuple, Any, str]]) -> list[ConfigProblem]:
    """Apply parsed ``--set`` items to the raw dict in place; return the problems.

    A section the file leaves out is created; a list the file leaves at its default (null), such
    as the paper's rule base, is filled with that default first, so an item in it can be set.
    """
    probs = []
    known_sections = set(Experiment.model_fields)
    for parts, val, key in sets:
        if parts[0] not in known_sections:
            hint = did_you_mean(parts[:1]) or f" (top-level keys: {', '.join(sorted(known_sections))})"
            probs.append(ConfigProblem(key, val, f"no such setting{hint}", source="--set"))
            continue
        cur, problem = data, None
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            here = fmt_loc(parts[:i])
            if isinstance(part, int):
                if not isinstance(cur, list):
                    problem = f"{here} is not a list" + (" in this file" if cur is None else "")
                elif part >= len(cur):
                    problem = f"index {part} out of range (length {len(cur)})"
            elif not isinstance(cur, dict):
                problem = f"{here} is not a section"
            if problem:
                break
            if last:
                cur[part] = val
            else:
                if isinstance(cur, dict) and cur.get(part) is None:
                    default = LIST_DEFAULTS.get(tuple(parts[:i + 1]))
                    if isinstance(parts[i + 1], int) and default is not None:
                        cur[part] = default()
                    elif not isinstance(parts[i + 1], int):
                        cur[part] = {}  # a section the file leaves to its defaults
                cur = cur.get(part) if isinstance(cur, dict) else cur[part]
        if problem:
            probs.append(ConfigProblem(key, val, problem, source="--set"))
    return probs


# ----------------------------------------------------------------------------- loading


@dataclass
class Read:
    """What reading an experiment gave: the experiment (None if any problem) and the problems."""

    experiment: Experiment | None
    problems: list[ConfigProblem]
    locator: Locator


def read_experiment(path: str | Path | None = None, sets: list[str] | None = None,
                    text: str | None = None) -> Read:
    """Read, override (``--set``) and validate an experiment, collecting every problem."""
    source = str(path) if path is not None else "<text>"
    loc8 = Locator(source)
    if text is None:
        text, why = read_text(path)
        if text is None:
            return Read(None, [ConfigProblem("", MISSING, why, source=source)], loc8)
    parsed = parse(text)
    loc8.lines = parsed.lines
    problems = [ConfigProblem(fmt_loc(p), v if v is not None else MISSING, r, line, source)
                for p, v, r, line in parsed.problems]
    data = parsed.data
    sets_parsed, set_probs = parse_set(sets or [])
    problems += set_probs
    if data is None and not parsed.problems:
        problems.append(ConfigProblem("", MISSING, "the file is empty (write {} for all defaults)", None, source))
    elif data is not None and not isinstance(data, dict):
        problems.append(ConfigProblem("", data, "the file must be a mapping of sections", 1, source))
    if not isinstance(data, dict):
        return Read(None, problems, loc8)
    problems += apply_sets(data, sets_parsed)
    loc8.set_paths = {p: (k, v) for p, v, k in sets_parsed}
    loc8.data = data
    exp, vprobs = validate(data, loc8)
    problems += vprobs
    return Read(exp if not problems else None, problems, loc8)


def load_experiment(path: str | Path | None = None, sets: list[str] | None = None,
                    text: str | None = None) -> Experiment:
    """Read, override (``--set``) and validate an experiment; raise :class:`ConfigError`.

    Either ``path`` (a YAML file) or ``text`` (YAML source).  The result is *not* yet resolved:
    see :func:`nfexp.prepare.resolve` (or :func:`nfexp.prepare.prepare`, which does both and checks
    every derived quantity).
    """
    r = read_experiment(path, sets, text)
    if r.problems:
        raise ConfigError(r.problems)
    return r.experiment


def dump_yaml(exp: Experiment) -> str:
    """The experiment as YAML (``mode='json'`` so tuples become lists)."""
    return yaml_text(exp.model_dump(mode="json"))


def yaml_text(data) -> str:
    """Plain data as the YAML of a run's ``config.resolved.yaml``: keys in their order, short lists
    inline, lines of about 100 characters.  libyaml's emitter where PyYAML has it (its wheels
    do): 5x as fast as the pure-Python one (12 -> 2.6 ms for the headline; it wrote 3 % of the
    suite's time); it folds long quoted strings at other places, the same data either way."""
    return yaml.dump(data, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False,
                     default_flow_style=None, width=100)
