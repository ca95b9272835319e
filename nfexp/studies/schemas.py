"""The files of studies: sweep files, tuning files and disturbance-study batteries (pydantic).

A **sweep file** names a base experiment and its axes; every axis sets config paths (the paths of
``nfexp run --set``) and the runs are the cartesian product of the axes, the last one fastest:

* ``{path: P, values: [...]}`` (``type: grid``, the default): one column; ``values`` is a list or
  ``linspace(a, b, n)``, ``logspace(a, b, n)`` (10^a .. 10^b), ``geomspace(a, b, n)``,
  ``range(a, b[, step])`` (integers, b excluded);
* ``{type: zip, axes: [{path, values}, ...]}``: lists of equal length advanced together;
* ``{type: random, n: N, seed: S, params: [{path, low, high, scale: uniform|log}, ...]}``: N samples;
  each parameter's stream depends only on the seed and its path (not on its place in the list);
* ``{type: repeats, n: N}``: N runs whose ``seed`` are the children of the base experiment's seed
  (``numpy.random.SeedSequence(seed).spawn``); the column ``repeat`` is the child's index.

``path`` may be a list of paths given the same value (``name`` then names the column), e.g. both
entries of K_D.  A **tuning file** names a base experiment, the parameters Optuna searches (ranges or
choices), the objective (a weighted sum of metrics, minimised) and its constraints.  A **battery**
(``nfexp disturb --scenarios``) maps scenario and controller names to YAML fragments: overrides
of the base experiment written as nested sections or as ``path=value`` items.
"""
from __future__ import annotations

import math
import re
import typing
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import Field, field_validator, model_validator

from ..config.schema import Strict
from ..metricdefs import DEFAULT_RANK, KERNEL_WALL, RANKABLE, REALTIME_FACTOR

#: the most runs one sweep may expand to
MAX_RUNS = 100_000
#: a config path as ``--set`` takes it
PATH_RE = r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+|\[[0-9]+\])*$"      # ASCII only (no other letters)
#: a name that is also a folder name and an experiment name
NAME_RE = r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"
#: the metrics a run's metrics.json holds (the ones a sweep can rank by or a tuning minimise)
METRICS = RANKABLE
#: columns every summary has besides the swept values and the metrics (a swept column may not take these)
RESERVED = {"run_id", "seed", "status", "message", "wall_s", KERNEL_WALL, "run_dir", "trial", "objective",
            "feasible", "scenario", "controller", "samples", "steps", "sim_s", REALTIME_FACTOR}

Name = Annotated[str, Field(pattern=NAME_RE, max_length=100)]
Metric = Literal[METRICS]  # type: ignore[valid-type]


class Spec(Strict):
    """Base of the study files: unknown keys are errors, numbers finite, YAML booleans only where
    a boolean is meant; swept values (``values``, ``choices``) may be anything, booleans included."""

    _ANY: typing.ClassVar[tuple] = ("values", "choices")
    _KEEP_ITEMS: typing.ClassVar[tuple] = ("axes", "params", "set")


class Target(Spec):
    """Where a value goes: one config path, or several given the same value."""

    path: Union[str, list[str]] = Field(
        description="config path as --set takes it (controller.gains.K_F, controller.gains.K_D[0]); "
                    "a list sets every path to the same value",
        json_schema_extra={"anyOf": [{"type": "string", "pattern": PATH_RE},
                                     {"type": "array", "items": {"type": "string", "pattern": PATH_RE},
                                      "minItems": 1, "maxItems": 100}]})
    name: Optional[Name] = Field(None, description="column name in the summary (default: the path; "
                                                   "needed when path is a list)")

    @field_validator("path", mode="before")
    @classmethod
    def _path(cls, v):
        items = v if isinstance(v, list) else [v]
        if not isinstance(v, (str, list)) or not items or len(items) > 100:
            raise ValueError("expected a config path (a.b.c or a.b[0]) or a list of 1 to 100 of them")
        for p in items:
            if not isinstance(p, str) or len(p) > 300 or not re.fullmatch(PATH_RE, p):
                raise ValueError(f"{p!r} is not a config path (use a.b.c or a.b[0])")
        return v

    @property
    def paths(self) -> list[str]:
        return [self.path] if isinstance(self.path, str) else list(self.path)

    @property
    def column(self) -> str:
        return self.name or self.paths[0]

    @model_validator(mode="after")
    def _named(self):
        if not isinstance(self.path, str) and len(self.path) > 1 and self.name is None:
            raise ValueError("several paths need a name (the summary's column)")
        if (self.column in RESERVED and self.paths != ["seed"]) or self.column in METRICS:   # (a seed axis is the seed column)
            raise ValueError(f"the column name {self.column!r} is taken by the summary: give another name")
        return self


