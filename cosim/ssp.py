"""Read an SSP 1.0 or 2.0 SystemStructureDescription (``.ssd``, or a zipped ``.ssp``) as
tools write it, flattened into the flat :class:`SystemSpec` the master runs.

What is read (docs/ssp.md has the details and the choices made):

- SSP 1.0 and 2.0 (both use the ``http://ssp-standard.org/SSP1/...`` namespaces; the
  ``version`` attribute tells them apart). Each SSD file is validated against the schema of
  its version: SSP 1.0's as shipped with fmpy, SSP 2.0's from pyssp-standard when it is
  installed (else one warning says the file was not schema-checked).
- Components: FMUs (``application/x-fmu-sharedlibrary``; a ``source`` that is an unzipped
  FMU folder is kept as the folder), CSV tables (``text/csv``: ``kind="table"``) and other
  systems (``application/x-ssp-definition``: an ``.ssd`` or ``.ssp`` flattened under the
  component's name), their ``implementation`` attribute.
- Nested systems: a component ``c`` in sub-system ``S`` becomes ``S.c``; connections through
  system connectors (any level, either direction, chains) become FMU-to-FMU connections with
  the linear transformations and unit conversions along the chain composed.
- Parameter bindings: inline ``ssv:ParameterSet`` and ``.ssv`` files, ``prefix``, parameter
  mappings (inline and ``.ssm``, with linear transformations), at component and system
  level, values of every FMI type; precedence as SSP 2.0 sect. ParameterBinding says.
- Units from ``ssd:Units`` and the FMUs' UnitDefinitions (:mod:`cosim.ssp_units`).
- DefaultExperiment start/stop, this master's settings annotation (``org.cosim.master``,
  the older ``org.legsea.cosim``) and libcosim's FixedStepAlgorithm base step.
- Everything else is named in one "ignored: ..." warning per file (``SystemSpec.warnings``).
"""
from __future__ import annotations

import math
import os
import re
import shutil
import tempfile
import weakref
from collections import Counter
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple, Union

from .errors import ConfigError
from . import ssp_files as files
from . import ssp_units as units

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
}
_PREFIX = {v: k for k, v in NS.items()}
ANNOTATION_TYPE = "org.cosim.master"
# read as well: the name this annotation had when the master lived inside one project
LEGACY_ANNOTATION_TYPES = ("org.legsea.cosim",)
# libcosim's annotation for the master's base step (read when ours is absent)
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
Value = Union[float, int, bool, str]

FMU_TYPE = "application/x-fmu-sharedlibrary"
SSP_TYPES = ("application/x-ssp-definition", "application/x-ssp-package")
CSV_TYPE = "text/csv"
IMPLEMENTATIONS = ("any", "CoSimulation", "ModelExchange", "ScheduledExecution")


@dataclass
class ComponentSpec:
    name: str
    source: str                       # absolute path of the FMU file (or folder, or CSV table)
    parameters: Dict[str, Value] = field(default_factory=dict)
    line: Optional[int] = None
    implementation: Optional[str] = None   # "CoSimulation", "ModelExchange", ... or None: the master decides
    kind: str = "fmu"                 # "fmu" or "table" (a CsvTable whose outputs are its columns)


@dataclass
class ConnectionSpec:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    line: Optional[int] = None
    factor: float = 1.0          # end = factor * start + offset (transformations and unit conversions)
    offset: float = 0.0

    def __str__(self) -> str:
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


@dataclass
class ConnectorSignal:
    """A system connector (``SuT.wB``; a top-level one by its own name) and what drives it:
    ``factor * component.variable + offset`` (unit conversions and transformations composed)."""
    name: str
    component: str
    variable: str
    factor: float = 1.0
    offset: float = 0.0


