"""Reading an SSD into a tree of :class:`_Node` (one per system, FMU component or CSV
table), before any flattening: connectors (kind, type, unit), components (FMUs, CSV tables,
referenced systems read recursively, their ``implementation``), parameter bindings (inline
``ssv:ParameterSet`` and ``.ssv`` files, ``prefix``, inline and ``.ssm`` parameter mappings
with linear transformations) as :class:`_PV` values of every FMI type, connections (with
their LinearTransformation and suppressUnitConversion), the unit definitions of each file,
and the SSD connectors an FMU contradicts (one warning per component).

The files are opened and validated by :mod:`cosim.ssp_xml`; :mod:`cosim.ssp_flatten` turns
the tree into the flat :class:`cosim.ssp_spec.SystemSpec`."""
from __future__ import annotations

import math
import os
from collections import Counter
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

from .errors import ConfigError
from . import ssp_units as units
from .ssp_spec import Value
from .ssp_xml import (CSV_TYPE, FMU_TYPE, IMPLEMENTATIONS, NS, SSP_TYPES, _INT_TAGS, _REAL_TAGS, _TYPE_TAGS,
                      _float_attr, _Loader, _Loc, _q, _type_class)


@dataclass
class _PV:
    """One parameter value from a binding: the name as the binding's level sees it."""
    name: str
    value: Value
    type: str                     # Real, Integer, Boolean, String, Enumeration
    unit: Optional[str]
    units: Dict[str, units.Unit]  # the unit definitions of the file that holds it
    where: str
    strict: bool                  # inline: an unknown name is an error; from a file: ignored
    transform: Optional[Tuple[float, float]] = None


def _value(elem, where: str, problems: List[str]) -> Optional[Tuple[str, Value, Optional[str]]]:
    """(type, value, unit) of an ssv:Parameter; None (and a problem) if it has none."""
    for child in elem:
        if not isinstance(child.tag, str):
            continue
        q = _q(child)
        if not q.startswith("ssv:"):
            continue
        tag = q[4:]
        raw = child.get("value")
        try:
            if tag in _REAL_TAGS:
                v = float(raw)
                if not math.isfinite(v):
                    raise ValueError
                return "Real", v, child.get("unit")
            if tag in _INT_TAGS:
                return "Integer", int(raw), None
            if tag == "Boolean":
                if raw not in ("true", "false", "1", "0"):
                    raise ValueError
                return "Boolean", raw in ("true", "1"), None
            if tag == "String":
                if raw is None:
                    raise ValueError
                return "String", raw, None
            if tag == "Enumeration":
                if raw is None:
                    raise ValueError
                return "Enumeration", raw, None
            if tag == "Binary":
                return None   # reported by the caller as ignored
        except (TypeError, ValueError):
            problems.append(f"{where}:{child.sourceline}: parameter {elem.get('name')!r}: "
                            f"{raw!r} is not a valid {tag}")
            return None
    problems.append(f"{where}:{elem.sourceline}: parameter {elem.get('name')!r} has no value")
    return None


# ----------------------------------------------------------------------------- the tree

@dataclass
class _Conn:
    kind: Optional[str]
    type: Optional[str]
    unit: Optional[str]


@dataclass
class _Node:
    name: str
    where: str
    line: Optional[int]
    kind: str                              # "system", "fmu" or "table"
    units: Dict[str, units.Unit]           # unit definitions of the SSD file that declares it
    connectors: Dict[str, _Conn] = field(default_factory=dict)
    bindings: List[_PV] = field(default_factory=list)
    elements: List["_Node"] = field(default_factory=list)
    connections: List[dict] = field(default_factory=list)
    source: Optional[str] = None
    implementation: Optional[str] = None
    md: object = None
    vars: Optional[Dict[str, object]] = None
    table_names: Optional[List[str]] = None

    def child(self, name: str) -> Optional["_Node"]:
        for e in self.elements:
            if e.name == name:
                return e
        return None


# ----------------------------------------------------------------------------- parsing

def _connectors(elem, where: str) -> Dict[str, _Conn]:
    out: Dict[str, _Conn] = {}
    for c in elem.findall("ssd:Connectors/ssd:Connector", NS):
        typ = unit = None
        for t in c:
            q = _q(t)
            if q.startswith("ssc:") and q[4:] in _TYPE_TAGS:
                typ, unit = q[4:], t.get("unit")
        out[c.get("name")] = _Conn(c.get("kind"), typ, unit)
    return out


def _parse_parameter_set(ld: _Loader, pset, where: str, strict: bool, prefix: str,
                         mapping: Optional[dict]) -> List[_PV]:
    try:
        pu = units.units_from_xml(pset.find("ssv:Units", NS), NS)
    except ValueError as exc:
        ld.problems.append(f"{where}: bad unit definition: {exc}")
        pu = {}
    out: List[_PV] = []
    binary = 0
    for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
        if p.find("ssv:Binary", NS) is not None:
            binary += 1
            continue
        tv = _value(p, where, ld.problems)
        if tv is None:
            continue
        typ, v, unit = tv
        name = prefix + (p.get("name") or "")
        targets = mapping.get(name) if mapping else None
        if targets is None:
            out.append(_PV(name, v, typ, unit, pu, where, strict))
        else:
            for target, tr in targets:
                out.append(_PV(target, v, typ, unit, pu, where, strict, tr))
    if binary:
        ld.warnings.append(f"{where}: ignored: {binary} Binary parameter value(s) (not supported)")
    return out


