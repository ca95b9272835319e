"""SI unit strings of :mod:`nfexp.layout` ("N m s/rad", "kg m^2", "1/s") as FMI base-unit exponents,
and as the unit strings Modelica tools expect in a model description ("N.m.s/rad", "kg.m2", "1/s").

Modelica's unit syntax (Modelica Language Specification, 19.1): factors joined by ".", a power as
digits after the factor ("m2", "s-1"), one "/" with a single factor or a parenthesised product after it.
"""
from __future__ import annotations

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: derived units in base exponents
DERIVED = {"N": {"kg": 1, "m": 1, "s": -2}, "Hz": {"s": -1}}


def exponents(unit: str) -> dict[str, int]:
    """Base-unit exponents of a unit string: factors separated by spaces, ``x^n`` powers, one ``/``."""
    if not unit:
        return {}
    num, _, den = unit.partition("/")
    out: dict[str, int] = {}
    for sign, part in ((1, num), (-1, den)):
        for tok in part.split():
            name, _, p = tok.partition("^")
            n = int(p) if p else 1
            if name == "1":
                continue
            parts = DERIVED.get(name, {name: 1} if name in BASE else None)
            if parts is None:
                raise ValueError(f"unknown unit {name!r} in {unit!r}")
            for b, e in parts.items():
                out[b] = out.get(b, 0) + sign * n * e
    return {b: e for b, e in out.items() if e}


def fmt(exps: dict[str, int]) -> str:
    """A unit string of base exponents (numerator, then ``/`` and the denominator)."""
    def side(items):
        return " ".join(b if e == 1 else f"{b}^{e}" for b, e in items)
    pos = [(b, e) for b in BASE if (e := exps.get(b, 0)) > 0]
    neg = [(b, -e) for b in BASE if (e := exps.get(b, 0)) < 0]
    if not pos and not neg:
        return ""
    return (side(pos) or "1") + ("/" + side(neg) if neg else "")


def inverse(unit: str) -> str:
    """1/unit as a unit string ("rad/s" -> "s/rad")."""
    return fmt({b: -e for b, e in exponents(unit).items()})


def inverse_time(unit: str) -> str:
    """unit/s as a unit string ("rad" -> "rad/s", "rad/s" -> "rad/s^2"): the unit of a derivative."""
    e = exponents(unit)
    e["s"] = e.get("s", 0) - 1
    return fmt({b: x for b, x in e.items() if x})


def modelica(unit: str) -> str:
    """A layout unit string in Modelica's syntax: "N m" -> "N.m", "kg m^2" -> "kg.m2",
    "rad/s^2" -> "rad/s2", "N m s/rad" -> "N.m.s/rad", "1/s" -> "1/s", "m^2/(s)" forms with
    several denominator factors -> "kg/(m.s2)"."""
    if not unit:
        return ""
    num, _, den = unit.partition("/")

    def product(part: str) -> str:
        return ".".join(tok.replace("^", "") for tok in part.split())

    out = product(num) or "1"
    if den.strip():
        factors = den.split()
        out += "/" + (product(den) if len(factors) == 1 else f"({product(den)})")
    return out


#: display units of the description: an angle in degrees (value_deg = factor * value_rad)
DEG = 57.29577951308232
DISPLAY = {"rad": ("deg", DEG), "rad/s": ("deg/s", DEG), "rad/s^2": ("deg/s2", DEG)}
