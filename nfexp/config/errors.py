"""Problems with an experiment: one located, one-line message each (path, value, reason, file line)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import yaml

from ..text import escape  # noqa: F401  (re-exported: config.errors.escape)

MISSING = object()
"""A problem's value when there is none to show (a required key, a whole section)."""


class PathError(ValueError):
    """A cross-field problem raised from a root validator, located at a deeper path.

    ``depends`` lists the config sections (path prefixes) the check reads; when the loader has set
    aside a broken field in one of them to look for further problems, the check is not reported
    (it would judge a default the user never chose).
    """

    def __init__(self, loc: tuple, value: Any, msg: str, depends: tuple = ()):
        super().__init__(msg)
        self.loc, self.value, self.msg = loc, value, msg
        self.depends = tuple(depends) or (tuple(loc[:1]),)


class PathErrors(ValueError):
    """Several cross-field problems found in one pass (raised once from a root validator)."""

    def __init__(self, errors: list[PathError]):
        super().__init__("; ".join(e.msg for e in errors))
        self.errors = errors


@dataclass
class ConfigProblem:
    path: str
    value: Any
    reason: str
    line: Optional[int] = None
    source: str = ""

    def __str__(self) -> str:
        where = f"{self.source}:{self.line}: " if self.line and self.source else (f"{self.source}: " if self.source else "")
        val = "" if self.value is MISSING else f" = {short(self.value)}"
        path = self.path or "(top level)"
        return escape(f"{where}{path}{val}: {self.reason}".replace("\n", " "))


class ConfigError(Exception):
    """One or more problems with an experiment; ``str()`` gives one line per problem."""

    def __init__(self, problems: list[ConfigProblem]):
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


def short(v: Any) -> str:
    """A value as the user wrote it (YAML flow style), cut to 80 characters."""
    s = repr(v) if isinstance(v, str) else yaml.safe_dump(v, default_flow_style=True, width=10**6).strip()
    if s.endswith("\n..."):
        s = s[:-4].strip()
    if s.endswith("..."):
        s = s[:-3].strip()
    return s if len(s) <= 80 else s[:77] + "..."




def fmt_loc(loc: tuple) -> str:
    """('a', 'b', 0, 'c') -> 'a.b[0].c'."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out
