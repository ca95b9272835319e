"""SI unit strings of :mod:`nfexp.layout` ("N m s/rad", "kg m^2", "1/s") as FMI base-unit exponents."""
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
