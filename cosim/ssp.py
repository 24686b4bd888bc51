"""Read an SSP 1.0 SystemStructureDescription (``.ssd``, or a zipped ``.ssp``).

What is read: the components (FMU ``source`` paths, relative to the .ssd's
folder, or to the root of a .ssp archive), their inline parameter bindings
(ssv:Real/Integer/Boolean/String), the connections by variable name, the
DefaultExperiment start/stop time, and this master's settings annotation
(``type="org.cosim.master"``, or the older ``org.legsea.cosim``: stepSize, algorithm,
order; else the step of
libcosim's ``com.opensimulationplatform`` FixedStepAlgorithm). The file is first
validated against the SSP 1.0 XML schema shipped with fmpy; every problem is
reported with its line.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import tempfile
import weakref
import zipfile
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Union

from .errors import ConfigError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
ANNOTATION_TYPE = "org.cosim.master"
# read as well: the name this annotation had when the master lived inside one project
LEGACY_ANNOTATION_TYPES = ("org.legsea.cosim",)
# libcosim's annotation for the master's base step (read when ours is absent)
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
Value = Union[float, int, bool, str]


@dataclass
class ComponentSpec:
    name: str
    source: str                       # absolute path of the FMU file
    parameters: Dict[str, Value] = field(default_factory=dict)
    line: Optional[int] = None


@dataclass
class ConnectionSpec:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    line: Optional[int] = None
    factor: float = 1.0          # ssd:LinearTransformation: end = factor * start + offset
    offset: float = 0.0

    def __str__(self) -> str:
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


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

    def component(self, name: str) -> ComponentSpec:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)


def _schema_problems(root, where: str) -> List[str]:
    from lxml import etree
    import fmpy.ssp.ssd as fssd
    xsd = os.path.join(os.path.dirname(fssd.__file__), "schema", "SystemStructureDescription.xsd")
    schema = etree.XMLSchema(file=xsd)
    if schema.validate(root):
        return []
    return [f"{where}:{e.line}: {e.message}" for e in schema.error_log]


def _value(elem, where: str, problems: List[str]) -> Optional[Value]:
    for tag, conv in (("Real", float), ("Integer", int), ("Boolean", None), ("String", str)):
        v = elem.find(f"ssv:{tag}", NS)
        if v is None:
            continue
        raw = v.get("value")
        try:
            if tag == "Boolean":
                if raw not in ("true", "false", "1", "0"):
                    raise ValueError
                return raw in ("true", "1")
            return conv(raw)
        except (TypeError, ValueError):
            problems.append(f"{where}:{v.sourceline}: parameter {elem.get('name')!r}: "
                            f"{raw!r} is not a valid {tag}")
            return None
    problems.append(f"{where}:{elem.sourceline}: parameter {elem.get('name')!r} has no value")
    return None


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


def load_system(path: str) -> SystemSpec:
    """Parse and schema-validate ``path`` (.ssd or .ssp); raise ConfigError listing every problem.

    A .ssp is unzipped into a temporary folder that lives as long as the returned spec
    (removed when it is garbage collected, at interpreter exit at the latest, and at once
    when loading fails)."""
    if str(path).lower().endswith(".fmu"):
        return system_from_fmu(path)
    made: List[str] = []
    try:
        return _load_system(path, made)
    except BaseException:
        for d in made:
            shutil.rmtree(d, ignore_errors=True)
        raise


def system_from_fmu(path: str) -> SystemSpec:
    """A bare FMU as a one-component system: the component is named after the file (its
    outputs are recorded as ``<stem>.<variable>``), nothing is connected (inputs keep their
    start values, with a warning each), and start, stop and step come from the FMU's
    DefaultExperiment; without a stepSize the step is (stop - start) / 500, FMPy's default."""
    if not os.path.isfile(path):
        raise ConfigError([f"FMU {path!r} does not exist"])
    from fmpy import read_model_description
    try:
        md = read_model_description(path)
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


