"""Units of SSP connectors and FMU variables, and the conversion between them.

A unit is what SSP (``ssc:Unit``/``ssc:BaseUnit``, SSP 1.0/2.0 SystemStructureCommon) and
FMI (``UnitDefinitions``/``BaseUnit``, FMI 2.0 sect. 2.2.2, FMI 3.0 sect. 2.4.3) both define:
exponents of the SI base units kg, m, s, A, K, mol, cd plus rad, a factor and an offset, with

    value_in_SI_base_units = factor * value + offset.

Two units convert into each other iff their exponents are equal; from unit 1 to unit 2
(solve f1 x + o1 = f2 y + o2 for y):

    y = (f1 / f2) x + (o1 - o2) / f2.

So ``rad/s`` (factor 1) to ``rpm`` (rad/s with factor 2 pi / 60) is y = 60 / (2 pi) x, and
``Nm`` to ``N.m`` (both kg m2 s-2, factor 1) is the identity.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Optional, Tuple

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    name: str
    exponents: Tuple[int, ...]
    factor: float = 1.0
    offset: float = 0.0

    def base_text(self) -> str:
        parts = [f"{b}{'' if e == 1 else e}" for b, e in zip(BASE, self.exponents) if e]
        return ".".join(parts) or "1"


def _num(raw, default, conv):
    if raw in (None, ""):
        return default
    return conv(raw)


def units_from_xml(units_elem, ns) -> Dict[str, Unit]:
    """``ssd:Units`` / ``ssv:Units`` / ``ssm:Units`` -> {name: Unit} (bad numbers raise ValueError)."""
    out: Dict[str, Unit] = {}
    if units_elem is None:
        return out
    for u in units_elem.findall("ssc:Unit", ns):
        b = u.find("ssc:BaseUnit", ns)
        attrs = b.attrib if b is not None else {}
        exps = tuple(_num(attrs.get(k), 0, int) for k in BASE)
        out[u.get("name")] = Unit(u.get("name"), exps, _num(attrs.get("factor"), 1.0, float),
                                  _num(attrs.get("offset"), 0.0, float))
    return out


def units_from_model_description(md) -> Dict[str, Unit]:
    """An fmpy ModelDescription's UnitDefinitions -> {name: Unit}."""
    out: Dict[str, Unit] = {}
    for u in getattr(md, "unitDefinitions", None) or []:
        b = u.baseUnit
        if b is None:
            out[u.name] = Unit(u.name, (0,) * len(BASE))
            continue
        exps = tuple(int(getattr(b, k, 0) or 0) for k in BASE)
        out[u.name] = Unit(u.name, exps, float(b.factor if b.factor is not None else 1.0),
                           float(b.offset if b.offset is not None else 0.0))
    return out


def variable_unit(var) -> Optional[str]:
    """The unit name of an fmpy model variable (its own, else its declared type's)."""
    if var is None:
        return None
    if getattr(var, "unit", None):
        return var.unit
    dt = getattr(var, "declaredType", None)
    return getattr(dt, "unit", None) or None


class UnitMismatch(ValueError):
    pass


def conversion(src: Unit, dst: Unit) -> Tuple[float, float]:
    """(factor, offset) with dst_value = factor * src_value + offset; UnitMismatch if the
    base units differ."""
    if src.exponents != dst.exponents:
        raise UnitMismatch(f"{src.name!r} ({src.base_text()}) and {dst.name!r} "
                           f"({dst.base_text()}) have different base units")
    return src.factor / dst.factor, (src.offset - dst.offset) / dst.factor


def compose(outer: Tuple[float, float], inner: Tuple[float, float]) -> Tuple[float, float]:
    """outer(inner(x)) for affine maps x -> f x + o."""
    return outer[0] * inner[0], outer[0] * inner[1] + outer[1]


def invert(m: Tuple[float, float]) -> Tuple[float, float]:
    """The inverse of x -> f x + o (f != 0)."""
    return 1.0 / m[0], -m[1] / m[0]