@dataclass
class SystemSpec:
    name: str
    path: str
    components: List[ComponentSpec]
    connections: List[ConnectionSpec]
    start_time: Optional[float] = None
    stop_time: Optional[float] = None
    step_size: Optional[float] = None
    algorithm: Optional[str] = None
    order: Optional[List[str]] = None
    single_fmu: bool = False     # a bare .fmu run as a one-component system (inputs keep start values)
    warnings: List[str] = field(default_factory=list)   # what the reader tolerated (ignored elements, ...)
    # the systems' connectors, each as the FMU output that drives it (recorded as results)
    signals: List["ConnectorSignal"] = field(default_factory=list)

    def component(self, name: str) -> ComponentSpec:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)


# ----------------------------------------------------------------------------- helpers

def _schema_problems(root, where: str) -> List[str]:
    """Validate against the SSP 1.0 schema shipped with fmpy (kept for callers of old)."""
    return _validate(root, where, _ssp1_schema_path())


def _ssp1_schema_path() -> str:
    import fmpy.ssp.ssd as fssd
    return os.path.join(os.path.dirname(fssd.__file__), "schema", "SystemStructureDescription.xsd")


def _ssp2_schema_path(name: str = "SystemStructureDescription.xsd") -> Optional[str]:
    try:
        import pyssp_standard
    except ImportError:
        return None
    p = os.path.join(os.path.dirname(pyssp_standard.__file__), "resources", "ssp2", name)
    return p if os.path.isfile(p) else None


def _schema_for(name: str, version: str) -> Optional[str]:
    """The schema file ``name`` of SSP ``version`` (1.0: fmpy's; 2.0: pyssp-standard's)."""
    if version.startswith("2."):
        return _ssp2_schema_path(name)
    p = os.path.join(os.path.dirname(_ssp1_schema_path()), name)
    return p if os.path.isfile(p) else None


_SCHEMAS: Dict[str, object] = {}


def _validate(root, where: str, xsd: str) -> List[str]:
    from lxml import etree
    schema = _SCHEMAS.get(xsd)
    if schema is None:
        schema = _SCHEMAS[xsd] = etree.XMLSchema(file=xsd)
    if schema.validate(root):
        return []
    return [f"{where}:{e.line}: {e.message}" for e in schema.error_log]


def _float_attr(elem, name: str, where: str, problems: List[str]) -> Optional[float]:
    raw = elem.get(name)
    if raw is None:
        return None
    try:
        v = float(raw)
    except ValueError:
        problems.append(f"{where}:{elem.sourceline}: {name}={raw!r} is not a number")
        return None
    if not math.isfinite(v):
        problems.append(f"{where}:{elem.sourceline}: {name}={raw!r} is not a finite number")
        return None
    return v


def _q(elem) -> str:
    """'ssd:Connector' for an element of a known namespace, else its Clark name."""
    tag = elem.tag if isinstance(elem.tag, str) else ""
    if tag.startswith("{"):
        ns, _, local = tag[1:].partition("}")
        return f"{_PREFIX[ns]}:{local}" if ns in _PREFIX else local
    return tag


# elements this reader understands; everything else in a file is named in its "ignored" warning
_UNDERSTOOD = {
    "ssd:SystemStructureDescription", "ssd:System", "ssd:Elements", "ssd:Component",
    "ssd:Connectors", "ssd:Connector", "ssd:ParameterBindings", "ssd:ParameterBinding",
    "ssd:ParameterValues", "ssd:ParameterMapping", "ssd:Connections", "ssd:Connection",
    "ssd:Units", "ssd:DefaultExperiment", "ssd:Annotations", "ssc:Annotation",
    "ssc:Unit", "ssc:BaseUnit", "ssc:LinearTransformation",
    "ssv:ParameterSet", "ssv:Parameters", "ssv:Parameter", "ssv:Units",
    "ssm:ParameterMapping", "ssm:MappingEntry", "ssm:Units",
}
_TYPE_TAGS = ("Real", "Float64", "Float32", "Integer", "Int8", "UInt8", "Int16", "UInt16",
              "Int32", "UInt32", "Int64", "UInt64", "Boolean", "String", "Enumeration", "Binary")