def _parse_mapping(ld: _Loader, pm, where: str) -> dict:
    """ssm:ParameterMapping -> {source name: [(target, (factor, offset) or None)]}."""
    out: Dict[str, list] = {}
    empty = 0
    other = Counter()
    for e in pm.findall("ssm:MappingEntry", NS):
        src, tgt = e.get("source"), e.get("target")
        if not src:
            empty += 1
            continue
        if not tgt:
            ld.problems.append(f"{where}:{e.sourceline}: mapping entry {src!r} has no target")
            continue
        tr = None
        lt = e.find("ssc:LinearTransformation", NS)
        if lt is not None:
            f = _float_attr(lt, "factor", where, ld.problems)
            o = _float_attr(lt, "offset", where, ld.problems)
            tr = (1.0 if f is None else f, 0.0 if o is None else o)
        for t in e:
            q = _q(t)
            if q.startswith("ssc:") and q.endswith("MappingTransformation"):
                other[q] += 1
        out.setdefault(src, []).append((tgt, tr))
    extra = []
    if empty:
        extra.append(f"{empty} mapping entries with an empty source (they map nothing)")
    if other:
        extra.append(", ".join(f"{k} ({n})" for k, n in other.items()) + " (not supported; "
                     "those entries map the name only)")
    if extra:
        ld.warnings.append(f"{where}: ignored: " + "; ".join(extra))
    return out


def _parse_bindings(ld: _Loader, elem, loc: _Loc, owner: str) -> List[_PV]:
    out: List[_PV] = []
    for b in elem.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        btype = b.get("type", "application/x-ssp-parameter-set")
        if btype != "application/x-ssp-parameter-set":
            ld.warnings.append(f"{loc.where}:{b.sourceline}: ignored: a parameter binding of "
                               f"{owner} of type {btype!r} (only SSV parameter sets are read)")
            continue
        prefix = b.get("prefix") or ""
        mapping = None
        pm = b.find("ssd:ParameterMapping", NS)
        if pm is not None:
            if pm.get("source"):
                path, _ = loc.resolve(pm.get("source"), f"parameter mapping of {owner}")
                mwhere = f"{loc.where} -> {pm.get('source')}"
                mroot = ld.read_xml(path, mwhere, "ssm:ParameterMapping")
                mapping = _parse_mapping(ld, mroot, mwhere)
            else:
                inline = pm.find("ssm:ParameterMapping", NS)
                if inline is not None:
                    mapping = _parse_mapping(ld, inline, loc.where)
        if b.get("source"):
            path, _ = loc.resolve(b.get("source"), f"parameter binding of {owner}")
            vwhere = f"{loc.where} -> {b.get('source')}"
            pset = ld.read_xml(path, vwhere, "ssv:ParameterSet")
            out += _parse_parameter_set(ld, pset, vwhere, False, prefix, mapping)
        else:
            pset = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if pset is not None:
                out += _parse_parameter_set(ld, pset, loc.where, True, prefix, mapping)
    return out


def _connections(ld: _Loader, system, where: str) -> List[dict]:
    out = []
    for e in system.findall("ssd:Connections/ssd:Connection", NS):
        d = dict(a_el=e.get("startElement") or None, a_c=e.get("startConnector"),
                 b_el=e.get("endElement") or None, b_c=e.get("endConnector"), line=e.sourceline,
                 where=where, f=1.0, o=0.0,
                 suppress=(e.get("suppressUnitConversion") or "false").strip() in ("true", "1"))
        lt = e.find("ssc:LinearTransformation", NS)
        if lt is not None:
            f = _float_attr(lt, "factor", where, ld.problems)
            o = _float_attr(lt, "offset", where, ld.problems)
            d["f"] = 1.0 if f is None else f
            d["o"] = 0.0 if o is None else o
        for other in ("ssc:BooleanMappingTransformation", "ssc:IntegerMappingTransformation",
                      "ssc:EnumerationMappingTransformation"):
            if e.find(other, NS) is not None:
                ld.problems.append(f"{where}:{e.sourceline}: {other.split(':')[1]} is not "
                                   "supported (only LinearTransformation)")
        out.append(d)
    return out


def _parse_system(ld: _Loader, system, loc: _Loc, file_units) -> _Node:
    node = _Node(system.get("name"), loc.where, system.sourceline, "system", file_units,
                 connectors=_connectors(system, loc.where))
    node.bindings = _parse_bindings(ld, system, loc, f"system {node.name!r}")
    seen = set()
    for el in system.findall("ssd:Elements/*", NS):
        q = _q(el)
        if q == "ssd:System":
            child = _parse_system(ld, el, loc, file_units)
        elif q == "ssd:Component":
            child = _parse_component(ld, el, loc, file_units)
        else:
            continue   # ssd:SignalDictionaryReference etc.: named in the file's "ignored" line
        if child is None:
            continue
        if child.name in seen:
            what = "component" if q == "ssd:Component" else "element"
            ld.problems.append(f"{loc.where}:{el.sourceline}: {what} name {child.name!r} is used "
                               f"twice in system {node.name!r}")
        seen.add(child.name)
        node.elements.append(child)
    node.connections = _connections(ld, system, loc.where)
    return node


