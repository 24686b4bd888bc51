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

The reader's parts, one concept a module (this one re-exports their public names):

=========================  ==================================================================
``cosim.ssp``              the entry points: :func:`load_system`, :func:`system_from_fmu`
``cosim.ssp_spec``         the flat result: :class:`SystemSpec`, :class:`ComponentSpec`,
                           :class:`ConnectionSpec`, :class:`ConnectorSignal`
``cosim.ssp_xml``          namespaces, schemas and validation, "ignored" lines, opening files
``cosim.ssp_parse``        the tree: systems, components, connectors, bindings, mappings
``cosim.ssp_flatten``      flattening, parameter values, connections through system connectors
``cosim.ssp_units``        units and their conversions
``cosim.ssp_files``        sources, archives, extraction limits
=========================  ==================================================================
"""
from __future__ import annotations

import os
import re
import shutil
import weakref
from typing import List, Optional

from .errors import ConfigError
from .util import parse_key_values
from .ssp_flatten import _flatten, _Leaf, _resolve_connections
from .ssp_parse import _file_units, _parse_system
from .ssp_spec import CLOCKS, ComponentSpec, ConnectionSpec, ConnectorSignal, SystemSpec, Value
from .ssp_xml import (ANNOTATION_TYPE, CSV_TYPE, FMU_TYPE, IMPLEMENTATIONS, LEGACY_ANNOTATION_TYPES, NS,
                      OSP_ANNOTATION_TYPE, OSP_NS, SSP_TYPES, _float_attr, _Loader, _type_fits)  # noqa: F401
# the parts' private names too, importable from here too (code that imported them from here)
from .ssp_flatten import (_apply, _behind_connector, _collect_edges, _endpoint, _name, _settable,  # noqa: F401
                          _system_connector, _typed, _unit_step)
from .ssp_parse import (_check_connectors, _Conn, _connections, _connectors, _Node, _parse_bindings,  # noqa: F401
                        _parse_component, _parse_mapping, _parse_parameter_set, _PV, _value)
from .ssp_xml import (_INT_TAGS, _OTHER_TOOLS, _OUR_ANNOTATIONS, _PREFIX, _REAL_TAGS, _SCHEMAS,  # noqa: F401
                      _TYPE_TAGS, _UNDERSTOOD, _ignored_elements, _ignored_elements_in, _ignored_line, _Loc, _q,
                      _schema_for, _schema_problems, _ssp1_schema_path, _ssp2_schema_path, _type_class, _validate)

__all__ = ["load_system", "system_from_fmu", "SystemSpec", "ComponentSpec", "ConnectionSpec", "ConnectorSignal",
           "Value", "NS", "ANNOTATION_TYPE", "LEGACY_ANNOTATION_TYPES", "OSP_ANNOTATION_TYPE", "OSP_NS",
           "FMU_TYPE", "SSP_TYPES", "CSV_TYPE", "IMPLEMENTATIONS"]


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


def _problems(problems: List[str], where: str) -> ConfigError:
    """The error of a system file's problems: the file named once (most problems name it
    themselves, with the line: 'walking.ssd:64: ...')."""
    return ConfigError(problems, "" if all(p.startswith(where) for p in problems) else where)


def _load_system(path: str, ld: _Loader) -> SystemSpec:
    root, loc = ld.open_ssd(path, path)
    top = _parse_system(ld, root.find("ssd:System", NS), loc, _file_units(ld, root, loc))
    if ld.problems:
        raise _problems(ld.problems, loc.where)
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
    osp_step = oms_step = None
    for ann in root.iter(f"{{{NS['ssc']}}}Annotation"):
        if ann.get("type") == OSP_ANNOTATION_TYPE:
            for fs in ann.iter(f"{{{OSP_NS}}}FixedStepAlgorithm"):
                if fs.get("baseStepSize"):
                    osp_step = _float_attr(fs, "baseStepSize", where, problems)
            continue
        if ann.get("type") == OMS_ANNOTATION_TYPE:
            oms_step = _oms_master(ann, where, problems, oms_step)
            continue
        if ann.get("type") != ANNOTATION_TYPE and ann.get("type") not in LEGACY_ANNOTATION_TYPES:
            continue
        for s in ann:
            _our_settings(spec, s, where, problems)
    if spec.step_size is None:
        spec.step_size = osp_step if osp_step is not None else oms_step
    if problems:
        raise _problems(problems, where)
    seen = set()
    spec.warnings = [w for w in ld.warnings if not (w in seen or seen.add(w))]
    return spec


OMS_ANNOTATION_TYPE = "org.openmodelica"


def _our_settings(spec: SystemSpec, s, where: str, problems: List[str]) -> None:
    """``<cosim:Settings stepSize= algorithm= algorithmOptions= order= tolerance= clock=/>``."""
    spec.step_size = _float_attr(s, "stepSize", where, problems) if s.get("stepSize") else spec.step_size
    if s.get("algorithm"):
        spec.algorithm = s.get("algorithm")
    if s.get("algorithmOptions"):
        try:
            spec.algorithm_options = parse_key_values(
                [o for o in s.get("algorithmOptions").split(",") if o.strip()], f"{where}: algorithmOptions")
        except ConfigError as e:
            problems.extend(e.problems)
    if s.get("order"):
        spec.order = [n.strip() for n in s.get("order").split(",") if n.strip()]
    if s.get("tolerance"):
        spec.tolerance = _float_attr(s, "tolerance", where, problems)
    if s.get("clock"):
        if s.get("clock") not in CLOCKS:
            problems.append(f"{where}: annotation attribute clock must be one of {', '.join(CLOCKS)}, "
                            f"got {s.get('clock')!r}")
        else:
            spec.clock = s.get("clock")


def _oms_master(ann, where: str, problems: List[str], step):
    """The step of OMSimulator's fixed-step master (``oms:SimulationInformation``,
    ``FixedStepMaster stepSize``): the system's step where neither our annotation nor
    libcosim's gives one. Its ``relativeTolerance`` is OMSimulator's own setting and is not
    taken (our shipped files carry 1e-4 for OMSimulator); ours is ``tolerance`` (docs/ssp.md)."""
    for e in ann.iter():
        if isinstance(e.tag, str) and e.tag.rsplit("}", 1)[-1] == "FixedStepMaster" and e.get("stepSize"):
            step = _float_attr(e, "stepSize", where, problems)
    return step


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