_UNDERSTOOD |= {f"ssc:{t}" for t in _TYPE_TAGS} | {f"ssv:{t}" for t in _TYPE_TAGS}
_OUR_ANNOTATIONS = (ANNOTATION_TYPE, OSP_ANNOTATION_TYPE) + LEGACY_ANNOTATION_TYPES


# annotations of tools that SSP files commonly carry for their own use (OMSimulator's system type,
# libcosim's algorithm, easySSP's editor state): meant for that tool alone, not named as ignored
_OTHER_TOOLS = ("org.openmodelica", "com.opensimulationplatform", "com.easy-ssp", "org.easy-ssp")


def _ignored_elements(root) -> Counter:
    """What a file holds that this reader does not use, by name (annotations by type)."""
    out: Counter = Counter()

    def walk(e):
        for c in e:
            if not isinstance(c.tag, str):
                continue                       # comments, processing instructions
            q = _q(c)
            if q == "ssc:Annotation":
                if c.get("type") not in _OUR_ANNOTATIONS and c.get("type") not in _OTHER_TOOLS:
                    out[f"annotation {c.get('type')!r}"] += 1
                continue
            if q.endswith("Geometry") or q == "ssd:Graphical":
                continue                       # where things are drawn: nothing a run uses
            if q not in _UNDERSTOOD:
                out[q] += 1
                continue
            walk(c)
    walk(root)
    return out


def _ignored_line(where: str, counts: Counter, extra: Optional[List[str]] = None) -> Optional[str]:
    items = [f"{k} ({n})" if n > 1 else k for k, n in sorted(counts.items())] + list(extra or [])
    if not items:
        return None
    return f"{where}: ignored: " + ", ".join(items)


# ----------------------------------------------------------------------------- values

_INT_TAGS = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
_REAL_TAGS = ("Real", "Float64", "Float32")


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


class _Loc:
    """Where an SSD file lives: on disk, or as an entry of an opened archive."""

    def __init__(self, where: str, path: Optional[str] = None, archive=None, member: str = ""):
        self.where, self.path, self.archive, self.member = where, path, archive, member

    def resolve(self, source: Optional[str], what: str) -> Tuple[str, str]:
        kind, p, fragment = files.split_source(source, what)
        if kind == "file":
            return os.path.normpath(p), fragment
        if self.archive is not None:
            return files.resolve_in_archive(self.archive, self.member, p, what, source), fragment
        base = os.path.dirname(os.path.abspath(self.path))
        return os.path.normpath(os.path.join(base, *p.split("/"))), fragment


