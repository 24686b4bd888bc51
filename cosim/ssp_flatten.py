"""Flattening the tree of :mod:`cosim.ssp_parse` into components and FMU-to-FMU connections:
a component ``c`` of sub-system ``S`` becomes ``S.c``; parameter bindings apply bottom-up so
that higher levels take precedence (SSP 2.0 sect. ParameterBinding), with unit conversion,
then the mapping's linear transformation, and Enumeration literals to integers; a binding
to a system connector sets what lies behind it; connections through system connectors (any
level, either direction, chains) become FMU-to-FMU connections with the unit conversions and
linear transformations along the chain composed (SSP: conversion first, then the
transformation; :mod:`cosim.ssp_units`), and every system connector driven by an output is
kept as a recorded signal (:class:`cosim.ssp_spec.ConnectorSignal`)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

from . import ssp_units as units
from .ssp_spec import ComponentSpec, ConnectionSpec, ConnectorSignal, Value
from .ssp_parse import _Node, _PV
from .ssp_xml import _Loader, _type_class, _type_fits


@dataclass
class _Leaf:
    spec: ComponentSpec
    node: _Node


def _settable(var) -> bool:
    return var.causality in ("parameter", "input") and var.variability != "constant"


def _typed(ld: _Loader, pv: _PV, leaf: _Leaf, var_name: str) -> Optional[Value]:
    """The value of ``pv`` for variable ``var_name`` of ``leaf``: unit conversion, then the
    mapping's linear transformation (SSP: "the value of source is already converted to the
    target unit"), Enumeration literals to their integer."""
    v = pv.value
    var = (leaf.node.vars or {}).get(var_name)
    if var is not None and pv.type == "Real" and _type_class(var.type) == "Integer" and pv.transform is None:
        if isinstance(v, float) and v.is_integer():    # a file written when it was Real (a port)
            return int(v)
        ld.problems.append(f"{pv.where}: parameter {pv.name!r} = {v!r} is a Real value but {leaf.spec.name}."
                           f"{var_name} is {var.type}: give a whole number (<ssv:Integer value=\"...\"/>)")
        return None
    if var is not None and not _type_fits(pv.type, var.type):
        ld.problems.append(f"{pv.where}: parameter {pv.name!r} is a {pv.type} value but "
                           f"{leaf.spec.name}.{var_name} is {var.type}")
        return None
    if pv.type == "Enumeration" and isinstance(v, str):
        items = getattr(getattr(var, "declaredType", None), "items", None) or []
        for it in items:
            if it.name == v:
                return int(it.value)
        try:
            return int(v)
        except ValueError:
            if var is not None:
                ld.problems.append(f"{pv.where}: parameter {pv.name!r}: {v!r} is not an item of "
                                   f"the enumeration of {leaf.spec.name}.{var_name}")
                return None
            return v
    if pv.type == "Real":
        vu = units.variable_unit(var)
        if pv.unit and vu and pv.unit != vu:
            a = pv.units.get(pv.unit) or leaf.node.units.get(pv.unit)
            b = leaf.node.units.get(vu)
            if a is not None and b is not None:
                try:
                    f, o = units.conversion(a, b)
                    v = f * v + o
                except units.UnitMismatch as exc:
                    ld.problems.append(f"{pv.where}: parameter {pv.name!r} for "
                                       f"{leaf.spec.name}.{var_name}: units {exc}")
                    return None
        if pv.transform is not None:
            v = pv.transform[0] * v + pv.transform[1]
    elif pv.transform is not None and pv.transform != (1.0, 0.0):
        ld.problems.append(f"{pv.where}: parameter {pv.name!r}: a linear transformation applies "
                           f"to Real values only, not to {pv.type}")
        return None
    return v


def _behind_connector(ld: _Loader, start: tuple) -> List[Tuple[tuple, Tuple[float, float]]]:
    """The component inputs/parameters a system connector reaches through the connections
    collected so far (its own system and below), with the transformation along the way."""
    out = []
    seen = {start}
    todo = [(start, (1.0, 0.0))]
    while todo:
        key, m = todo.pop(0)
        for e in ld.edges:
            if key not in (e["a"], e["b"]):
                continue
            fwd = e["a"] == key
            nxt = e["b"] if fwd else e["a"]
            if nxt in seen:
                continue
            tr = (e["f"], e["o"])
            if not fwd:
                if tr[0] == 0.0:
                    continue
                tr = units.invert(tr)
            nm = units.compose(tr, m)
            seen.add(nxt)
            if nxt[0] == "L":
                if ld.kinds.get(nxt) in ("input", "parameter"):
                    out.append((nxt, nm))
                continue
            todo.append((nxt, nm))
    return out


