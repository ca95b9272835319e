"""Loading an experiment: YAML in, ``--set`` overrides, validation, every problem located.

Loading never raises a traceback at the user: :func:`load_experiment` collects every problem as
a :class:`~nfexp.config.errors.ConfigProblem` (path, value, reason, file line) and raises one
:class:`~nfexp.config.errors.ConfigError` holding them all.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from .errors import MISSING, ConfigError, ConfigProblem, PathError, fmt_loc
from .schema import Experiment, _Bool


def _line_map(text: str) -> dict[tuple, int]:
    """Map each YAML key path to its 1-based line (from the node marks yaml keeps)."""
    lines: dict[tuple, int] = {}
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return lines

    def walk(node, path):
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                p = path + (k.value,)
                lines[p] = k.start_mark.line + 1
                walk(v, p)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                p = path + (i,)
                lines[p] = v.start_mark.line + 1
                walk(v, p)

    if root is not None:
        walk(root, ())
    return lines


def _lookup(data: Any, loc: tuple) -> Any:
    cur = data
    for part in loc:
        try:
            cur = cur[part]
        except (KeyError, IndexError, TypeError):
            return MISSING
    return cur


def problems_from_validation(err: ValidationError, data: Any, lines: dict, source: str,
                              set_paths: dict[tuple, tuple[str, Any]]) -> list[ConfigProblem]:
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
        if isinstance(ctx_err, PathError):
            loc = loc + ctx_err.loc
            value, reason = ctx_err.value, ctx_err.msg
        else:
            value = e.get("input", MISSING)
            reason = e["msg"]
            if reason.startswith("Value error, "):
                reason = reason[len("Value error, "):]
            if isinstance(value, _Bool):
                value, reason = value.value, "true/false is not allowed here (YAML reads yes/no/on/off as booleans)"
            elif e["type"] == "extra_forbidden":
                reason = "unknown key"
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
        path = fmt_loc(loc)
        line = None
        for n in range(len(loc), 0, -1):
            if loc[:n] in lines:
                line = lines[loc[:n]]
                break
        src = source
        # a problem inside a --set value, or in a section only a --set created, or in a list
        # whose element a --set replaced
        key = next((loc[:n] for n in range(len(loc), 0, -1) if loc[:n] in set_paths), None)
        if key is None and loc and (loc not in lines or not isinstance(_lookup(data, loc), dict)):
            key = next((k for k in set_paths if k[:len(loc)] == loc), None)
            if key is not None and loc not in lines:
                path, value = set_paths[key][0], set_paths[key][1]
        if key is not None:
            src, line = "--set " + set_paths[key][0], None
            if e.get("type") == "extra_forbidden":
                reason = "no such setting"
        out.append(ConfigProblem(path, value, reason, line, src))
    return out


# ----------------------------------------------------------------------------- loading


def parse_set(items: list[str]) -> list[tuple[tuple, Any, str]]:
    """Parse ``path.to.key=value`` items; values are YAML scalars (or flow collections)."""
    out, probs = [], []
    for item in items:
        if "=" not in item:
            probs.append(ConfigProblem(item, MISSING, "expected path.to.key=value", source="--set"))
            continue
        key, raw = item.split("=", 1)
        key = key.strip()
        if not re.fullmatch(r"[A-Za-z_][\w]*(\.[\w]+|\[\d+\])*", key):
            probs.append(ConfigProblem(key, raw, "not a valid path (use a.b.c or a.b[0])", source="--set"))
            continue
        parts: list[Any] = []
        for tok in re.findall(r"[A-Za-z_]\w*|\d+", key):
            parts.append(int(tok) if tok.isdigit() else tok)
        try:
            val = yaml.safe_load(raw)
        except yaml.YAMLError as ex:
            probs.append(ConfigProblem(key, raw, f"value is not valid YAML ({ex.__class__.__name__})", source="--set"))
            continue
        out.append((tuple(parts), val, key))
    if probs:
        raise ConfigError(probs)
    return out


def apply_sets(data: dict, sets: list[tuple[tuple, Any, str]]) -> list[ConfigProblem]:
    """Apply parsed ``--set`` items to the raw dict in place; return the problems."""
    probs = []
    known_sections = set(Experiment.model_fields)
    for parts, val, key in sets:
        if parts[0] not in known_sections:
            probs.append(ConfigProblem(key, val, f"no such setting (top-level keys: {', '.join(sorted(known_sections))})", source="--set"))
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
                if isinstance(cur, dict) and cur.get(part) is None and not isinstance(parts[i + 1], int):
                    cur[part] = {}  # a section the file leaves to its defaults
                cur = cur.get(part) if isinstance(cur, dict) else cur[part]
        if problem:
            probs.append(ConfigProblem(key, val, problem, source="--set"))
    return probs


def load_experiment(path: str | Path | None = None, sets: list[str] | None = None,
                    text: str | None = None) -> Experiment:
    """Read, override (``--set``) and validate an experiment; raise :class:`ConfigError`.

    Either ``path`` (a YAML file) or ``text`` (YAML source).  The result is *not* yet
    resolved: see :func:`resolve`.
    """
    source = str(path) if path is not None else "<text>"
    if text is None:
        try:
            text = Path(path).read_text()
        except OSError as ex:
            raise ConfigError([ConfigProblem("", MISSING, f"cannot read file ({ex.strerror})", source=source)])
        except UnicodeDecodeError as ex:
            raise ConfigError([ConfigProblem("", MISSING, f"not a text file ({ex.reason})", source=source)])
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as ex:
        mark = getattr(ex, "problem_mark", None)
        line = mark.line + 1 if mark else None
        what = getattr(ex, "problem", None) or str(ex).splitlines()[0]
        raise ConfigError([ConfigProblem("", MISSING, f"YAML syntax error: {what}", line, source)])
    if data is None:
        raise ConfigError([ConfigProblem("", MISSING, "the file is empty (write {} for all defaults)", None, source)])
    if not isinstance(data, dict):
        raise ConfigError([ConfigProblem("", data, "the file must be a mapping of sections", 1, source)])
    lines = _line_map(text)
    parsed = parse_set(sets or [])
    probs = apply_sets(data, parsed)
    if probs:
        raise ConfigError(probs)
    set_paths = {p: (k, v) for p, v, k in parsed}
    try:
        return Experiment.model_validate(data)
    except ValidationError as err:
        raise ConfigError(problems_from_validation(err, data, lines, source, set_paths)) from None


def dump_yaml(exp: Experiment) -> str:
    """The experiment as YAML (``mode='json'`` so tuples become lists)."""
    return yaml.safe_dump(exp.model_dump(mode="json"), sort_keys=False, default_flow_style=None, width=100)