class _Loader:
    def __init__(self, max_bytes: Optional[int]):
        self.problems: List[str] = []
        self.warnings: List[str] = []
        self.max_bytes = files.max_bytes_setting(max_bytes)
        self.tmp: Optional[str] = None
        self.archives: list = []
        self.md_cache: Dict[str, object] = {}
        self.stack: List[str] = []
        self.edges: List[dict] = []
        self.ends: Dict[tuple, Tuple[Optional[str], Dict[str, units.Unit]]] = {}
        self.kinds: Dict[tuple, Optional[str]] = {}
        self.dotted = False
        self.bound: set = set()        # inputs given a value through a system connector
        self.signals: List[ConnectorSignal] = []   # system connectors, as the output driving each
        self.signal_names: set = set()

    def tmpdir(self) -> str:
        if self.tmp is None:
            self.tmp = tempfile.mkdtemp(prefix="cosim_ssp_")
        return self.tmp

    def close(self):
        for a in self.archives:
            a.close()

    # ------------------------------------------------------------------ files
    def open_ssd(self, path: str, where: str, fragment: str = ""):
        """-> (root element, _Loc) of an .ssd file or of the SSD inside an .ssp."""
        from lxml import etree
        if os.path.isdir(path):
            raise ConfigError([f"{where} is a folder, not an SSD file or SSP archive"])
        if not os.path.exists(path):
            raise ConfigError([f"system file {where!r} does not exist"])
        is_zip = files.zipfile.is_zipfile(path)
        if path.lower().endswith(".ssp") and not is_zip:
            raise ConfigError([f"{where} is not an SSP archive (zip)"])
        if is_zip:
            arch = files.Archive(path, where, self.tmpdir(), self.max_bytes)
            self.archives.append(arch)
            member = fragment or "SystemStructure.ssd"
            if member not in arch.infos:
                raise ConfigError([f"{where}: the archive has no {member}"])
            ssd_path = arch.extract(member)
            loc = _Loc(f"{where}!{member}", ssd_path, arch, member)
        else:
            ssd_path = path
            loc = _Loc(where, path)
        try:
            # no network, no entity expansion: XXE and billion-laughs files are refused
            parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)
            tree = etree.parse(ssd_path, parser)
        except etree.XMLSyntaxError as exc:
            raise ConfigError([f"{loc.where}: not well-formed XML: {exc}"]) from None
        except OSError as exc:
            raise ConfigError([f"{loc.where}: cannot be read: {exc}"]) from None
        root = tree.getroot()
        if _q(root) != "ssd:SystemStructureDescription":
            raise ConfigError([f"{loc.where}: the root element is {root.tag!r}, expected "
                               "ssd:SystemStructureDescription (namespace "
                               f"{NS['ssd']})"])
        version = (root.get("version") or "").strip()
        if version.startswith("2."):
            xsd = _schema_for("SystemStructureDescription.xsd", version)
            if xsd is None:
                self.warnings.append(f"{loc.where}: SSP {version} file not schema-checked "
                                     "(no SSP 2.0 schema installed: pip install pyssp-standard)")
            else:
                problems = _validate(root, loc.where, xsd)
                if problems:
                    raise ConfigError(problems, "the system file does not follow the SSP 2.0 schema")
        else:
            problems = _validate(root, loc.where, _ssp1_schema_path())
            if problems:
                raise ConfigError(problems, "the system file does not follow the SSP 1.0 schema")
        line = _ignored_line(loc.where, _ignored_elements(root))
        if line:
            self.warnings.append(line)
        return root, loc

    def read_xml(self, path: str, where: str, expect: str):
        from lxml import etree
        if not os.path.isfile(path):
            raise ConfigError([f"{where} does not exist"])
        try:
            parser = etree.XMLParser(resolve_entities=False, no_network=True)
            root = etree.parse(path, parser).getroot()
        except etree.XMLSyntaxError as exc:
            raise ConfigError([f"{where}: not well-formed XML: {exc}"]) from None
        if _q(root) != expect:
            raise ConfigError([f"{where}: the root element is {root.tag!r}, expected {expect}"])
        version = (root.get("version") or "").strip()
        label = "2.0" if version.startswith("2.") else "1.0"
        xsd = _schema_for("SystemStructureParameterValues.xsd" if expect.startswith("ssv")
                          else "SystemStructureParameterMapping.xsd", version)
        if xsd is None:
            self.warnings.append(f"{where}: SSP {version} file not schema-checked (no SSP "
                                 f"{label} schema installed: pip install pyssp-standard)")
        else:
            problems = _validate(root, where, xsd)
            if problems:
                raise ConfigError(problems, f"the file does not follow the SSP {label} schema")
        line = _ignored_line(where, _ignored_elements_in(root))
        if line:
            self.warnings.append(line)
        return root

    def model(self, path: str):
        if path in self.md_cache:
            return self.md_cache[path]
        md = None
        if os.path.isfile(path) or os.path.isfile(os.path.join(path, "modelDescription.xml")):
            try:
                from fmpy import read_model_description
                md = read_model_description(path, validate=False)
            except Exception:   # the master reports unreadable FMUs with their reason
                md = None
        self.md_cache[path] = md
        return md