def _load_system(path: str, made: List[str]) -> SystemSpec:
    from lxml import etree

    if not os.path.exists(path):
        raise ConfigError([f"system file {path!r} does not exist"])
    where = path
    if zipfile.is_zipfile(path):
        unzip = tempfile.mkdtemp(prefix="cosim_ssp_")
        made.append(unzip)
        try:
            with zipfile.ZipFile(path) as zf:
                bad = [n for n in zf.namelist() if n.startswith("/") or "\\" in n or ":" in n
                       or ".." in n.split("/")]
                if bad:
                    raise ConfigError([f"{path}: zip entries outside the archive's folder "
                                       f"({', '.join(bad[:3])}); refusing to extract it"])
                zf.extractall(unzip)
        except (zipfile.BadZipFile, OSError) as exc:
            shutil.rmtree(unzip, ignore_errors=True)
            raise ConfigError([f"{path}: cannot unzip: {exc}"]) from None
        except ConfigError:
            shutil.rmtree(unzip, ignore_errors=True)
            raise
        ssd_file = os.path.join(unzip, "SystemStructure.ssd")
        if not os.path.exists(ssd_file):
            shutil.rmtree(unzip, ignore_errors=True)
            raise ConfigError([f"{path}: the archive has no SystemStructure.ssd"])
        base = unzip
        where = f"{path}!SystemStructure.ssd"
    else:
        ssd_file = path
        base = os.path.dirname(os.path.abspath(path))
    try:
        tree = etree.parse(ssd_file)
    except etree.XMLSyntaxError as exc:
        raise ConfigError([f"{where}: not well-formed XML: {exc}"]) from None
    except OSError as exc:
        raise ConfigError([f"{where}: cannot be read: {exc}"]) from None
    root = tree.getroot()
    problems = _schema_problems(root, where)
    if problems:
        raise ConfigError(problems, "the system file does not follow the SSP 1.0 schema")

    system = root.find("ssd:System", NS)
    components: List[ComponentSpec] = []
    seen = set()
    for c in system.findall("ssd:Elements/ssd:Component", NS):
        name = c.get("name")
        if name in seen:
            problems.append(f"{where}:{c.sourceline}: component name {name!r} is used twice")
        seen.add(name)
        ctype = c.get("type", "application/x-fmu-sharedlibrary")
        if ctype != "application/x-fmu-sharedlibrary":
            problems.append(f"{where}:{c.sourceline}: component {name!r} has type {ctype!r}; "
                            "only FMUs (application/x-fmu-sharedlibrary) are supported")
        source = c.get("source")
        params: Dict[str, Value] = {}
        for b in c.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            if b.get("source") is not None:
                problems.append(f"{where}:{b.sourceline}: external parameter files (source=) "
                                "are not supported; bind the values inline")
            for p in b.findall("ssd:ParameterValues/ssv:ParameterSet/ssv:Parameters/ssv:Parameter", NS):
                v = _value(p, where, problems)
                if v is not None:
                    params[p.get("name")] = v
        components.append(ComponentSpec(name=name, source=os.path.normpath(os.path.join(base, source)),
                                        parameters=params, line=c.sourceline))
    if system.findall("ssd:Elements/ssd:System", NS):
        problems.append(f"{where}: nested systems are not supported")

    connections = []
    for e in system.findall("ssd:Connections/ssd:Connection", NS):
        con = ConnectionSpec(e.get("startElement"), e.get("startConnector"),
                             e.get("endElement"), e.get("endConnector"), e.sourceline)
        if con.start_element is None or con.end_element is None:
            problems.append(f"{where}:{con.line}: connections to the system's own connectors "
                            "are not supported (startElement and endElement are required)")
        lt = e.find("ssc:LinearTransformation", NS)
        if lt is not None:
            factor = _float_attr(lt, "factor", where, problems)
            offset = _float_attr(lt, "offset", where, problems)
            con.factor = 1.0 if factor is None else factor
            con.offset = 0.0 if offset is None else offset
        for other in ("ssc:BooleanMappingTransformation", "ssc:IntegerMappingTransformation",
                      "ssc:EnumerationMappingTransformation"):
            if e.find(other, NS) is not None:
                problems.append(f"{where}:{con.line}: {other.split(':')[1]} is not supported")
        connections.append(con)

    spec = SystemSpec(name=system.get("name") or root.get("name"), path=path,
                      components=components, connections=connections)
    if made:
        # the unzipped .ssp lives as long as the spec (and is removed at exit at the latest)
        weakref.finalize(spec, shutil.rmtree, base, True)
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
    return spec