Values = Union[Annotated[list[Any], Field(max_length=MAX_RUNS)], str]


class GridAxis(Target):
    type: Literal["grid"] = Field("grid", description="grid: one column of values (the default type)")
    values: Values = Field(description="a list (any YAML values), or linspace(a, b, n), logspace(a, b, n) "
                                       "(10^a .. 10^b), geomspace(a, b, n), range(a, b[, step]) (integers)")


class ZipMember(Target):
    values: Values = Field(description="as a grid axis' values; every member the same length")


class ZipAxis(Spec):
    type: Literal["zip"] = Field(description="zip: lists advanced together (one run per position)")
    axes: list[ZipMember] = Field(min_length=1, max_length=100, description="the lists (equal lengths)")


def _check_range(p):
    """A sampled or searched parameter's range (low, high, scale) as its own validator returns it."""
    if not p.low < p.high:
        raise ValueError(f"need low < high (got {p.low:g}, {p.high:g})")
    if p.scale == "log" and not p.low > 0:
        raise ValueError(f"scale: log needs low > 0 (got {p.low:g})")
    return p


class RandomParam(Target):
    low: float = Field(description="lower end of the range")
    high: float = Field(description="upper end of the range")
    scale: Literal["uniform", "log"] = Field("uniform", description="uniform, or log: log-uniform (needs low > 0)")
    integer: bool = Field(False, description="round to an integer (low and high included)")

    @model_validator(mode="after")
    def _range(self):
        return _check_range(self)


class RandomAxis(Spec):
    type: Literal["random"] = Field(description="random: n samples of every parameter from its range")
    n: int = Field(ge=1, le=MAX_RUNS, description="number of samples (runs along this axis)")
    seed: Optional[int] = Field(None, ge=0, description="seed of the samples (default: the base experiment's seed)")
    params: list[RandomParam] = Field(min_length=1, max_length=100, description="the sampled parameters")


class RepeatsAxis(Spec):
    type: Literal["repeats"] = Field(description="repeats: n runs with seeds derived from the base experiment's seed")
    n: int = Field(ge=1, le=MAX_RUNS, description="number of repeats; run i gets the seed of "
                                                  "SeedSequence(seed).spawn(n)[i] (its first 32-bit word)")


Axis = Annotated[Union[GridAxis, ZipAxis, RandomAxis, RepeatsAxis], Field(discriminator="type")]


class SweepSpec(Spec):
    """A sweep: a base experiment, fixed overrides, axes; the runs are the product of the axes."""

    # name, description, base, set as TuneSpec's, but each says what it names or overrides (a sweep's runs, a
    # study's trials): declared in each spec, in the order of the config reference
    name: Optional[Name] = Field(None, description="names the sweep's folder (default: the file's name)")
    description: str = Field("", description="free text")
    base: str = Field(min_length=1, description="the base experiment (YAML), relative to this file")
    set: list[str] = Field([], max_length=1000, description="overrides of every run, path=value as --set takes them")
    axes: list[Axis] = Field(min_length=1, max_length=100, description="the axes (their product is the sweep)")
    rank: Metric = Field(DEFAULT_RANK, description="the metric of the table of best runs (lowest first)")