def _system_connector(node: _Node, prefix: str, name: str) -> Optional[tuple]:
    """('S', system path, connector) if ``name`` is a connector of ``node`` or, dotted, of
    one of its sub-systems (SSP hierarchical names: 'B.SP1')."""
    if name in node.connectors:
        return ("S", prefix[:-1], name)
    for el in sorted((e for e in node.elements if e.kind == "system"),
                     key=lambda e: len(e.name), reverse=True):
        if name.startswith(el.name + "."):
            return _system_connector(el, prefix + el.name + ".", name[len(el.name) + 1:])
    return None


def _apply(ld: _Loader, bindings: List[_PV], leaves: Dict[str, _Leaf], level: str,
           node: Optional[_Node] = None, prefix: str = ""):
    """Apply one level's bindings (in order: later ones win) to the leaves below it, keyed
    by their names relative to that level. A name that is one of the system's connectors
    sets the inputs/parameters behind that connector."""
    unmatched: Dict[str, List[str]] = {}
    names = sorted(leaves, key=len, reverse=True)
    by_full = {l.spec.name: l for l in leaves.values()}
    for pv in bindings:
        target = var = None
        if len(leaves) == 1 and level == "component":
            target, var = next(iter(leaves)), pv.name
        else:
            for rel in names:
                if pv.name.startswith(rel + "."):
                    target, var = rel, pv.name[len(rel) + 1:]
                    break
        conn = _system_connector(node, prefix, pv.name) if target is None and node else None
        if conn is not None:
            behind = _behind_connector(ld, conn)
            for key, m in behind:
                leaf = by_full.get(key[1])
                if leaf is None or leaf.spec.kind != "fmu":
                    continue
                tr = units.compose(m, pv.transform or (1.0, 0.0))
                sub = _PV(pv.name, pv.value, pv.type, pv.unit, pv.units, pv.where, pv.strict,
                          None if tr == (1.0, 0.0) else tr)
                value = _typed(ld, sub, leaf, key[2])
                if value is not None:
                    leaf.spec.parameters[key[2]] = value
                    ld.bound.add(key)
            if behind:
                continue
        if target is None:
            unmatched.setdefault(pv.where, []).append(pv.name)
            continue
        leaf = leaves[target]
        if leaf.spec.kind != "fmu":
            unmatched.setdefault(pv.where, []).append(pv.name)
            continue
        if not pv.strict and leaf.node.vars is not None:
            v = leaf.node.vars.get(var)
            if v is None or not _settable(v):
                unmatched.setdefault(pv.where, []).append(pv.name)
                continue
        value = _typed(ld, pv, leaf, var)
        if value is not None:
            leaf.spec.parameters[var] = value
    for where, ns in unmatched.items():
        eg = ", ".join(ns[:3]) + (", ..." if len(ns) > 3 else "")
        ld.warnings.append(f"{where}: {len(ns)} parameter value(s) match no settable variable "
                           f"and are ignored (as SSP says): {eg}")


def _flatten(ld: _Loader, node: _Node, prefix: str, out: List[_Leaf]) -> Dict[str, _Leaf]:
    """Leaves under ``node`` keyed by their names relative to it; appends them to ``out`` in
    order; applies bindings bottom-up so that higher levels take precedence."""
    here: Dict[str, _Leaf] = {}
    for el in node.elements:
        full = prefix + el.name
        if el.kind == "system":
            for rel, leaf in _flatten(ld, el, full + ".", out).items():
                here[f"{el.name}.{rel}"] = leaf
            continue
        spec = ComponentSpec(full, el.source, {}, el.line, el.implementation,
                             "table" if el.kind == "table" else "fmu")
        leaf = _Leaf(spec, el)
        out.append(leaf)
        here[el.name] = leaf
        _apply(ld, el.bindings, {el.name: leaf}, "component")
    _collect_edges(ld, node, prefix)
    _apply(ld, node.bindings, here, "system", node, prefix)
    return here


