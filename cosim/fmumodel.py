"""An FMU as the master knows it: its modelDescription read as tools write it (problems real
tools tolerate become one warning per FMU), its capabilities, its feedthrough, whether its
archive is usable; and the virtual components (CSV tables) read the same way."""
from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass, field
from typing import Dict, List, Mapping, Optional

from .errors import ConfigError
from .fmitypes import is_fmi3
from .ssp import ComponentSpec


@dataclass(frozen=True)
class Capabilities:
    """What an FMU's co-simulation interface declares it can do (modelDescription
    ``<CoSimulation>`` attributes, FMI 2 and FMI 3 names mapped onto one set)."""
    can_get_and_set_state: bool = False            # canGetAndSetFMUstate
    can_serialize_state: bool = False              # canSerializeFMUstate
    can_interpolate_inputs: bool = False           # canInterpolateInputs
    max_output_derivative_order: int = 0           # maxOutputDerivativeOrder
    can_handle_variable_step: bool = False         # canHandleVariableCommunicationStepSize
    provides_directional_derivatives: bool = False  # providesDirectionalDerivative(s)
    has_event_mode: bool = False                   # FMI 3 hasEventMode

    # the modelDescription attribute behind each field, for messages
    ATTRIBUTES = {"can_get_and_set_state": "canGetAndSetFMUstate",
                  "can_serialize_state": "canSerializeFMUstate",
                  "can_interpolate_inputs": "canInterpolateInputs",
                  "max_output_derivative_order": "maxOutputDerivativeOrder",
                  "can_handle_variable_step": "canHandleVariableCommunicationStepSize",
                  "provides_directional_derivatives": "providesDirectionalDerivative",
                  "has_event_mode": "hasEventMode"}

    @classmethod
    def of(cls, md, raw_attributes: Optional[Mapping[str, str]] = None) -> "Capabilities":
        cs = md.coSimulation
        if cs is None:
            return cls()
        raw = raw_attributes or {}
        dd = bool(getattr(cs, "providesDirectionalDerivative", False)) or \
            raw.get("providesDirectionalDerivatives", "false") in ("true", "1")
        return cls(bool(cs.canGetAndSetFMUstate), bool(cs.canSerializeFMUstate),
                   bool(getattr(cs, "canInterpolateInputs", False)),
                   int(getattr(cs, "maxOutputDerivativeOrder", 0) or 0),
                   bool(getattr(cs, "canHandleVariableCommunicationStepSize", False)), dd,
                   bool(getattr(cs, "hasEventMode", False)))


@dataclass
class Model:
    """An FMU as the master knows it after reading it."""
    spec: ComponentSpec
    md: object                      # fmpy ModelDescription
    vars: Dict[str, object]         # name -> ModelVariable
    feedthrough: Dict[str, frozenset]  # output name -> names of inputs it depends on
    capabilities: Capabilities = field(default_factory=Capabilities)
    tolerated: List[str] = field(default_factory=list)   # modelDescription problems read past
    implementation: str = "CoSimulation"                 # or "ModelExchange": integrated by the master

    @property
    def model_identifier(self) -> str:
        iface = self.md.coSimulation if self.implementation == "CoSimulation" else self.md.modelExchange
        return getattr(iface, "modelIdentifier", "") or ""


_Model = Model   # the name it had


def _raw_cs_attributes(path: str) -> Dict[str, str]:
    """The <CoSimulation> element's attributes as written (fmpy drops the FMI 3 name
    ``providesDirectionalDerivatives``)."""
    import zipfile
    from lxml import etree
    try:
        if os.path.isdir(path):
            with open(os.path.join(path, "modelDescription.xml"), "rb") as f:
                data = f.read()
        else:
            with zipfile.ZipFile(path) as zf:
                data = zf.read("modelDescription.xml")
        el = etree.fromstring(data, etree.XMLParser(resolve_entities=False, no_network=True)).find("CoSimulation")
        return dict(el.attrib) if el is not None else {}
    except Exception:  # noqa: BLE001 - capabilities then come from fmpy alone
        return {}


def _problem_kind(problem: str) -> str:
    """A short name for a modelDescription problem, to count them by kind."""
    p = problem.lower()
    if "unit" in p and ("not defined" in p or "undefined" in p):
        return "undefined unit"
    if "dependenc" in p:
        return "dependencies"
    if "initialunknown" in p.replace(" ", "") or "initial unknown" in p:
        return "initial unknowns"
    if "start" in p:
        return "start values"
    if "element" in p or "attribute" in p or "schema" in p:
        return "schema"
    return "other"


def read_md(path: str):
    """(ModelDescription, problems read past): fmpy's strict reading first; where it
    refuses a file that tools run anyway (undefined units, odd dependencies, schema
    details), the file is read without validation and the problems are returned."""
    from fmpy import read_model_description
    try:
        return read_model_description(path), []
    except Exception as exc:  # noqa: BLE001 - fmpy's ValidationError or a plain Exception
        problems = list(getattr(exc, "problems", None) or [])
        if not problems:
            raise
    md = read_model_description(path, validate=False)
    return md, problems