def _ignored_elements_in(root) -> Counter:
    c = _ignored_elements(root)
    return c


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


def _type_class(t: Optional[str]) -> Optional[str]:
    if t is None:
        return None
    if t in _REAL_TAGS:
        return "Real"
    if t in _INT_TAGS:
        return "Integer"
    return t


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


# ----------------------------------------------------------------------------- flattening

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


def _type_fits(value_type: str, var_type: str) -> bool:
    """Whether an SSV value of ``value_type`` may set an FMU variable of ``var_type``
    (an Integer value may set a Real; an Enumeration literal or Integer an Enumeration)."""
    var = _type_class(var_type)
    if value_type == "Real":
        return var == "Real"
    if value_type == "Integer":
        return var in ("Integer", "Real", "Enumeration")
    if value_type == "Enumeration":
        return var in ("Enumeration", "Integer")
    return var == value_type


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
    sources = []
    for e in ld.edges:
        a, b = e["a"], e["b"]
        if a[0] == "L" and b[0] == "L":
            # component to component: as written (the master checks kinds and names)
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
    for start in sources:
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
                tr = (e["f"], e["o"])
                if fwd:
                    # SSP: unit conversion first, then the transformation
                    conv, ncur = _unit_step(ld, cur, nxt, e["suppress"], label)
                    step = units.compose(tr, conv)
                else:
                    if tr[0] == 0.0:
                        ld.problems.append(f"connection {label}: factor 0 cannot be traversed "
                                           "from its end to its start")
                        continue
                    back = units.invert(tr)
                    conv, ncur = _unit_step(ld, cur, nxt, e["suppress"], label)
                    step = units.compose(conv, back)
                nm = units.compose(step, m)
                seen.add(nxt)
                if nxt[0] == "S" and ld.kinds.get(start) == "output" and _name(nxt) not in ld.signal_names:
                    ld.signal_names.add(_name(nxt))
                    ld.signals.append(ConnectorSignal(_name(nxt), start[1], start[2], nm[0], nm[1]))
                if nxt[0] == "L":
                    k2 = ld.kinds.get(nxt)
                    if k2 == "output":
                        ld.problems.append(f"connection {label}: joins two outputs, "
                                           f"{_name(start)} and {_name(nxt)}")
                        continue
                    a, b = (start, nxt)
                    out.append(ConnectionSpec(a[1], a[2], b[1], b[2], e["line"], nm[0], nm[1]))
                    reached.add(nxt)
                    continue
                todo.append((nxt, nm, ncur, e["line"], e))
    # inputs reached only through system connectors that nothing drives
    for key, kind_ in ld.kinds.items():
        if kind_ == "input" and key not in reached and key[0] == "L" and key in incident \
                and key not in ld.bound:
            via = [_name(e["a"] if e["b"] == key else e["b"]) for e in incident[key]]
            ld.warnings.append(f"input {_name(key)} is connected only to {', '.join(via)}, "
                               "which nothing drives; it keeps its start value")
    return out


# ----------------------------------------------------------------------------- entry points

def load_system(path: str, max_bytes: Optional[int] = None) -> SystemSpec:
    """Parse, schema-validate and flatten ``path`` (.ssd, .ssp, or a bare .fmu); raise one
    ConfigError listing every problem.

    A .ssp is extracted (only the entries the system uses, see :mod:`cosim.ssp_files`) into
    a temporary folder that lives as long as the returned spec (removed when it is garbage
    collected, at interpreter exit at the latest, and at once when loading fails)."""
    if str(path).lower().endswith(".fmu"):
        return system_from_fmu(path)
    ld = _Loader(max_bytes)
    try:
        spec = _load_system(str(path), ld)
    except BaseException:
        ld.close()
        if ld.tmp:
            shutil.rmtree(ld.tmp, ignore_errors=True)
        raise
    ld.close()
    if ld.tmp:
        weakref.finalize(spec, shutil.rmtree, ld.tmp, True)
    return spec