def _endpoint(ld: _Loader, node: _Node, prefix: str, elem: Optional[str], conn: str, where: str,
              line) -> Optional[tuple]:
    syspath = prefix[:-1]
    if elem is None:
        c = node.connectors.get(conn)
        key = ("S", syspath, conn)
        ld.ends.setdefault(key, (c.unit if c else None, node.units))
        return key
    target = node.child(elem)
    path_prefix = prefix
    if target is None and "." in elem:
        # an extension: 'Sub.comp' addresses a component inside a sub-system directly
        # (what OMSimulator's API does with CRef('root', 'Sub', 'comp'))
        parts = elem.split(".")
        cur, pp = node, prefix
        for i, part in enumerate(parts):
            nxt = cur.child(part)
            if nxt is None:
                cur = None
                break
            if i < len(parts) - 1:
                if nxt.kind != "system":
                    cur = None
                    break
                pp = pp + part + "."
            cur = nxt
        if cur is not None:
            target, path_prefix = cur, pp
            ld.dotted = True
    if target is None:
        # passed on as a component of that name: the master reports it with the others
        key = ("L", prefix + elem, conn)
        ld.ends.setdefault(key, (None, {}))
        ld.kinds.setdefault(key, None)
        return key
    full = path_prefix + target.name
    c = target.connectors.get(conn)
    if target.kind == "system":
        key = ("S", full, conn)
        ld.ends.setdefault(key, (c.unit if c else None, target.units))
        return key
    key = ("L", full, conn)
    unit = c.unit if c and c.unit else None
    kind_ = c.kind if c else None
    if target.kind == "table":
        if target.table_names is not None and conn not in target.table_names:
            ld.problems.append(f"{where}:{line}: CSV table {full!r} has no column {conn!r} "
                               f"(it has {', '.join(target.table_names)})")
            return None
        kind_ = "output"
    elif target.vars is not None:
        v = target.vars.get(conn)
        if v is not None:
            kind_ = v.causality
            unit = unit or units.variable_unit(v)
    ld.ends.setdefault(key, (unit, target.units))
    ld.kinds[key] = kind_
    return key


def _collect_edges(ld: _Loader, node: _Node, prefix: str):
    for d in node.connections:
        a = _endpoint(ld, node, prefix, d["a_el"], d["a_c"], d["where"], d["line"])
        b = _endpoint(ld, node, prefix, d["b_el"], d["b_c"], d["where"], d["line"])
        if a is None or b is None:
            continue
        ld.edges.append({**d, "a": a, "b": b})


def _name(key) -> str:
    return f"{key[1]}.{key[2]}" if key[1] else key[2]


def _unit_step(ld: _Loader, cur: Optional[Tuple[str, dict]], key, suppress: bool, label: str):
    """Conversion from the unit the value is in (``cur``) to the unit of ``key``:
    -> ((factor, offset), new current unit)."""
    unit, defs = ld.ends.get(key, (None, {}))
    if unit is None:
        return (1.0, 0.0), cur                 # a connector without a unit passes the value on
    if suppress or cur is None or cur[0] == unit:
        return (1.0, 0.0), (unit, defs)
    a = cur[1].get(cur[0])
    b = defs.get(unit)
    if a is None or b is None:
        missing = cur[0] if a is None else unit
        ld.warnings.append(f"connection {label}: unit {missing!r} is not defined (in the SSD's "
                           "or the FMU's unit definitions); no unit conversion")
        return (1.0, 0.0), (unit, defs)
    try:
        return units.conversion(a, b), (unit, defs)
    except units.UnitMismatch as exc:
        ld.problems.append(f"connection {label}: units {exc}, and the connection has no "
                           "transformation that says how to convert")
        return (1.0, 0.0), (unit, defs)


def _resolve_connections(ld: _Loader) -> List[ConnectionSpec]:
    """FMU-to-FMU connections: from every leaf output, walk the connections through system
    connectors (in either direction), composing unit conversions and transformations."""
    incident: Dict[tuple, List[dict]] = {}
    for e in ld.edges:
        incident.setdefault(e["a"], []).append(e)
        incident.setdefault(e["b"], []).append(e)
    out: List[ConnectionSpec] = []
    reached = set()
    sources = _direct_connections(ld, out, reached)
    for start in sources:
        _walk_from(ld, start, incident, out, reached)
    _warn_undriven(ld, incident, reached)
    return out


