"""From a file to a run that cannot fail for a reason validation could have found.

:func:`prepare` is what ``nfexp validate`` and ``nfexp run`` both do before anything is written:
read and validate (every problem of the file and the overrides), resolve (the rule base), pack
(every number the models will run on), and check that every derived number is finite, blaming a
bad one on the config field it comes from, with its file and line.
"""
from __future__ import annotations

import math

import numpy as np

from ..config.errors import ConfigError, ConfigProblem, MISSING
from ..config.loader import read_experiment
from ..layout import CONTROLLER_PARAMS, PLANT_PARAMS
from .pack import controller_params, pack, path_steps
from .resolve import locate, resolve

#: where to blame a packed value that has no config source of its own
_BLAME = {"a": ("controller", "model"), "phi_start": ("reference", "path", "start_deg"),
          "phi_end": ("reference", "path", "end_deg"), "lam_d_value": ("reference", "force", "value"),
          "force_amplitude": ("reference", "force", "amplitude")}


def _source_loc(var) -> tuple:
    if var.source:
        return path_steps(var.source)
    return _BLAME.get(var.name, _BLAME["a"] if var.name[:1] == "a" and var.name[1:].isdigit() else ("plant",))


def prepare(path=None, sets: list[str] | None = None, text: str | None = None, on_read=None):
    """The resolved experiment of a file (with overrides), or :class:`ConfigError` with every problem.

    Returns ``(resolved experiment, packed blocks)``.  ``on_read(experiment)`` is called once the
    file is valid, before resolving and packing (which may compile kernels: the CLI says so there).
    """
    r = read_experiment(path, sets, text)
    if r.problems:
        raise ConfigError(r.problems)
    if on_read is not None:
        on_read(r.experiment)
    return prepare_read(r)


def prepare_read(r):
    """:func:`prepare` of a file already read and valid (:func:`nfexp.config.loader.read_experiment`
    with no problems): resolve, pack, check every derived number."""
    loc8 = r.locator
    P = controller_params(r.experiment)          # (resolving changes nothing it is made of: made once)
    res = resolve(r.experiment, loc8, P)
    try:
        pk = pack(res, P)
    except np.linalg.LinAlgError as ex:
        raise ConfigError([locate(loc8, ("controller", "compensator", "fit", "ridge"), res.controller.compensator.fit.ridge,
                                  f"the offline fit's least-squares problem is singular ({ex}): give a ridge > 0")]) from None
    problems: list[ConfigProblem] = []
    for layout, block, owner in ((CONTROLLER_PARAMS, pk.controller.P, "controller"), (PLANT_PARAMS, pk.plant.P, "plant")):
        if np.all(np.isfinite(block)):
            continue
        for var, v in zip(layout, block):
            if not math.isfinite(v):
                problems.append(locate(loc8, _source_loc(var), MISSING,
                                       f"makes the {owner}'s {var.name} ({var.description}) non-finite"))
    if not np.all(np.isfinite(pk.plant.SEG[:, 1:])):
        problems.append(locate(loc8, ("disturbances",), MISSING, "a payload or parameter change makes a1..a7 non-finite"))
    if not np.all(np.isfinite(pk.plant.xp0)):
        problems.append(locate(loc8, ("simulation", "initial"), MISSING, "the initial state is not finite"))
    if not np.all(np.isfinite(pk.controller.z0)):
        problems.append(locate(loc8, ("controller", "compensator"), MISSING, "the initial rule base is not finite"))
    rg = res.controller.regressor
    if res.controller.compensator.type == "regressor" and rg.initial == "nominal":
        for name, (lo, hi) in rg.bounds.items():
            a0 = float(pk.controller.z0[int(name[1]) - 1])
            if not lo <= a0 <= hi:
                problems.append(locate(loc8, ("controller", "regressor", "initial"), "nominal",
                                       f"the nominal {name} = {a0:g} is outside its bounds [{lo:g}, {hi:g}]"))
    if problems:
        raise ConfigError(list({str(p): p for p in problems}.values()))
    return res, pk
