"""Resolution: fill every default that depends on the models, so a config stands alone.

The subsystems default to the paper's (eq. 3.7); an input's ``range: null`` becomes the span of
its signal along the controller's reference over the whole move (whatever ``simulation.t_end``,
so a shortened run has the rule base of the full one).  The result is written to
``config.resolved.yaml``; loading and resolving it again gives the same experiment, and a run is
a pure function of it.
"""
from __future__ import annotations

import numpy as np
from pydantic import ValidationError

from ..config.errors import ConfigError, ConfigProblem, fmt_loc
from ..config.loader import problems_from_validation
from ..config.schema import Experiment, paper_subsystems
from ..layout import PC
from ..models.reference import path_ref
from .pack import controller_params

#: the fastest reference a resolved rule base accepts: rad/s (and rad/s^2)
MAX_RATE = 1e6


def reference_table(P: np.ndarray, t: np.ndarray) -> np.ndarray:
    """phi_d, phi_d', phi_d'' of the controller (block P, layout PC) at the times t (rows)."""
    out = np.empty((len(t), 3))
    for i, ti in enumerate(t):
        out[i] = path_ref(float(ti), P)
    return out


def signal_ranges(exp: Experiment, locator=None, P: np.ndarray | None = None) -> dict[str, tuple[float, float]]:
    """Default spread of the membership-function centres for each input signal.

    Spans are taken over the whole move (one period for periodic motion), independent of
    simulation.t_end.  theta (and theta_d) span the controller's theta_d; velocities (dtheta, v,
    dtheta_d) span +-max|theta_d'|; accelerations (dv, ddtheta_d) +-max|theta_d''|; e: +-0.05 rad;
    de, s: +-0.2 rad/s.  Degenerate spans get a floor (0.1 rad, 0.05 rad/s, 0.05 rad/s^2).
    ``P``: the controller's parameter block of ``exp`` if the caller has it (:func:`controller_params`).
    """
    P = controller_params(exp) if P is None else P
    pa = exp.reference.path
    key = (P[list(_PATH_SLOTS)].tobytes(), pa.model_dump_json())
    hit = _RANGES.get(key)
    if hit is not None:                  # a sweep's runs share their reference: evaluated once
        return dict(hit)
    out = _signal_ranges(P, pa, locator)
    if len(_RANGES) >= 256:
        _RANGES.clear()
    _RANGES[key] = dict(out)
    return out


#: signal_ranges by (the slots of P that path_ref and the spans read, the path section): a pure
#: function of the two, so a sweep of gains evaluates its one reference once
_RANGES: dict = {}
_PATH_SLOTS = (PC.path_profile, PC.phi_start, PC.phi_end, PC.path_duration, PC.path_t_start, PC.path_motion,
               PC.dwell, PC.accel_fraction, PC.theta_offset)


def _signal_ranges(P: np.ndarray, pa, locator) -> dict[str, tuple[float, float]]:
    # one move (one period if periodic) from its start, 200 samples a second (at most 20001):
    # before t_start the reference holds the start, which the move's first sample is
    span = pa.duration if pa.motion == "point_to_point" else 2.0 * (pa.duration + pa.dwell)
    t = pa.t_start + np.linspace(0.0, span, min(20001, max(201, int(span * 200) + 1)))
    tab = reference_table(P, t)
    theta = tab[:, 0] + P[PC.theta_offset]
    th_lo, th_hi = float(theta.min()), float(theta.max())
    if th_hi - th_lo < 0.2:
        mid = 0.5 * (th_lo + th_hi)
        th_lo, th_hi = mid - 0.1, mid + 0.1
    vmax = max(float(np.abs(tab[:, 1]).max()), 0.05)
    amax = max(float(np.abs(tab[:, 2]).max()), 0.05)
    if not (np.all(np.isfinite(tab)) and vmax <= MAX_RATE and amax <= MAX_RATE):
        raise ConfigError([locate(locator, ("reference", "path", "duration"), pa.duration,
                                  f"the reference moves at up to {vmax:.3g} rad/s and {amax:.3g} rad/s^2 "
                                  f"(span / duration): too fast to follow (at most {MAX_RATE:g})")])
    r = lambda x: round(x, 6)  # noqa: E731 - keep the resolved file readable
    th = (r(th_lo), r(th_hi))
    vel = (r(-vmax), r(vmax))
    acc = (r(-amax), r(amax))
    return {"theta": th, "theta_d": th, "dtheta": vel, "v": vel, "dtheta_d": vel,
            "dv": acc, "ddtheta_d": acc, "e": (-0.05, 0.05), "de": (-0.2, 0.2), "s": (-0.2, 0.2)}


def locate(locator, loc: tuple, value, reason: str) -> ConfigProblem:
    """A problem at a config location, placed in the user's file by the loader's locator if given."""
    return locator.problem(loc, value, reason) if locator is not None else ConfigProblem(fmt_loc(loc), value, reason)


def resolve(exp: Experiment, locator=None, P: np.ndarray | None = None) -> Experiment:
    """A new :class:`Experiment` with the rule base and its centre spans filled in.

    Loading its dump gives the same object, and resolving a resolved experiment changes nothing
    (and evaluates no reference).  ``locator`` (from :func:`nfexp.config.loader.read_experiment`)
    places a problem in the user's file; ``P``: the controller's parameter block of ``exp`` if the
    caller has it (resolution changes nothing it is made of).

    Resolution changes the compensator section only, and the resolved section is a pure function
    of the given section and (when an input's range is open) the reference's spans: it is memoised
    on the two (:data:`_RESOLVED`), so a sweep that does not sweep the rule base validates the
    resolved section once; the other sections are the given experiment's, validated already
    (the cross-section checks that read the compensator read nothing else but its type, which
    resolution keeps).  A miss validates the whole resolved experiment, as without the memo.  The
    result shares its sections with ``exp`` (and the memoised compensator with other results):
    nothing in nfexp changes a config once it is validated.
    """
    comp = exp.controller.compensator
    open_ = comp.subsystems is None or any(inp.range is None and inp.centres is None
                                           for sub in comp.subsystems for inp in sub.inputs)
    ranges = signal_ranges(exp, locator, P) if open_ else None
    key = (comp.model_dump_json(), None if ranges is None else tuple(sorted(ranges.items())))
    hit = _RESOLVED.get(key)
    if hit is not None:
        return exp.model_copy(update={"controller": exp.controller.model_copy(update={"compensator": hit})})
    res = _resolve(exp, ranges, locator)
    if len(_RESOLVED) >= 64:
        _RESOLVED.clear()
    _RESOLVED[key] = res.controller.compensator
    return res


#: the resolved compensator section by (the given section as JSON, the reference's spans or None):
#: see :func:`resolve`
_RESOLVED: dict = {}


def _resolve(exp: Experiment, ranges, locator) -> Experiment:
    """:func:`resolve` without the memo: the dump, filled in, validated as a whole."""
    data = exp.model_dump()                  # a new tree: the given experiment is left as it is
    comp = data["controller"]["compensator"]
    if comp["subsystems"] is None:
        comp["subsystems"] = [s.model_dump() for s in paper_subsystems()]
    for inp in (inp for sub in comp["subsystems"] for inp in sub["inputs"]):
        if inp["range"] is None and inp["centres"] is None:
            inp["range"] = ranges[inp["signal"]]
    try:
        return Experiment.model_validate(data)
    except ValidationError as err:
        if locator is None:
            raise ConfigError(problems_from_validation(err, data, {}, "(resolved)", {})) from None
        raise ConfigError(problems_from_validation(err, data, locator.lines, locator.source,
                                                   locator.set_paths)) from None