def _direct_connections(ld: _Loader, out: List[ConnectionSpec], reached: set) -> List[tuple]:
    """Component-to-component connections as written (the master checks kinds and names),
    appended to ``out``; returns the leaf ends that drive a system connector (the sources of
    :func:`_walk_from`), in the order of the connections."""
    sources = []
    for e in ld.edges:
        a, b = e["a"], e["b"]
        if a[0] == "L" and b[0] == "L":
            label = f"{_name(a)} -> {_name(b)} ({e['where']}:{e['line']})"
            cur = ld.ends.get(a, (None, {}))
            conv, _ = _unit_step(ld, cur if cur[0] else None, b, e["suppress"], label)
            m = units.compose((e["f"], e["o"]), conv)
            out.append(ConnectionSpec(a[1], a[2], b[1], b[2], e["line"], m[0], m[1]))
            reached.add(b)
            continue
        for key, other, first in ((a, b, True), (b, a, False)):
            if key[0] != "L" or other[0] != "S":
                continue
            k = ld.kinds.get(key)
            if (k == "output" or (k is None and first)) and key not in sources:
                sources.append(key)
    return sources


def _edge_step(ld: _Loader, e: dict, fwd: bool, cur, nxt: tuple, label: str):
    """One connection walked from ``cur`` (the unit the value is in) to ``nxt``:
    -> ((factor, offset), new current unit), or None when it cannot be walked (a problem).
    Forward, SSP's order: unit conversion first, then the transformation; backward, the
    transformation inverted, then the conversion."""
    tr = (e["f"], e["o"])
    if fwd:
        conv, ncur = _unit_step(ld, cur, nxt, e["suppress"], label)
        return units.compose(tr, conv), ncur
    if tr[0] == 0.0:
        ld.problems.append(f"connection {label}: factor 0 cannot be traversed "
                           "from its end to its start")
        return None
    back = units.invert(tr)
    conv, ncur = _unit_step(ld, cur, nxt, e["suppress"], label)
    return units.compose(conv, back), ncur


def _walk_from(ld: _Loader, start: tuple, incident: Dict[tuple, List[dict]], out: List[ConnectionSpec],
               reached: set) -> None:
    """Breadth-first from the leaf end ``start`` through system connectors: each leaf reached
    becomes a connection from ``start`` (appended to ``out``), each system connector reached
    from an output a recorded signal (``ld.signals``); two outputs joined are a problem."""
    unit0 = ld.ends.get(start, (None, {}))
    cur0 = (unit0[0], unit0[1]) if unit0[0] else None
    todo = [(start, (1.0, 0.0), cur0, None, None)]
    seen = {start}
    while todo:
        key, m, cur, line, came = todo.pop(0)
        for e in incident.get(key, []):
            if e is came:
                continue
            fwd = e["a"] == key
            nxt = e["b"] if fwd else e["a"]
            if nxt in seen or (key[0] == "L" and nxt[0] == "L"):
                continue
            label = f"{_name(e['a'])} -> {_name(e['b'])} ({e['where']}:{e['line']})"
            stepped = _edge_step(ld, e, fwd, cur, nxt, label)
            if stepped is None:
                continue
            step, ncur = stepped
            nm = units.compose(step, m)
            seen.add(nxt)
            if nxt[0] == "S" and ld.kinds.get(start) == "output" and _name(nxt) not in ld.signal_names:
                ld.signal_names.add(_name(nxt))
                ld.signals.append(ConnectorSignal(_name(nxt), start[1], start[2], nm[0], nm[1]))
            if nxt[0] == "L":
                if ld.kinds.get(nxt) == "output":
                    ld.problems.append(f"connection {label}: joins two outputs, "
                                       f"{_name(start)} and {_name(nxt)}")
                    continue
                out.append(ConnectionSpec(start[1], start[2], nxt[1], nxt[2], e["line"], nm[0], nm[1]))
                reached.add(nxt)
                continue
            todo.append((nxt, nm, ncur, e["line"], e))


def _warn_undriven(ld: _Loader, incident: Dict[tuple, List[dict]], reached: set) -> None:
    """Inputs reached only through system connectors that nothing drives: a warning each."""
    for key, kind_ in ld.kinds.items():
        if kind_ == "input" and key not in reached and key[0] == "L" and key in incident \
                and key not in ld.bound:
            via = [_name(e["a"] if e["b"] == key else e["b"]) for e in incident[key]]
            ld.warnings.append(f"input {_name(key)} is connected only to {', '.join(via)}, "
                               "which nothing drives; it keeps its start value")