def _parse_component(ld: _Loader, c, loc: _Loc, file_units) -> Optional[_Node]:
    name = c.get("name")
    what = f"{loc.where}:{c.sourceline}: component {name!r}"
    source = c.get("source")
    ctype = c.get("type")
    try:
        path, fragment = loc.resolve(source, what)
    except ConfigError as exc:
        ld.problems.extend(exc.problems)
        return None
    low = (source or "").lower().split("#")[0]
    if ctype is None:
        ctype = (CSV_TYPE if low.endswith(".csv") else
                 SSP_TYPES[0] if low.endswith((".ssd", ".ssp")) else FMU_TYPE)
    impl = c.get("implementation")
    if impl is not None and impl not in IMPLEMENTATIONS:
        ld.problems.append(f"{what}: implementation={impl!r}, expected one of "
                           f"{', '.join(IMPLEMENTATIONS)}")
    impl = None if impl in (None, "any") else impl
    bindings = _parse_bindings(ld, c, loc, f"component {name!r}")
    connectors = _connectors(c, loc.where)
    if ctype in SSP_TYPES:
        key = os.path.abspath(path) + "#" + fragment
        if key in ld.stack:
            ld.problems.append(f"{what}: {source!r} includes itself (through "
                               f"{' -> '.join(ld.stack)})")
            return None
        ld.stack.append(key)
        try:
            root, sub = ld.open_ssd(path, f"{loc.where} -> {source}", fragment)
            node = _parse_system(ld, root.find("ssd:System", NS), sub, _file_units(ld, root, sub))
        except ConfigError as exc:
            ld.problems.extend(exc.problems)
            return None
        finally:
            ld.stack.pop()
        node.name = name
        node.line = c.sourceline
        # SSP 2.0: bindings of a referencing component act as if they were the last bindings
        # of the referenced top-level system (so they take priority over its own)
        node.bindings += bindings
        for k, v in connectors.items():
            node.connectors.setdefault(k, v)
        return node
    if ctype == CSV_TYPE:
        node = _Node(name, loc.where, c.sourceline, "table", file_units, connectors=connectors,
                     source=path, implementation=impl)
        from .table import CsvTable
        try:
            node.table_names = CsvTable(path).names
        except ConfigError as exc:
            ld.problems.extend(f"{what}: {p}" for p in exc.problems)
            return None
        if bindings:
            ld.warnings.append(f"{what}: ignored: {len(bindings)} parameter value(s) bound to a "
                               "CSV table")
        return node
    if ctype != FMU_TYPE:
        ld.problems.append(f"{what} has type {ctype!r}; supported: {FMU_TYPE}, {CSV_TYPE}, "
                           f"{SSP_TYPES[0]}")
        return None
    node = _Node(name, loc.where, c.sourceline, "fmu", file_units, connectors=connectors,
                 source=path, implementation=impl, bindings=bindings)
    node.md = ld.model(path)
    if node.md is not None:
        node.vars = {v.name: v for v in node.md.modelVariables}
        _check_connectors(ld, node, what)
        try:
            node.units = {**units.units_from_model_description(node.md), **file_units}
        except (TypeError, ValueError):
            pass
    return node


def _check_connectors(ld: _Loader, node: _Node, what: str):
    """SSD connectors that the FMU contradicts: one warning line per component (the FMU's
    modelDescription is what the master uses)."""
    missing, kinds, types = [], [], []
    for name, c in node.connectors.items():
        v = node.vars.get(name)
        if v is None:
            missing.append(name)
            continue
        if c.kind and c.kind != v.causality:
            kinds.append(f"{name} ({c.kind} in the SSD, {v.causality} in the FMU)")
        if c.type and _type_class(c.type) != _type_class(v.type):
            types.append(f"{name} ({c.type} in the SSD, {v.type} in the FMU)")
    parts = []
    for label, items in (("not in the FMU", missing), ("of another kind", kinds),
                         ("of another type", types)):
        if items:
            parts.append(f"{len(items)} connector(s) {label}: " + ", ".join(items[:3])
                         + (", ..." if len(items) > 3 else ""))
    if parts:
        ld.warnings.append(f"{what}: the SSD's connectors contradict the FMU (the FMU's "
                           "modelDescription is used): " + "; ".join(parts))


def _file_units(ld: _Loader, root, loc: _Loc) -> Dict[str, units.Unit]:
    try:
        return units.units_from_xml(root.find("ssd:Units", NS), NS)
    except ValueError as exc:
        ld.problems.append(f"{loc.where}: bad unit definition: {exc}")
        return {}
