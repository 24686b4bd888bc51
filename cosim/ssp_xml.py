"""The SSP files as XML: namespaces and the type names of SSP, the schemas (SSP 1.0 as
shipped with fmpy, SSP 2.0 from pyssp-standard) and validation against them, what a file
holds that the reader does not use (its one "ignored: ..." line), number attributes, the
type classes of SSP and FMI type names (which value may set which variable), and the
loader (:class:`_Loader`): the state of one load (problems, warnings, the connections
collected while flattening) and the opening of SSD, SSV and SSM files, on disk or inside an
``.ssp`` archive (:mod:`cosim.ssp_files`), parsed without network or entity expansion.

What the elements mean is read in :mod:`cosim.ssp_parse`; docs/ssp.md has the choices."""
from __future__ import annotations

import math
import os
import tempfile
from collections import Counter
from typing import Dict, List, Optional, Tuple

from .errors import ConfigError
from . import ssp_files as files
from . import ssp_units as units
from .ssp_spec import ConnectorSignal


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


FMU_TYPE = "application/x-fmu-sharedlibrary"
SSP_TYPES = ("application/x-ssp-definition", "application/x-ssp-package")
CSV_TYPE = "text/csv"
IMPLEMENTATIONS = ("any", "CoSimulation", "ModelExchange", "ScheduledExecution")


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


_INT_TAGS = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
_REAL_TAGS = ("Real", "Float64", "Float32")


def _type_class(t: Optional[str]) -> Optional[str]:
    if t is None:
        return None
    if t in _REAL_TAGS:
        return "Real"
    if t in _INT_TAGS:
        return "Integer"
    return t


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