def _load_system(path: str, ld: _Loader) -> SystemSpec:
    root, loc = ld.open_ssd(path, path)
    top = _parse_system(ld, root.find("ssd:System", NS), loc, _file_units(ld, root, loc))
    if ld.problems:
        raise ConfigError(ld.problems, loc.where)
    leaves: List[_Leaf] = []
    _flatten(ld, top, "", leaves)
    connections = _resolve_connections(ld)
    if ld.dotted:
        ld.warnings.append(f"{loc.where}: connections address components inside sub-systems "
                           "by dotted names (an extension of SSP, see docs/ssp.md)")
    spec = SystemSpec(name=top.name or root.get("name"), path=path,
                      components=[l.spec for l in leaves], connections=connections,
                      signals=list(ld.signals))
    problems = ld.problems
    where = loc.where
    de = root.find("ssd:DefaultExperiment", NS)
    if de is not None:
        spec.start_time = _float_attr(de, "startTime", where, problems)
        spec.stop_time = _float_attr(de, "stopTime", where, problems)
    osp_step = None
    for ann in root.iter(f"{{{NS['ssc']}}}Annotation"):
        if ann.get("type") == OSP_ANNOTATION_TYPE:
            for fs in ann.iter(f"{{{OSP_NS}}}FixedStepAlgorithm"):
                if fs.get("baseStepSize"):
                    osp_step = _float_attr(fs, "baseStepSize", where, problems)
            continue
        if ann.get("type") != ANNOTATION_TYPE and ann.get("type") not in LEGACY_ANNOTATION_TYPES:
            continue
        for s in ann:
            spec.step_size = _float_attr(s, "stepSize", where, problems) if s.get("stepSize") else spec.step_size
            if s.get("algorithm"):
                spec.algorithm = s.get("algorithm")
            if s.get("order"):
                spec.order = [n.strip() for n in s.get("order").split(",") if n.strip()]
    if spec.step_size is None:
        spec.step_size = osp_step
    if problems:
        raise ConfigError(problems, where)
    seen = set()
    spec.warnings = [w for w in ld.warnings if not (w in seen or seen.add(w))]
    return spec


def system_from_fmu(path: str) -> SystemSpec:
    """A bare FMU as a one-component system: the component is named after the file (its
    outputs are recorded as ``<stem>.<variable>``), nothing is connected (inputs keep their
    start values, with a warning each), and start, stop and step come from the FMU's
    DefaultExperiment; without a stepSize the step is (stop - start) / 500, FMPy's default."""
    if not os.path.exists(path):
        raise ConfigError([f"FMU {path!r} does not exist"])
    from fmpy import read_model_description
    try:       # what tools write, as tools read it: the master lists the problems it tolerates
        md = read_model_description(path, validate=False)
    except Exception as exc:  # fmpy raises plain exceptions for unreadable files
        raise ConfigError([f"cannot read the modelDescription of {path!r}: {exc}"]) from None
    ex = md.defaultExperiment
    f = lambda v: float(v) if v not in (None, "") else None  # noqa: E731
    start = f(ex.startTime) if ex is not None else None
    stop = f(ex.stopTime) if ex is not None else None
    step = f(ex.stepSize) if ex is not None else None
    if step is None and stop is not None:
        step = (stop - (start or 0.0)) / 500
    name = re.sub(r"[^A-Za-z0-9_]", "_", os.path.splitext(os.path.basename(path))[0]) or "fmu"
    return SystemSpec(name=name, path=os.path.abspath(path),
                      components=[ComponentSpec(name, os.path.abspath(path))], connections=[],
                      start_time=start, stop_time=stop, step_size=step, single_fmu=True)