#: what a study keeps of each run, by default (sweeps; tuning and disturbance studies keep full runs)
DEFAULT_KEEP = "decimated"
#: the rate of the stored time series of keep: decimated, by default [Hz]
DEFAULT_DECIMATE_HZ = 100.0


def keep_fields(default: str) -> dict:
    """The ``keep``, ``decimate_hz`` and ``batch_runs`` fields of every study (sweeps, tuning,
    disturbance studies): one definition, ``default`` the study's own default ``keep``."""
    return {
        "keep": (Literal["summary", "decimated", "full"], Field(
            default, description=f"what a run leaves (default {default}): full (a run folder each: every table, the "
                                 "record), decimated (one dataset: the summary and the time series at decimate_hz, "
                                 "no run folders), summary (the summary only)")),
        "decimate_hz": (float, Field(DEFAULT_DECIMATE_HZ, gt=0, le=1e9,
                                     description="keep: decimated: the rate of the stored time series [Hz] (every "
                                                 "k-th logged row)")),
        "batch_runs": (Optional[int], Field(None, ge=1, le=MAX_RUNS, description="keep: summary or decimated: runs "
                                            "per batch of the dataset (its files are written, and a resume restarts, "
                                            "a batch at a time; default about 1 % of the runs, 16 to 256)"))}


def _with_keep(model, default: str):
    """``model`` with the :func:`keep_fields` (pydantic's create_model: the fields are declared once)."""
    from pydantic import create_model

    return create_model(model.__name__, __base__=model, __module__=model.__module__, __doc__=model.__doc__,
                        **keep_fields(default))


SweepSpec = _with_keep(SweepSpec, DEFAULT_KEEP)


class _NoFields(Spec):
    """What a study keeps, alone: the command line's --keep and --decimate-hz are checked by it."""


KeepSpec = _with_keep(_NoFields, "full")


class TuneParam(Target):
    low: Optional[float] = Field(None, description="lower end of the range (with high)")
    high: Optional[float] = Field(None, description="upper end of the range")
    scale: Literal["uniform", "log"] = Field("uniform", description="uniform, or log: log-uniform (needs low > 0)")
    integer: bool = Field(False, description="integers only")
    choices: Optional[Annotated[list[Any], Field(min_length=1, max_length=1000)]] = Field(
        None, description="a categorical parameter: these values (instead of low, high)")

    @model_validator(mode="after")
    def _range(self):
        if self.choices is not None:
            if self.low is not None or self.high is not None:
                raise ValueError("give choices or low/high, not both")
            return self
        if self.low is None or self.high is None:
            raise ValueError("give low and high (or choices)")
        return _check_range(self)


class TuneSpec(Spec):
    """A tuning study: Optuna's TPE searches ``params`` to minimise ``objective`` under constraints."""

    name: Optional[Name] = Field(None, description="names the study's folder and the Optuna study (default: the file's name)")
    description: str = Field("", description="free text")
    base: str = Field(min_length=1, description="the base experiment (YAML), relative to this file")
    set: list[str] = Field([], max_length=1000, description="overrides of every trial, path=value as --set takes them")
    params: list[TuneParam] = Field(min_length=1, max_length=100, description="the searched parameters")
    objective: dict[Metric, float] = Field({DEFAULT_RANK: 1.0}, min_length=1,
                                           description="minimise the sum of weight x metric over these metrics")
    require_ok: bool = Field(True, description="a trial whose run did not end ok (diverged, failed) is infeasible")
    limits: dict[Metric, float] = Field({}, description="a trial is feasible only if each of these metrics is <= its bound")
    trials: int = Field(50, ge=1, le=MAX_RUNS, description="finished trials to reach (a resumed study continues to this)")
    seed: int = Field(0, ge=0, description="seed of the TPE sampler")
    startup_trials: int = Field(10, ge=0, le=MAX_RUNS, description="TPE's random trials before it models the objective")
    start_from_base: bool = Field(True, description="the first trial is the base experiment's own values (when "
                                                    "they are inside the ranges)")