def zip_problems(path: str) -> List[str]:
    """What makes an FMU file unusable before anything is extracted or loaded: not a zip,
    entries that would land outside the folder (absolute, '..', drive letters, backslashes),
    and for a pythonfmu FMU a slave module that resources/ does not contain (its binary
    crashes the process that loads it). An unzipped FMU folder has no zip problems."""
    import zipfile
    if os.path.isdir(path):
        return [] if os.path.isfile(os.path.join(path, "modelDescription.xml")) else \
            [f"{path!r} is a folder without modelDescription.xml (not an unzipped FMU)"]
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
            bad = [n for n in names if n.startswith("/") or "\\" in n or ":" in n
                   or ".." in n.split("/")]
            if bad:
                return [f"{path!r} has zip entries outside the FMU folder ({', '.join(bad[:3])}); "
                        "refusing to extract it"]
            if "resources/slavemodule.txt" in names:
                module = zf.read("resources/slavemodule.txt").decode("utf-8", "replace").strip()
                module = module.splitlines()[0].strip() if module else ""
                if not module:
                    return [f"{path!r}: resources/slavemodule.txt is empty (a pythonfmu FMU "
                            "must name its slave module)"]
                if f"resources/{module}.py" not in names:
                    return [f"{path!r}: resources/{module}.py, the slave module named by "
                            "resources/slavemodule.txt, is missing from the FMU"]
    except (zipfile.BadZipFile, OSError) as exc:
        return [f"{path!r} is not a readable FMU (zip) file: {exc}"]
    return []


def _platforms(path: str) -> List[str]:
    from fmpy import supported_platforms
    if os.path.isdir(path):
        b = os.path.join(path, "binaries")
        return sorted(os.listdir(b)) if os.path.isdir(b) else []
    try:
        return supported_platforms(path)
    except Exception:  # noqa: BLE001
        return []


def _feedthrough(md) -> Dict[str, frozenset]:
    """Output -> the inputs it depends on directly. Unknown dependencies (none declared, or
    an output missing from ModelStructure) are the worst case: every input."""
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    deps: Dict[str, frozenset] = {}
    for u in md.outputs:
        if u.dependencies is None:
            deps[u.variable.name] = frozenset(inputs)
        else:
            deps[u.variable.name] = frozenset(d.name for d in u.dependencies if d.causality == "input")
    for v in md.modelVariables:
        if v.causality == "output" and v.name not in deps:
            deps[v.name] = frozenset(inputs)
    return deps


def read_model(comp: ComponentSpec, problems: List[str], warnings: Optional[List[str]] = None) -> Optional[Model]:
    """Read one component's FMU; what makes it unusable goes to ``problems`` (with the
    component's name), what only deserves a word to ``warnings``."""
    from fmpy import platform as host_platform
    where = f"component {comp.name!r}"
    if getattr(comp, "kind", "fmu") == "table":
        return _read_table(comp, problems)
    if not os.path.exists(comp.source):
        problems.append(f"{where}: FMU {comp.source!r} does not exist"
                        + (" (run `cosim build`?)" if comp.source.endswith(".fmu") else ""))
        return None
    zp = zip_problems(comp.source)
    if zp:
        problems.extend(f"{where}: {p}" for p in zp)
        return None
    try:
        md, tolerated = read_md(comp.source)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain exceptions for unreadable files
        problems.append(f"{where}: cannot read the modelDescription of {comp.source!r}: {exc}")
        return None
    if md.fmiVersion != "2.0" and not is_fmi3(md):
        problems.append(f"{where}: FMI version {md.fmiVersion!r}, expected '2.0' or '3.0'")
        return None
    impl = getattr(comp, "implementation", None) or None
    if impl not in (None, "CoSimulation", "ModelExchange"):
        problems.append(f"{where}: implementation {impl!r}, expected 'CoSimulation' or 'ModelExchange'")
        return None
    if impl is None:            # the master decides: co-simulation where the FMU offers it
        if md.coSimulation is None and md.modelExchange is None:
            has = [k for k in ("scheduledExecution",) if getattr(md, k, None) is not None]
            problems.append(f"{where}: {comp.source!r} does not support co-simulation nor Model Exchange"
                            + (f" (it has {', '.join(has)} only)" if has else ""))
            return None
        impl = "CoSimulation" if md.coSimulation is not None else "ModelExchange"
    if impl == "CoSimulation" and md.coSimulation is None:
        problems.append(f"{where}: {comp.source!r} has no co-simulation interface"
                        + (" (it has Model Exchange: set implementation='ModelExchange')"
                           if md.modelExchange is not None else ""))
        return None
    if impl == "ModelExchange" and md.modelExchange is None:
        problems.append(f"{where}: {comp.source!r} has no Model Exchange interface (implementation "
                        "'ModelExchange' was asked for)")
        return None
    plats = _platforms(comp.source)
    if host_platform not in plats:
        problems.append(f"{where}: {comp.source!r} has no binary for this platform "
                        f"({host_platform}); it has {', '.join(plats) or 'none'}")
    if tolerated and warnings is not None:
        counts = Counter(_problem_kind(p) for p in tolerated)
        what = ", ".join(f"{n} {k}{'s' if n > 1 and not k.endswith('s') else ''}" for k, n in counts.most_common())
        warnings.append(f"{where}: the modelDescription of {os.path.basename(comp.source)} has "
                        f"{len(tolerated)} problem{'s' if len(tolerated) > 1 else ''} that tools "
                        f"tolerate ({what}); read anyway (`cosim validate` lists them)")
    variables = {v.name: v for v in md.modelVariables}
    if impl == "ModelExchange":
        from .me_members import me_capabilities
        caps = me_capabilities(md)
    else:
        caps = Capabilities.of(md, _raw_cs_attributes(comp.source) if is_fmi3(md) else None)
    return Model(comp, md, variables, _feedthrough(md), caps, tolerated, impl)


_read_model = read_model


def _read_table(comp: ComponentSpec, problems: List[str]) -> Optional[Model]:
    """A CSV table component (cosim.table): its columns are its Real outputs."""
    from .table import CsvTable
    from .virtual import table_model
    try:
        table = CsvTable(comp.source)
    except ConfigError as exc:
        problems.extend(f"component {comp.name!r}: {p}" for p in exc.problems)
        return None
    m = table_model(comp, table)
    m.table = table
    return m
