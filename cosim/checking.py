"""Checking a system before anything runs: each FMU read (cosim.fmumodel), the connections,
the parameter values, unconnected inputs, the algorithm's requirements, and the algebraic
loops (cosim.graph).

Everything found is collected and raised as one :class:`ConfigError`."""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

from .errors import ConfigError
from .fmitypes import is_array, kind
from .fmumodel import (Capabilities, Model, _Model, _read_model, _read_table, read_md,  # noqa: F401
                       read_model, zip_problems)   # (re-exported: their home was here)
from .ssp import ConnectionSpec, SystemSpec


# what a value of each integer type can hold (ctypes would wrap a larger one silently)
INT_RANGES = {"Integer": (-2**31, 2**31 - 1), "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1),
              "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1),
              "UInt32": (0, 2**32 - 1), "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1)}


def convert(var, value, where: str, problems: List[str]):
    """``value`` as the Python value of ``var``'s type, or None with a problem."""
    t = kind(var)
    if is_array(var):
        problems.append(f"{where}: {var.name} is an array variable; setting arrays is not supported")
        return None
    if t in ("Binary", "Clock"):
        problems.append(f"{where}: {var.name} is a {t} variable; only Real, Integer, Enumeration, "
                        "Boolean and String values can be set")
        return None
    try:
        if t == "Real":
            if isinstance(value, bool):
                raise ValueError
            v = float(value)
            if not math.isfinite(v):
                raise ValueError
            return v
        if t in ("Integer", "Enumeration"):
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            v = int(value)
            lo, hi = INT_RANGES.get(getattr(var, "type", ""), (None, None))
            if lo is not None and not lo <= v <= hi:
                problems.append(f"{where}: {value!r} is outside the range of {var.name}, "
                                f"of type {var.type} ({lo}..{hi})")
                return None
            return v
        if t == "Boolean":
            if isinstance(value, str):
                if value.lower() not in ("true", "false", "1", "0"):
                    raise ValueError
                return value.lower() in ("true", "1")
            return bool(value)
        return str(value)
    except (TypeError, ValueError, OverflowError):
        problems.append(f"{where}: {value!r} is not a valid {t} value")
        return None


_convert = convert


@dataclass
class CheckedSystem:
    spec: SystemSpec
    models: Dict[str, Model]
    values: Dict[str, Dict[str, object]]   # component -> variable -> typed value
    warnings: List[str] = field(default_factory=list)
    loops: List[List[str]] = field(default_factory=list)   # algebraic loops (feedthrough SCCs)


def parse_overrides(items: Sequence[str]) -> Dict[str, str]:
    """``['plant.D=0.8', ...]`` -> {'plant.D': '0.8'}; malformed items are a ConfigError."""
    out: Dict[str, str] = {}
    bad = []
    for it in items:
        name, sep, value = it.partition("=")
        if not sep or "." not in name or not value.strip():
            bad.append(f"--set {it!r}: expected INSTANCE.VARIABLE=VALUE")
            continue
        out[name.strip()] = value.strip()
    if bad:
        raise ConfigError(bad)
    return out


def split_name(key: str, names: Sequence[str]) -> Tuple[str, str]:
    """'SuT.motor.J' -> ('SuT.motor', 'J') when 'SuT.motor' is a component: the longest
    component name that prefixes the key (component names of nested systems hold dots)."""
    best = ""
    for n in names:
        if key.startswith(n + ".") and len(n) > len(best):
            best = n
    if best:
        return best, key[len(best) + 1:]
    inst, _, var = key.partition(".")
    return inst, var


def _check_end(con: ConnectionSpec, elem: str, conn: str, role: str, names, models, problems, where) -> bool:
    if elem not in names:
        problems.append(f"{where}: no component named {elem!r}")
        return False
    m = models.get(elem)
    if m is None:
        return False
    v = m.vars.get(conn)
    if v is None:
        problems.append(f"{where}: {elem!r} has no variable {conn!r}")
        return False
    if v.causality != role:
        problems.append(f"{where}: {elem}.{conn} has causality {v.causality!r}, "
                        f"expected {role!r} (connections go output -> input)")
        return False
    if kind(v) in ("Binary", "Clock") or is_array(v):
        what = "an array" if is_array(v) else f"a {v.type} variable"
        problems.append(f"{where}: {elem}.{conn} is {what}; only scalar Real, Integer, "
                        "Enumeration, Boolean and String signals can be connected")
        return False
    return True


def _check_connections(spec: SystemSpec, models, problems) -> Dict[Tuple[str, str], ConnectionSpec]:
    names = {c.name for c in spec.components}
    driven: Dict[Tuple[str, str], ConnectionSpec] = {}
    for con in spec.connections:
        where = f"connection {con}" + (f" (line {con.line})" if con.line else "")
        ok = _check_end(con, con.start_element, con.start_connector, "output", names, models, problems, where)
        ok = _check_end(con, con.end_element, con.end_connector, "input", names, models, problems, where) and ok
        if not ok:
            continue
        src = models[con.start_element].vars[con.start_connector]
        dst = models[con.end_element].vars[con.end_connector]
        if kind(src) != kind(dst) and {kind(src), kind(dst)} != {"Integer", "Enumeration"}:
            problems.append(f"{where}: {con.start_element}.{con.start_connector} is {src.type} but "
                            f"{con.end_element}.{con.end_connector} is {dst.type}; connected "
                            "signals must be of the same type (Real, Integer or Enumeration, "
                            "Boolean or String)")
            continue
        if kind(src) != "Real" and (con.factor != 1.0 or con.offset != 0.0):
            problems.append(f"{where}: a linear transformation (factor {con.factor!r}, offset "
                            f"{con.offset!r}) applies to Real signals only, not to {src.type}")
            continue
        key = (con.end_element, con.end_connector)
        if key in driven:
            problems.append(f"input {key[0]}.{key[1]} is driven twice: by {driven[key]} and by {con}")
        else:
            driven[key] = con
    return driven


def _check_values(spec: SystemSpec, overrides, models, driven, problems) -> Dict[str, Dict[str, object]]:
    names = [c.name for c in spec.components]
    values: Dict[str, Dict[str, object]] = {n: {} for n in names}
    merged: List[Tuple[str, str, object, str]] = []
    for comp in spec.components:
        for var, value in comp.parameters.items():
            merged.append((comp.name, var, value, f"parameter binding {comp.name}.{var}"))
    for key, value in (overrides or {}).items():
        inst, var = split_name(key, names)
        merged.append((inst, var, value, f"--set {key}"))
    for inst, var, value, where in merged:
        if inst not in values:
            problems.append(f"{where}: no component named {inst!r} (components: {', '.join(sorted(names))})")
            continue
        m = models.get(inst)
        if m is None:
            continue
        v = m.vars.get(var)
        if v is None:
            close = [n for n in m.vars if n.lower() == var.lower()]
            hint = f"; did you mean {close[0]!r}?" if close else ""
            problems.append(f"{where}: {inst!r} has no variable {var!r}{hint}")
            continue
        if v.causality not in ("parameter", "input") or v.variability == "constant":
            problems.append(f"{where}: {inst}.{var} has causality {v.causality!r} and variability "
                            f"{v.variability!r}; only parameters and inputs can be set")
            continue
        if v.causality == "input" and (inst, var) in driven:
            problems.append(f"{where}: {inst}.{var} is an input driven by {driven[(inst, var)]}; "
                            "a value cannot also be set")
            continue
        cv = convert(v, value, where, problems)
        if cv is not None:
            values[inst][var] = cv
    return values


def _check_unconnected(spec, models, values, driven, allow, problems, warnings) -> None:
    targeted = {(c.end_element, c.end_connector) for c in spec.connections}
    for inst, m in models.items():
        for v in m.md.modelVariables:
            if v.causality != "input" or (inst, v.name) in driven or v.name in values[inst] \
                    or (inst, v.name) in targeted:
                continue
            msg = f"input {inst}.{v.name} is not connected and has no value"
            if allow:
                warnings.append(msg + f"; it keeps its start value {v.start if v.start is not None else '(none)'}")
            else:
                problems.append(msg + " (connect it, bind it in the .ssd, --set it, "
                                "or allow unconnected inputs)")


def check_system(spec: SystemSpec, overrides: Optional[Mapping[str, object]] = None,
                 allow_unconnected: bool = False, algorithm=None, tick=None) -> CheckedSystem:
    """Check everything that can be checked before running; raise one ConfigError with all
    problems. ``algorithm`` (an :class:`cosim.algorithms.Algorithm`): its requirements of
    the FMUs are checked too (one line per FMU and missing capability). ``tick('check',
    done, total)``: called after each component is read (:class:`cosim.util.StartupProgress`)."""
    problems: List[str] = []
    warnings: List[str] = list(getattr(spec, "warnings", None) or [])
    models: Dict[str, Model] = {}
    allow_unconnected = allow_unconnected or getattr(spec, "single_fmu", False)
    read: Dict[tuple, Model] = {}        # instances of one FMU file: read it once
    n = len(spec.components)
    for i, comp in enumerate(spec.components):
        key = None
        if getattr(comp, "kind", "fmu") != "table" and os.path.exists(comp.source):
            st = os.stat(comp.source)
            key = (os.path.realpath(comp.source), st.st_mtime_ns, st.st_size,
                   getattr(comp, "implementation", None))
        m = read.get(key) if key is not None else None
        if m is not None:
            m = dataclasses.replace(m, spec=comp)
        else:
            m = read_model(comp, problems, warnings)
            if m is not None and key is not None:
                read[key] = m
        if m is not None:
            models[comp.name] = m
        if tick is not None:
            tick("check", i + 1, n)
    driven = _check_connections(spec, models, problems)
    values = _check_values(spec, overrides, models, driven, problems)
    _check_unconnected(spec, models, values, driven, allow_unconnected, problems, warnings)
    if algorithm is not None:
        problems += algorithm.check(models)
    if problems:
        raise ConfigError(problems, spec.path)
    checked = CheckedSystem(spec, models, values, warnings)
    from .graph import _cycle, algebraic_loops
    checked.loops = algebraic_loops(checked)
    breaks = "iterated to convergence" if algorithm is not None and getattr(algorithm, "solves_loops", False) \
        else "broken by the stepping order (values one step old)"
    for loop in checked.loops:
        warnings.append("algebraic loop through direct feedthrough: " + " -> ".join(_cycle(checked, loop))
                        + f"; it is {breaks}")
    return checked