TuneSpec = _with_keep(TuneSpec, "full")


Fragment = Union[dict[str, Any], Annotated[list[str], Field(max_length=1000)]]


class Battery(Spec):
    """The scenarios and controllers of a disturbance study, as YAML fragments (overrides)."""

    description: str = Field("", description="free text")
    baseline: Optional[Name] = Field(None, description="the controller the ratios are taken to (default: the first)")
    scenarios: Optional[dict[Name, Optional[Fragment]]] = Field(
        None, description="scenario name -> overrides of the base experiment (nested sections or path=value items)")
    controllers: Optional[dict[Name, Optional[Fragment]]] = Field(
        None, description="controller name -> overrides of the base experiment")

    @field_validator("scenarios", "controllers")
    @classmethod
    def _some(cls, v):
        if v is not None and not v:
            raise ValueError("give at least one")
        return v

    @model_validator(mode="after")
    def _given(self):
        if self.scenarios is None and self.controllers is None:
            raise ValueError("give scenarios, controllers or both")
        return self


def values_expression(text: str) -> list:
    """The values of ``linspace(a, b, n)``, ``logspace(a, b, n)``, ``geomspace(a, b, n)`` or
    ``range(a, b[, step])``; :class:`ValueError` with the reason otherwise."""
    import numpy as np

    m = re.fullmatch(r"\s*(linspace|logspace|geomspace|range)\s*\((.*)\)\s*", text)
    if not m:
        raise ValueError("not a list nor linspace(a, b, n), logspace(a, b, n), geomspace(a, b, n), range(a, b[, step])")
    fn, args = m.group(1), [a.strip() for a in m.group(2).split(",")]
    try:
        nums = [float(a) for a in args]
    except ValueError:
        raise ValueError(f"{fn}: the arguments must be numbers") from None
    if not all(math.isfinite(x) for x in nums):
        raise ValueError(f"{fn}: the arguments must be finite")
    if fn == "range":
        if len(nums) not in (2, 3) or any(x != int(x) for x in nums):
            raise ValueError("range(a, b[, step]) takes two or three integers")
        a, b, step = int(nums[0]), int(nums[1]), int(nums[2]) if len(nums) == 3 else 1
        if step == 0:
            raise ValueError("range: step must not be 0")
        # the count by arithmetic: len(range()) overflows past 2**63 values
        n = max(0, (b - a + step - 1) // step) if step > 0 else max(0, (a - b - step - 1) // -step)
        if n > MAX_RUNS:
            raise ValueError(f"range: {n} values (more than {MAX_RUNS})")
        return list(range(a, b, step))
    if len(nums) != 3 or nums[2] != int(nums[2]):
        raise ValueError(f"{fn}(a, b, n) takes three numbers, n an integer")
    a, b, n = nums[0], nums[1], int(nums[2])
    if not 0 <= n <= MAX_RUNS:
        raise ValueError(f"{fn}: n = {n} must be in 0 .. {MAX_RUNS}")
    if fn == "geomspace" and not (a > 0 and b > 0):
        raise ValueError("geomspace: a and b must be > 0")
    out = {"linspace": np.linspace, "logspace": np.logspace, "geomspace": np.geomspace}[fn](a, b, n)
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{fn}: the values overflow")
    return [float(v) for v in out]


def split_values(text: str) -> list[str]:
    """``0.5,1,2`` -> ['0.5', '1', '2']; commas inside brackets or quotes do not split (``[5,5],[10,10]``)."""
    out, depth, cur, quote = [], 0, "", None
    for ch in text:
        if quote:
            cur += ch
            if ch == quote:
                quote = None
            continue
        if ch in "'\"":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    out.append(cur.strip())
    return out


def schema_of(kind: str) -> dict:
    """The JSON Schema of a study file: ``sweep``, ``tune`` or ``battery``."""
    model = {"sweep": SweepSpec, "tune": TuneSpec, "battery": Battery}[kind]
    return model.model_json_schema()
