"""Reading an experiment file safely: hostile or surprising YAML is refused with a located line.

* only a regular file of at most :data:`MAX_BYTES` is read (never a device, a pipe or a folder);
* scalars follow YAML 1.2's core schema, so numbers mean what a person reads: ``010`` and ``1:30``
  (octal and base-60 in YAML 1.1) are refused with the reason, ``1e-6`` is a number, dates are text;
* a key given twice is an error naming both lines (PyYAML would keep the last silently);
* aliases may not expand to more than :data:`MAX_NODES` values (an "alias bomb") nor refer to
  themselves; nesting deeper than :data:`MAX_DEPTH` is refused;
* every problem found is returned, each with its line; nothing raises at the caller.
"""
from __future__ import annotations

import copy
import functools
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path

import yaml

MAX_BYTES = 1_000_000
MAX_NODES = 100_000
MAX_DEPTH = 64


@dataclass(frozen=True)
class Surprise:
    """A scalar YAML 1.1 would read as a number a person would not (never validates)."""

    text: str
    reason: str


@dataclass
class Parsed:
    data: object = None
    lines: dict = field(default_factory=dict)        # key path -> 1-based line
    problems: list = field(default_factory=list)     # (path tuple, value, reason, line)


_INT = re.compile(r"^(?:[-+]?(?:0|[1-9][0-9_]*)|0x[0-9a-fA-F_]+|0o[0-7_]+)$")
_FLOAT = re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9][0-9_]*(?:\.[0-9_]*)?)(?:[eE][-+]?[0-9]+)?"
                    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$")
_SEXAGESIMAL = re.compile(r"^[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?$")
_LEADING_ZERO = re.compile(r"^[-+]?0[0-9_]+$")
_BOOL = re.compile(r"^(?:yes|Yes|YES|no|No|NO|true|True|TRUE|false|False|FALSE|on|On|ON|off|Off|OFF)$")
_NULL = re.compile(r"^(?:~|null|Null|NULL|)$")
_SURPRISE_TAG = "tag:nfexp.invalid,2026:surprise"


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 core numbers, no timestamps, and the YAML 1.1 surprises flagged."""

    yaml_implicit_resolvers: dict = {}


_Loader.add_implicit_resolver("tag:yaml.org,2002:bool", _BOOL, list("yYnNtTfFoO"))
_Loader.add_implicit_resolver("tag:yaml.org,2002:null", _NULL, ["~", "n", "N", ""])
_Loader.add_implicit_resolver(_SURPRISE_TAG, _SEXAGESIMAL, list("-+0123456789"))
_Loader.add_implicit_resolver(_SURPRISE_TAG, _LEADING_ZERO, list("-+0"))
_Loader.add_implicit_resolver("tag:yaml.org,2002:int", _INT, list("-+0123456789"))
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
_Loader.add_implicit_resolver("tag:yaml.org,2002:merge", re.compile(r"^(?:<<)$"), ["<"])


def _construct_surprise(loader, node):
    text = node.value
    if _SEXAGESIMAL.match(text):
        why = (f"YAML 1.1 would read this as a base-60 number ({_sexagesimal(text):g}); write the number "
               f"itself, or quote it if text is meant")
    else:
        why = (f"a leading zero, which YAML 1.1 reads as an octal number: write {int(text.replace('_', ''))} "
               f"for the decimal number, 0o{text.lstrip('+-0')} for octal, or quote it if text is meant")
    return Surprise(text, why)


def _sexagesimal(text: str) -> float:
    sign = -1.0 if text.startswith("-") else 1.0
    v = 0.0
    for part in text.lstrip("+-").replace("_", "").split(":"):
        v = v * 60 + float(part)
    return sign * v


def _construct_int(loader, node):
    text = node.value.replace("_", "")
    if text.startswith("0x"):
        return int(text, 16)
    if text.startswith("0o"):
        return int(text[2:], 8)
    return int(text)


def _construct_float(loader, node):
    text = node.value.replace("_", "").lower()
    if text.endswith(".inf"):
        return float("-inf") if text.startswith("-") else float("inf")
    if text == ".nan":
        return float("nan")
    return float(text)


_Loader.add_constructor(_SURPRISE_TAG, _construct_surprise)
_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)
_Loader.add_constructor("tag:yaml.org,2002:float", _construct_float)


def read_text(path: str | Path) -> tuple[str | None, str | None]:
    """(text, None) or (None, why not): a regular file of at most MAX_BYTES of UTF-8."""
    try:
        st = os.stat(path)
    except OSError as ex:
        return None, f"cannot read file ({ex.strerror})"
    if stat.S_ISDIR(st.st_mode):
        return None, "is a folder, not a file"
    if not stat.S_ISREG(st.st_mode):
        return None, "not a regular file (a device, a pipe or a socket is never read)"
    if st.st_size > MAX_BYTES:
        return None, f"the file is {st.st_size} bytes; experiment files are at most {MAX_BYTES} bytes"
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_BYTES + 1)
    except OSError as ex:
        return None, f"cannot read file ({ex.strerror})"
    if len(raw) > MAX_BYTES:
        return None, f"the file is larger than {MAX_BYTES} bytes"
    try:
        return raw.decode("utf-8"), None
    except UnicodeDecodeError as ex:
        return None, f"not a text file ({ex.reason} at byte {ex.start})"


def _walk(root, out: Parsed) -> bool:
    """Line map, duplicate keys, alias expansion and depth of the composed document; False if unsafe."""
    size: dict[int, int] = {}
    active: set[int] = set()
    ok = True

    def count(node, depth):
        nonlocal ok
        key = id(node)
        if key in size:
            return size[key]
        if key in active:
            ok = False
            out.problems.append(((), None, "an alias refers to itself (a recursive alias)", node.start_mark.line + 1))
            return MAX_NODES + 1
        if depth > MAX_DEPTH:
            ok = False
            out.problems.append(((), None, f"nested more than {MAX_DEPTH} levels deep", node.start_mark.line + 1))
            return MAX_NODES + 1
        active.add(key)
        n = 1
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                n += count(k, depth + 1) + count(v, depth + 1)
                if not ok:
                    break
        elif isinstance(node, yaml.SequenceNode):
            for v in node.value:
                n += count(v, depth + 1)
                if not ok:
                    break
        active.discard(key)
        size[key] = n
        return n

    total = count(root, 0)
    if ok and total > MAX_NODES:
        out.problems.append(((), None, f"the document (its aliases expanded) holds more than {MAX_NODES} values",
                             root.start_mark.line + 1))
        ok = False
    if not ok:
        return False

    def lines(node, path, seen):
        if id(node) in seen:        # an alias: its lines are the anchor's
            return
        seen = seen | {id(node)}
        if isinstance(node, yaml.MappingNode):
            first: dict = {}
            for k, v in node.value:
                name = k.value if isinstance(k, yaml.ScalarNode) else None
                if name is not None and name in first:
                    out.problems.append((path + (name,), None,
                                         f"key given twice (lines {first[name]} and {k.start_mark.line + 1}); "
                                         f"only one is kept", k.start_mark.line + 1))
                elif name is not None:
                    first[name] = k.start_mark.line + 1
                p = path + (name,)
                out.lines.setdefault(p, k.start_mark.line + 1)
                lines(v, p, seen)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                p = path + (i,)
                out.lines.setdefault(p, v.start_mark.line + 1)
                lines(v, p, seen)

    lines(root, (), frozenset())
    return True


def parse(text: str) -> Parsed:
    """Parse an experiment's YAML text; every problem in ``problems`` (data None if unusable).

    Memoised on the text (a sweep builds hundreds of runs from one file): each call returns its own
    copy, which the caller may change.
    """
    p = _parse(text)
    return Parsed(_copy_tree(p.data), dict(p.lines), list(p.problems))


def _copy_tree(x):
    """A copy of parsed YAML data: its mappings and lists new, the scalars (immutable) shared;
    anything else deep-copied (several times faster than ``copy.deepcopy`` of the whole tree)."""
    if isinstance(x, dict):
        return {k: _copy_tree(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_copy_tree(v) for v in x]
    if x is None or isinstance(x, (str, int, float, bool)):
        return x
    return copy.deepcopy(x)


@functools.lru_cache(maxsize=16)
def _parse(text: str) -> Parsed:
    out = Parsed()
    try:
        loader = _Loader(text)
    except yaml.YAMLError as ex:          # the reader refuses a control character before any parsing
        out.problems.append(((), None, f"YAML error: {' '.join(str(ex).split())}", None))
        return out
    try:
        try:
            root = loader.get_single_node()
        except RecursionError:
            out.problems.append(((), None, "nested too deeply to read", None))
            return out
        except yaml.MarkedYAMLError as ex:
            mark = ex.problem_mark
            if "single document" in (ex.context or ""):
                what = "more than one YAML document (a '---' line): an experiment is a single document"
            else:
                what = f"YAML syntax error: {ex.problem or str(ex).splitlines()[0]}"
            out.problems.append(((), None, what, mark.line + 1 if mark else None))
            return out
        except yaml.YAMLError as ex:
            out.problems.append(((), None, f"YAML error: {str(ex).splitlines()[0]}", None))
            return out
        if root is None:
            return out
        if not _walk(root, out):
            return out
        try:
            out.data = loader.construct_document(root)
        except RecursionError:
            out.problems.append(((), None, "nested too deeply to read", None))
        except yaml.MarkedYAMLError as ex:
            mark = ex.problem_mark
            out.problems.append(((), None, f"YAML error: {ex.problem or ex}", mark.line + 1 if mark else None))
        except (yaml.YAMLError, ValueError, TypeError) as ex:
            out.problems.append(((), None, f"YAML error: {ex}", None))
    finally:
        loader.dispose()
    return out


def parse_value(text: str):
    """A ``--set`` value: a YAML scalar or flow collection, read with the same rules as a file.

    A study's runs repeat the same few values (each axis value in many runs): they are read once
    (:func:`_parse_value`) and each caller gets its own copy of the result."""
    problem, data = _parse_value(text) if len(text) <= 200 else _read_value(text)
    if problem is not None:
        raise ValueError(problem)
    return _copy_tree(data)


def _read_value(text: str):
    """(the first problem or None, the data) of a value; not through the files' cache, which values
    would push the files out of."""
    p = _parse.__wrapped__(text)
    return (p.problems[0][2] if p.problems else None), p.data


#: short values (every axis value of a study) are read once
_parse_value = functools.lru_cache(maxsize=4096)(_read_value)
