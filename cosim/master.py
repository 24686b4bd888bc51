"""Check and run a co-simulation of FMI 2.0 and FMI 3.0 co-simulation FMUs with fmpy.

Algorithms (docs/cosim.md), on the integer grid t_k = start + k*step:

- ``gauss-seidel`` (default): FMUs step one after another in an order derived
  from the connections (upstream first; inside a feedback loop, an FMU whose
  outputs do not depend directly on its inputs goes first). Each FMU gets its
  inputs from the latest outputs, i.e. from FMUs already stepped to t_k+1.
- ``jacobi``: every FMU gets the outputs at t_k, then all step. A direct
  feedthrough in a loop thereby lags one communication step.

Before the first step the inputs are propagated through the system during
initialization mode, so that outputs with direct feedthrough are consistent
at the start time. Scalar Real, Integer, Enumeration, Boolean and String signals are
connected (both ends of one kind); every output of any type is recorded; an FMU that asks
to terminate ends the run orderly (``Result.terminated``).
"""
from __future__ import annotations

import ctypes
import hashlib
import math
import os
import time as _time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from .errors import ConfigError
from .ssp import ANNOTATION_TYPE, ComponentSpec, ConnectionSpec, SystemSpec

STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]

def _t(t: float) -> str:
    # a grid time for messages: 0.3, not 0.30000000000000004
    return repr(round(t, 12))


# ----------------------------------------------------------------------------- FMI types
#
# One table for both FMI versions: a variable's declared type -> its "kind" (what can be
# connected to what: Float32 and Float64 are both Real, the integer widths are all Integer)
# and the raw getter/setter with the ctypes element type. FMI 2 getters take
# (c, vr*, nvr, values*), FMI 3 getters (c, vr*, nvr, values*, nValues).

KINDS = {"Real": "Real", "Float64": "Real", "Float32": "Real",
         "Integer": "Integer", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
         "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer",
         "UInt64": "Integer", "Enumeration": "Enumeration", "Boolean": "Boolean",
         "String": "String", "Binary": "Binary", "Clock": "Clock"}


def kind(var) -> str:
    """'Real', 'Integer', 'Enumeration', 'Boolean', 'String', 'Binary' or 'Clock'."""
    return KINDS.get(var.type, var.type)


def _fmi3(md) -> bool:
    return str(md.fmiVersion).startswith("3")


def _accessor(fmi3: bool, type_: str):
    """(getter name, setter name, ctypes element type) for a variable type."""
    c = ctypes
    if not fmi3:
        if type_ == "Real":
            return "fmi2GetReal", "fmi2SetReal", c.c_double
        if type_ in ("Integer", "Enumeration"):
            return "fmi2GetInteger", "fmi2SetInteger", c.c_int
        if type_ == "Boolean":
            return "fmi2GetBoolean", "fmi2SetBoolean", c.c_int
        return "fmi2GetString", "fmi2SetString", c.c_char_p
    ct = {"Float64": c.c_double, "Float32": c.c_float, "Int8": c.c_int8, "UInt8": c.c_uint8,
          "Int16": c.c_int16, "UInt16": c.c_uint16, "Int32": c.c_int32, "UInt32": c.c_uint32,
          "Int64": c.c_int64, "UInt64": c.c_uint64, "Boolean": c.c_bool, "String": c.c_char_p,
          "Enumeration": c.c_int64, "Binary": c.POINTER(c.c_uint8)}[type_]
    name = "Int64" if type_ == "Enumeration" else type_
    return f"fmi3Get{name}", f"fmi3Set{name}", ct


def size(var, variables: Mapping[str, object]) -> int:
    """Number of values of ``var``: 1 for a scalar, the product of its dimensions for an
    FMI 3 array (a dimension given by a structural parameter takes that parameter's start)."""
    n = 1
    by_vr = None
    for d in getattr(var, "dimensions", None) or ():
        if d.start not in (None, ""):
            n *= int(d.start)
            continue
        ref = d.variable
        if ref is None:
            if by_vr is None:
                by_vr = {v.valueReference: v for v in variables.values()}
            ref = by_vr.get(d.valueReference)
        n *= int(ref.start) if ref is not None and ref.start not in (None, "") else 0
    return n


def is_array(var) -> bool:
    return bool(getattr(var, "dimensions", None))


def _to_python(type_: str, raw, binary_size: int = 0):
    if type_ in ("Real", "Float64", "Float32"):
        return float(raw)
    if type_ == "Boolean":
        return bool(raw)
    if type_ == "String":
        return raw.decode("utf-8", "replace") if raw is not None else ""
    if type_ == "Binary":
        return bytes(ctypes.cast(raw, ctypes.POINTER(ctypes.c_uint8 * binary_size)).contents) if raw else b""
    return int(raw)


def _to_c(type_: str, value):
    if type_ == "String":
        return str(value).encode("utf-8")
    if type_ == "Boolean":
        return bool(value)
    if type_ in ("Real", "Float64", "Float32"):
        return float(value)
    return int(value)


# ----------------------------------------------------------------------------- checking

@dataclass
class _Model:
    spec: ComponentSpec
    md: object                      # fmpy ModelDescription
    vars: Dict[str, object]         # name -> ModelVariable
    feedthrough: Dict[str, frozenset]  # output name -> names of inputs it depends on


def _read_model(comp: ComponentSpec, problems: List[str]) -> Optional[_Model]:
    from fmpy import read_model_description, supported_platforms
    from fmpy import platform as host_platform
    if not os.path.isfile(comp.source):
        problems.append(f"component {comp.name!r}: FMU {comp.source!r} does not exist"
                        + (" (run `cosim build`?)" if comp.source.endswith(".fmu") else ""))
        return None
    zp = zip_problems(comp.source)
    if zp:
        problems.extend(f"component {comp.name!r}: {p}" for p in zp)
        return None
    try:
        md = read_model_description(comp.source)
    except Exception as exc:  # fmpy raises plain exceptions for unreadable files
        problems.append(f"component {comp.name!r}: cannot read the modelDescription of "
                        f"{comp.source!r}: {exc}")
        return None
    if md.fmiVersion != "2.0" and not str(md.fmiVersion).startswith("3."):
        problems.append(f"component {comp.name!r}: FMI version {md.fmiVersion!r}, expected '2.0' or '3.0'")
        return None
    if md.coSimulation is None:
        problems.append(f"component {comp.name!r}: {comp.source!r} does not support co-simulation")
        return None
    try:
        plats = supported_platforms(comp.source)
    except Exception:
        plats = []
    if host_platform not in plats:
        problems.append(f"component {comp.name!r}: {comp.source!r} has no binary for this platform "
                        f"({host_platform}); it has {', '.join(plats) or 'none'}")
    variables = {v.name: v for v in md.modelVariables}
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    deps: Dict[str, frozenset] = {}
    for u in md.outputs:
        if u.dependencies is None:   # unknown: may depend on every input
            deps[u.variable.name] = frozenset(inputs)
        else:
            deps[u.variable.name] = frozenset(d.name for d in u.dependencies if d.causality == "input")
    for v in md.modelVariables:      # outputs missing from ModelStructure: assume the worst
        if v.causality == "output" and v.name not in deps:
            deps[v.name] = frozenset(inputs)
    return _Model(comp, md, variables, deps)


def zip_problems(path: str) -> List[str]:
    """What makes an FMU file unusable before anything is extracted or loaded: not a zip,
    entries that would land outside the folder (absolute, '..', drive letters, backslashes),
    and for a pythonfmu FMU a slave module that resources/ does not contain (its binary
    crashes the process that loads it)."""
    import zipfile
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


def _convert(var, value, where: str, problems: List[str]):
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
            return int(value)
        if t == "Boolean":
            if isinstance(value, str):
                if value.lower() not in ("true", "false", "1", "0"):
                    raise ValueError
                return value.lower() in ("true", "1")
            return bool(value)
        return str(value)
    except (TypeError, ValueError):
        problems.append(f"{where}: {value!r} is not a valid {t} value")
        return None


@dataclass
class CheckedSystem:
    spec: SystemSpec
    models: Dict[str, _Model]
    values: Dict[str, Dict[str, object]]   # component -> variable -> typed value
    warnings: List[str] = field(default_factory=list)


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


def check_system(spec: SystemSpec, overrides: Optional[Mapping[str, object]] = None,
                 allow_unconnected: bool = False) -> CheckedSystem:
    """Check everything that can be checked before running; raise one ConfigError with all problems."""
    problems: List[str] = []
    warnings: List[str] = []
    models: Dict[str, _Model] = {}
    allow_unconnected = allow_unconnected or getattr(spec, "single_fmu", False)
    for comp in spec.components:
        m = _read_model(comp, problems)
        if m is not None:
            models[comp.name] = m
    names = {c.name for c in spec.components}

    driven: Dict[Tuple[str, str], ConnectionSpec] = {}
    for con in spec.connections:
        where = f"connection {con}" + (f" (line {con.line})" if con.line else "")
        ok = True
        for elem, conn, role in ((con.start_element, con.start_connector, "output"),
                                 (con.end_element, con.end_connector, "input")):
            if elem not in names:
                problems.append(f"{where}: no component named {elem!r}")
                ok = False
                continue
            m = models.get(elem)
            if m is None:
                ok = False
                continue
            v = m.vars.get(conn)
            if v is None:
                problems.append(f"{where}: {elem!r} has no variable {conn!r}")
                ok = False
            elif v.causality != role:
                problems.append(f"{where}: {elem}.{conn} has causality {v.causality!r}, "
                                f"expected {role!r} (connections go output -> input)")
                ok = False
            elif kind(v) in ("Binary", "Clock") or is_array(v):
                what = "an array" if is_array(v) else f"a {v.type} variable"
                problems.append(f"{where}: {elem}.{conn} is {what}; only scalar Real, Integer, "
                                "Enumeration, Boolean and String signals can be connected")
                ok = False
        if ok:
            src = models[con.start_element].vars[con.start_connector]
            dst = models[con.end_element].vars[con.end_connector]
            if kind(src) != kind(dst):
                problems.append(f"{where}: {con.start_element}.{con.start_connector} is {src.type} but "
                                f"{con.end_element}.{con.end_connector} is {dst.type}; connected "
                                "signals must be of the same type (Real, Integer, Enumeration, "
                                "Boolean or String)")
                ok = False
            elif kind(src) != "Real" and (con.factor != 1.0 or con.offset != 0.0):
                problems.append(f"{where}: a linear transformation (factor {con.factor!r}, offset "
                                f"{con.offset!r}) applies to Real signals only, not to {src.type}")
                ok = False
        if ok:
            key = (con.end_element, con.end_connector)
            if key in driven:
                problems.append(f"input {key[0]}.{key[1]} is driven twice: by {driven[key]} and by {con}")
            else:
                driven[key] = con

    # an input that a (broken) connection targets is reported at that connection only
    targeted = {(c.end_element, c.end_connector) for c in spec.connections}
    values: Dict[str, Dict[str, object]] = {c.name: {} for c in spec.components}
    merged: List[Tuple[str, str, object, str]] = []
    for comp in spec.components:
        for var, value in comp.parameters.items():
            merged.append((comp.name, var, value, f"parameter binding {comp.name}.{var}"))
    for key, value in (overrides or {}).items():
        inst, _, var = key.partition(".")
        merged.append((inst, var, value, f"--set {key}"))
    for inst, var, value, where in merged:
        if inst not in names:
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
        cv = _convert(v, value, where, problems)
        if cv is not None:
            values[inst][var] = cv

    for inst, m in models.items():
        for v in m.md.modelVariables:
            if v.causality == "input" and (inst, v.name) not in driven and v.name not in values[inst] \
                    and (inst, v.name) not in targeted:
                msg = f"input {inst}.{v.name} is not connected and has no value"
                if allow_unconnected:
                    warnings.append(msg + f"; it keeps its start value {v.start if v.start is not None else '(none)'}")
                else:
                    problems.append(msg + " (connect it, bind it in the .ssd, --set it, "
                                    "or allow unconnected inputs)")
    if problems:
        raise ConfigError(problems, spec.path)
    checked = CheckedSystem(spec, models, values, warnings)
    loop = _algebraic_loop(checked)
    if loop:
        warnings.append("algebraic loop through direct feedthrough: " + " -> ".join(loop)
                        + "; it is broken by the stepping order (values one step old)")
    return checked


def _algebraic_loop(cs: CheckedSystem) -> Optional[List[str]]:
    """A cycle of connections and direct feedthroughs, as a list of 'inst.var', or None."""
    edges: Dict[str, List[str]] = {}
    for con in cs.spec.connections:
        edges.setdefault(f"{con.start_element}.{con.start_connector}", []).append(
            f"{con.end_element}.{con.end_connector}")
    for inst, m in cs.models.items():
        for out, ins in m.feedthrough.items():
            for i in ins:
                edges.setdefault(f"{inst}.{i}", []).append(f"{inst}.{out}")
    state: Dict[str, int] = {}
    stack: List[str] = []

    def dfs(n):
        state[n] = 1
        stack.append(n)
        for nxt in edges.get(n, ()):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if state.get(nxt) is None:
                r = dfs(nxt)
                if r:
                    return r
        state[n] = 2
        stack.pop()
        return None

    for n in list(edges):
        if state.get(n) is None:
            r = dfs(n)
            if r:
                return r
    return None


def stepping_order(cs: CheckedSystem, explicit: Optional[Sequence[str]] = None) -> List[str]:
    """Gauss-Seidel order: upstream first; in a loop, FMUs without direct feedthrough first."""
    names = [c.name for c in cs.spec.components]
    if explicit:
        if sorted(explicit) != sorted(names):
            raise ConfigError([f"order {', '.join(explicit)!s} must name every component exactly once "
                               f"({', '.join(names)})"])
        return list(explicit)
    deps = {n: set() for n in names}
    for con in cs.spec.connections:
        if con.start_element != con.end_element:
            deps[con.end_element].add(con.start_element)
    feed = {n: any(cs.models[n].feedthrough.values()) for n in names}
    order: List[str] = []
    remaining = list(names)
    while remaining:
        ready = [n for n in remaining if deps[n] <= set(order)]
        if not ready:
            ready = [n for n in remaining if not feed[n]] or remaining[:1]
        order.append(ready[0])
        remaining.remove(ready[0])
    return order


# ----------------------------------------------------------------------------- running
#
# The run is made of small named parts:
#   _Instance        one FMU instance; every FMI call that is not on the hot path goes
#                    through its funnel ``call`` (status check + failure message)
#   ALGORITHMS       the registry of communication-step functions (Gauss-Seidel, Jacobi)
#   Recorder         where the rows go (MemoryRecorder; cosim.results.CsvRecorder streams)
#   CoSimulation     context manager: extract, instantiate, initialize, step, terminate,
#                    and always clean up (free the instances, delete the unzipped FMUs)
#   simulate         checks the settings and the system, then drives the above

class StepFailure(Exception):
    """An FMI call returned fmi2Discard/Error/Fatal (or an FMU logged an error); the message
    names the component, the function, the time and the FMU's own reason."""


_StepFailure = StepFailure   # old private name


def _status_label(st: int, prefix: str = "fmi2") -> str:
    return f"{prefix}{STATUS[st].capitalize()}" if 0 <= st < len(STATUS) else f"status {st}"


class Terminated(Exception):
    """An FMU asked to end the simulation (FMI 2: fmi2DoStep returned fmi2Discard and
    fmi2GetBooleanStatus(fmi2Terminated) is true; FMI 3: fmi3DoStep set terminateSimulation).
    Not a failure: the run ends orderly after recording the outputs at ``t_end``."""

    def __init__(self, component: str, t: Optional[float], t_end: Optional[float]):
        super().__init__(f"component {component!r} requested termination at t="
                         f"{_t(t_end) if t_end is not None and math.isfinite(t_end) else _t(t)}")
        self.component, self.t, self.t_end = component, t, t_end


def failure(inst: "_Instance", function: str, st: int, t: Optional[float] = None) -> Exception:
    """The one builder of failure messages for an FMI call that returned ``st``; a doStep that
    ended because the FMU asks to terminate gives ``Terminated`` instead."""
    if function.endswith("DoStep") and st == 2:
        t_end = inst.terminated()
        if t_end is not None:
            return Terminated(inst.name, t, t_end)
    detail = inst.last_error()
    at = f" at t={_t(t)}" if t is not None else ""
    return StepFailure(f"component {inst.name!r} failed in {function}{at} with "
                       f"{_status_label(st, inst.prefix)}" + (f": {detail}" if detail else ""))


class _LogRouter:
    """Routes FMU log messages to their instance.

    fmpy's C logger proxy (which formats the printf-style messages) keeps a single
    callback per process, so one callback serves every instance. Each instance's
    callback struct carries a unique ``componentEnvironment`` token and messages
    are routed by it (not by instance name: two simulations in one process may use
    the same names). The table holds only instances that are alive.
    """

    def __init__(self):
        import itertools
        self.table: Dict[int, "_Instance"] = {}
        self.tokens = itertools.count(1)      # next() is atomic under the GIL
        self.cb = None

    def callbacks(self, inst: "_Instance"):
        if inst.fmi3:
            return self.callbacks3(inst)
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        if self.cb is None:
            self.cb = fmi2CallbackLoggerTYPE(self._route)
        token = next(self.tokens)
        self.table[token] = inst
        inst.log_token = token
        cb = fmi2CallbackFunctions()
        cb.logger = self.cb
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        cb.componentEnvironment = token
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(cb))
        except Exception:  # noqa: BLE001 - no proxy on this platform: raw messages
            pass
        return cb

    def callbacks3(self, inst: "_Instance"):
        """FMI 3: (instanceEnvironment token, fmi3LogMessageCallback); messages come
        formatted already, so no proxy is needed."""
        from fmpy.fmi3 import fmi3LogMessageCallback
        if getattr(self, "cb3", None) is None:
            self.cb3 = fmi3LogMessageCallback(self._route3)
        token = next(self.tokens)
        self.table[token] = inst
        inst.log_token = token
        return token, self.cb3

    def _route3(self, env, status, category, message) -> None:
        inst = self.table.get(env) if env is not None else None
        if inst is not None:
            inst.logger(env, None, status, category, message)

    def release(self, inst: "_Instance") -> None:
        self.table.pop(getattr(inst, "log_token", None), None)

    def _route(self, env, instance_name, status, category, message) -> None:
        inst = self.table.get(env) if env is not None else None
        if inst is None:   # a proxy that does not pass the environment: route by name
            name = instance_name.decode("utf-8", "replace") if instance_name else ""
            inst = next((i for i in self.table.values() if i.name == name), None)
        if inst is not None:
            inst.logger(env, instance_name, status, category, message)


_LOG = _LogRouter()


@dataclass
class Result:
    """Outcome of a run: the recorded rows, status and everything needed to reproduce it.

    ``status`` is 'ok', 'failed' (an FMU failed; ``failed_in`` says in which phase:
    'instantiation', 'initialization', 'step' or 'output') or 'interrupted' (SIGINT/SIGTERM
    with ``handle_signals``). The rows recorded up to then are kept.
    """
    columns: List[str]
    rows: Sequence[Tuple[float, ...]]
    status: str
    message: str
    settings: Dict[str, object]
    components: Dict[str, Dict[str, object]]
    warnings: List[str]
    wall_time: float
    steps: int
    step_cost: Dict[str, float] = field(default_factory=dict)  # seconds per step in each FMU's own calls (profile)
    failed_in: str = ""
    loop_time: float = 0.0      # seconds spent stepping (the loop alone: no setup, initialization, teardown)
    # an FMU asked to end the run (status stays 'ok'): {"component": name, "time": t}
    terminated: Dict[str, object] = field(default_factory=dict)
    realtime: Dict[str, object] = field(default_factory=dict)  # achieved timing of a paced run (RealTime.summary)

    @property
    def df(self):
        import pandas as pd
        reader = getattr(self.rows, "dataframe", None)
        if reader is not None:
            return reader()
        rows = self.rows if isinstance(self.rows, list) else list(self.rows)
        return pd.DataFrame(rows, columns=self.columns)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# Set once a pythonfmu binary was instantiated in this process: its exit-time destructor
# reads freed memory (docs/reliability.md, "pythonfmu at process exit"); the command line
# then leaves with os._exit after writing and flushing everything.
PYTHONFMU_LOADED = False


class _CapturedStderr:
    """Capture what native code prints on file descriptor 2 (pythonfmu prints a slave's
    Python exception there), so that a failure is reported in one line with that reason."""

    def __init__(self):
        self.data = b""

    def __enter__(self):
        import sys
        import tempfile
        try:
            sys.stderr.flush()
            self.saved = os.dup(2)
            self.file = tempfile.TemporaryFile()
            os.dup2(self.file.fileno(), 2)
        except (OSError, ValueError):
            self.saved = None
        return self

    def __exit__(self, *exc):
        if self.saved is not None:
            os.dup2(self.saved, 2)
            os.close(self.saved)
            self.file.seek(0)
            self.data = self.file.read()
            self.file.close()
        return False

    def last_line(self) -> str:
        lines = [line.strip() for line in self.data.decode("utf-8", "replace").splitlines() if line.strip()]
        return lines[-1] if lines else ""

    def replay(self) -> None:
        if self.data:
            os.write(2, self.data)


class _Instance:
    """One FMU instance (FMI 2 or FMI 3), with the raw FMI functions bound for the hot loop.

    ``values`` holds the recorded outputs in the model's variable order (Real as float,
    Integer/Enumeration as int, Boolean as bool, String as str, Binary as bytes, an FMI 3
    array as a tuple). An instance whose outputs are all scalar Real (Float64) and whose
    connected inputs are all Real takes the fast path (``n_out``/``n_in``: one
    Get/SetReal per step into prepared ctypes arrays); any other instance reads and sets
    through its typed ``getters``/``setters`` groups (``n_out``/``n_in`` are then 0)."""

    # defaults of an FMI 2 instance (also for instances made without __init__, in tests)
    fmi3, prefix, n_errors, stop_requested = False, "fmi2", 0, None
    getters: list = []
    setters: list = []

    def __init__(self, name: str, model: _Model, unzipdir: str):
        self.name = name
        self.model = model
        md = model.md
        self.fmi3 = _fmi3(md)
        self.prefix = "fmi3" if self.fmi3 else "fmi2"
        if self.fmi3:
            from fmpy.fmi3 import FMU3Slave
            self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                                 modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        else:
            from fmpy.fmi2 import FMU2Slave
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                                 modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.c = None
        self.logs: List[Tuple[int, str]] = []
        self.outputs = recorded_outputs(md)
        self.out_index = {v.name: i for i, v in enumerate(self.outputs)}
        self.sizes = [size(v, model.vars) for v in self.outputs]
        real = "Float64" if self.fmi3 else "Real"
        self.plain_out = all(v.type == real and not is_array(v) for v in self.outputs)
        n = len(self.outputs)
        self.n_out = n if self.plain_out else 0
        self.out_vr = (ctypes.c_uint * max(1, n))(*[v.valueReference for v in self.outputs])
        self.out_vals = (ctypes.c_double * max(1, n))()
        self.values: list = [0.0] * n
        self.getters: list = []        # typed read groups (not plain_out)
        self.inputs: List[Tuple[int, int, float, float]] = []   # (src position in seq, src output, factor, offset)
        self.setters: list = []        # typed write groups (an input that is not Real)
        self.in_vr = None
        self.in_vals = None
        self.n_in = 0
        self.initialized = False
        self.cost = 0.0
        self.stop_requested: Optional[float] = None   # FMI 3: terminateSimulation (its time)
        self.n_errors = 0                              # messages logged with fmi2Error/Fatal
        self.last_successful: Optional[float] = None

    def logger(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        if status >= 3:
            self.n_errors += 1
        self.logs.append((int(status), text))
        if len(self.logs) > 200:
            del self.logs[:100]

    def last_error(self) -> str:
        """The FMU's last error message, on one line."""
        for status, text in reversed(self.logs):
            if status >= 2:
                return " ".join(line.strip() for line in text.splitlines() if line.strip())
        return ""

    def wire(self, in_names: List[str], sources: List[Tuple[int, int, float, float]]):
        real = "Float64" if self.fmi3 else "Real"
        vars_ = [self.model.vars[n] for n in in_names]
        if all(v.type == real for v in vars_):
            self.n_in = len(in_names)
            self.in_vr = (ctypes.c_uint * max(1, self.n_in))(*[v.valueReference for v in vars_])
            self.in_vals = (ctypes.c_double * max(1, self.n_in))()
            self.inputs = sources
            return
        # typed groups: one Set call per type, values converted from the source's values
        groups: Dict[str, list] = {}
        for v, src in zip(vars_, sources):
            groups.setdefault(v.type, []).append((v, src))
        self.inputs = []
        for type_, members in groups.items():
            _, setter, ct = _accessor(self.fmi3, type_)
            n = len(members)
            vr = (ctypes.c_uint * n)(*[v.valueReference for v, _ in members])
            self.setters.append([setter, type_, vr, (ct * n)(), n, [s for _, s in members]])

    def instantiate(self, callbacks) -> None:
        global PYTHONFMU_LOADED
        if (self.model.md.generationTool or "").lower().startswith("pythonfmu"):
            PYTHONFMU_LOADED = True
        with _CapturedStderr() as printed:
            try:
                if self.fmi3:
                    self._instantiate3(callbacks)
                else:
                    self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
                failed = False
            except Exception:  # noqa: BLE001 - fmpy raises a plain Exception for a NULL component
                failed = True
        if failed:
            detail = self.last_error()
            extra = printed.last_line()
            if extra and extra not in detail:
                detail = f"{detail} ({extra})" if detail else extra
            fn = "fmi3InstantiateCoSimulation" if self.fmi3 else "fmi2Instantiate"
            raise StepFailure(f"component {self.name!r} failed in {fn}"
                              + (f": {detail}" if detail else " (it returned no instance)"))
        printed.replay()
        f = self.fmu._functions
        self.c = self.fmu.component
        if self.fmi3:
            self._bind3(f)
        else:
            self.do_step = f["fmi2DoStep"]
            self.get_real = f["fmi2GetReal"]
            self.set_real = f["fmi2SetReal"]
        if not self.plain_out:
            groups: Dict[str, list] = {}
            pos = 0
            for v, n in zip(self.outputs, self.sizes):
                groups.setdefault(v.type, []).append((v, pos, n))
                pos += 1
            for type_, members in groups.items():
                getter, _, ct = _accessor(self.fmi3, type_)
                nv = sum(n for _, _, n in members)
                vr = (ctypes.c_uint * len(members))(*[v.valueReference for v, _, _ in members])
                fn = self._getter(f, getter, type_, len(members), nv)
                self.getters.append((fn, getter, type_, vr, (ct * max(1, nv))(),
                                     [(p, n, is_array(v)) for v, p, n in members]))
        for g in self.setters:
            g[0] = self._setter(f, g[0], g[1])

    def _instantiate3(self, env) -> None:
        """fmi3InstantiateCoSimulation with the router's instanceEnvironment token and logger
        (fmpy's FMU3Slave.instantiate passes no environment); no event mode, no early return."""
        from fmpy.fmi3 import fmi3IntermediateUpdateCallback
        token, logger = env
        self.fmu.logMessage = logger
        self.fmu.intermediateUpdate = fmi3IntermediateUpdateCallback()
        md = self.model.md
        res = os.path.join(self.fmu.unzipDirectory, "resources") + os.path.sep
        self.fmu.component = self.fmu.fmi3InstantiateCoSimulation(
            self.name.encode("utf-8"), (md.guid or "").encode("utf-8"), res.encode("utf-8"),
            False, True, False, False, (ctypes.c_uint * 0)(), 0, ctypes.c_void_p(token),
            logger, self.fmu.intermediateUpdate)
        if not self.fmu.component:
            raise RuntimeError("NULL instance")

    def _bind3(self, f) -> None:
        """FMI 3 functions with the FMI 2 call shapes the loop uses. fmi3DoStep's
        terminateSimulation is reported to the loop as a status above fmi3Warning (its one
        check then catches it) and turned into an orderly end by ``failure``."""
        raw_step, raw_get, raw_set = f["fmi3DoStep"], f["fmi3GetFloat64"], f["fmi3SetFloat64"]
        ev, term, early = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()
        last = ctypes.c_double()
        refs = (ctypes.byref(ev), ctypes.byref(term), ctypes.byref(early), ctypes.byref(last))
        me = self

        def do_step(c, t, h, no_set_prior):
            st = raw_step(c, t, h, bool(no_set_prior), *refs)
            if term.value and st <= 1:
                me.stop_requested = last.value if early.value else t + h
                return 2
            return st

        def get_real(c, vr, n, vals):
            return raw_get(c, vr, n, vals, n)

        def set_real(c, vr, n, vals):
            return raw_set(c, vr, n, vals, n)
        self.do_step, self.get_real, self.set_real = do_step, get_real, set_real

    def _getter(self, f, name: str, type_: str, nvr: int, nv: int):
        raw = f[name]
        if not self.fmi3:
            return raw
        if type_ == "Binary":
            sizes = (ctypes.c_size_t * max(1, nv))()
            self.binary_sizes = sizes
            return lambda c, vr, n, vals: raw(c, vr, n, sizes, vals, nv)
        return lambda c, vr, n, vals: raw(c, vr, n, vals, nv)

    def _setter(self, f, name: str, type_: str):
        raw = f[name]
        if not self.fmi3:
            return raw
        return lambda c, vr, n, vals: raw(c, vr, n, vals, n)

    def terminated(self) -> Optional[float]:
        """The time at which this instance asked to end the simulation, or None.

        FMI 2: fmi2Terminated after an fmi2Discard, unless the FMU logged an error (status
        fmi2Error or worse: a failure carrying that message) or was generated by pythonfmu:
        its 0.7.0 binary reports fmi2Terminated true after *every* refused step (a slave's
        do_step returning False), and a pythonfmu slave has no other way to refuse a step
        nor any way to ask to terminate, so its Discard is a failure."""
        if self.fmi3:
            return self.stop_requested
        if self.n_errors or (self.model.md.generationTool or "").lower().startswith("pythonfmu"):
            return None
        from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated
        flag, t_last = ctypes.c_int(0), ctypes.c_double(float("nan"))
        f = self.fmu._functions
        try:
            if f["fmi2GetBooleanStatus"](self.c, fmi2Terminated, ctypes.byref(flag)) > 1 or not flag.value:
                return None
            if f["fmi2GetRealStatus"](self.c, fmi2LastSuccessfulTime, ctypes.byref(t_last)) > 1:
                t_last.value = float("nan")
        except Exception:  # noqa: BLE001 - an FMU without the status functions
            return None
        return t_last.value

    def call(self, function: str, *args, t: Optional[float] = None) -> int:
        """The funnel: call the raw FMI ``function`` on this instance and check its status."""
        st = self.fmu._functions[function](self.c, *args)
        if st > 1:
            raise failure(self, function, st, t)
        return st

    def set_value(self, var, value) -> None:
        getter, setter, ct = _accessor(self.fmi3, var.type)
        n = size(var, self.model.vars) if is_array(var) else 1
        vals = value if isinstance(value, (list, tuple)) else [value] * max(1, n)
        vr = (ctypes.c_uint * 1)(var.valueReference)
        arr = (ct * len(vals))(*[_to_c(var.type, x) for x in vals])
        if self.fmi3:
            self.call(setter, vr, 1, arr, len(vals))
        else:
            self.call(setter, vr, 1, arr)

    def exchange(self, seq: List["_Instance"], t: Optional[float] = None) -> None:
        exchange(seq, self, t)

    def read(self, t: Optional[float] = None) -> None:
        read(self, t)

    def time_calls(self) -> None:
        """Profile: wrap this instance's own FMI calls with timers (the loop stays the same)."""
        perf = _time.perf_counter
        me = self

        def timed(fn):
            def call(*args):
                t0 = perf()
                st = fn(*args)
                me.cost += perf() - t0
                return st
            return call
        self.do_step = timed(self.do_step)
        self.set_real = timed(self.set_real)
        self.get_real = timed(self.get_real)
        self.getters = [(timed(g[0]),) + tuple(g[1:]) for g in self.getters]
        for g in self.setters:
            g[0] = timed(g[0])


def recorded_outputs(md) -> list:
    """The outputs that are recorded: every output of any type, in the model's order,
    except clocks (FMI 3 clocks tick, they carry no value to sample)."""
    return [v for v in md.modelVariables if v.causality == "output" and kind(v) != "Clock"]


def exchange(seq: List[_Instance], inst: _Instance, t: Optional[float] = None) -> None:
    """Set the inputs of ``inst`` from the current outputs of ``seq`` (factor * value + offset
    for Real; other types are copied)."""
    if inst.n_in:
        vals = inst.in_vals
        j = 0
        for si, so, f, o in inst.inputs:
            vals[j] = f * seq[si].values[so] + o
            j += 1
        st = inst.set_real(inst.c, inst.in_vr, inst.n_in, vals)
        if st > 1:
            raise failure(inst, "fmi3SetFloat64" if inst.prefix == "fmi3" else "fmi2SetReal", st, t)
    for fn, type_, vr, vals, n, srcs in inst.setters:
        for j, (si, so, f, o) in enumerate(srcs):
            v = seq[si].values[so]
            vals[j] = _to_c(type_, f * v + o if kind_of_type(type_) == "Real" else v)
        st = fn(inst.c, vr, n, vals)
        if st > 1:
            raise failure(inst, _accessor(inst.fmi3, type_)[1], st, t)


def kind_of_type(type_: str) -> str:
    return KINDS.get(type_, type_)


def read(inst: _Instance, t: Optional[float] = None) -> None:
    """Read the outputs of ``inst`` into its ``values``."""
    if inst.n_out:
        st = inst.get_real(inst.c, inst.out_vr, inst.n_out, inst.out_vals)
        if st > 1:
            raise failure(inst, "fmi3GetFloat64" if inst.prefix == "fmi3" else "fmi2GetReal", st, t)
        inst.values = inst.out_vals[:inst.n_out]
        return
    values = inst.values
    for fn, name, type_, vr, vals, slots in inst.getters:
        st = fn(inst.c, vr, len(slots), vals)
        if st > 1:
            raise failure(inst, name, st, t)
        k = 0
        for pos, n, arr in slots:
            if type_ == "Binary":
                values[pos] = _to_python(type_, vals[k], inst.binary_sizes[k])
            elif arr:
                values[pos] = tuple(_to_python(type_, vals[k + i]) for i in range(n))
            else:
                values[pos] = _to_python(type_, vals[k])
            k += n


# ----------------------------------------------------------------------------- algorithms

StepFunction = Callable[[List[_Instance], float, float], None]
ALGORITHM_STEPS: Dict[str, StepFunction] = {}


def register_algorithm(name: str):
    """Register ``fn(seq, t, h)``: advance every instance of ``seq`` (in stepping order) from
    t to t + h, leaving each instance's ``values`` at its outputs at t + h. An iterative
    algorithm can be added the same way (it would save and restore FMU states inside)."""
    def deco(fn: StepFunction) -> StepFunction:
        ALGORITHM_STEPS[name] = fn
        return fn
    return deco


@register_algorithm("gauss-seidel")
def gauss_seidel(seq: List[_Instance], t: float, h: float) -> None:
    """Each FMU in turn: inputs from the latest outputs (upstream FMUs are already at t + h),
    step, read its outputs. The hot loop: exchange and read written out (same calls, same checks)."""
    for inst in seq:
        c = inst.c
        if inst.n_in:
            vals = inst.in_vals
            j = 0
            for si, so, f, o in inst.inputs:
                vals[j] = f * seq[si].values[so] + o
                j += 1
            st = inst.set_real(c, inst.in_vr, inst.n_in, vals)
            if st > 1:
                raise failure(inst, "fmi2SetReal", st, t)
        elif inst.setters:          # inputs of other types (or FMI 3 Float32)
            exchange(seq, inst, t)
        st = inst.do_step(c, t, h, 1)
        if st > 1:
            raise failure(inst, inst.prefix + "DoStep", st, t)
        if inst.n_out:
            st = inst.get_real(c, inst.out_vr, inst.n_out, inst.out_vals)
            if st > 1:
                raise failure(inst, "fmi2GetReal", st, t)
            inst.values = inst.out_vals[:inst.n_out]
        elif inst.getters:          # outputs of other types or arrays
            read(inst, t)


@register_algorithm("jacobi")
def jacobi(seq: List[_Instance], t: float, h: float) -> None:
    """Every FMU gets the outputs at t, then all step, then all outputs are read."""
    for inst in seq:
        exchange(seq, inst, t)
    for inst in seq:
        st = inst.do_step(inst.c, t, h, 1)
        if st > 1:
            raise failure(inst, inst.prefix + "DoStep", st, t)
    for inst in seq:
        read(inst, t)


ALGORITHMS = tuple(ALGORITHM_STEPS)


# ----------------------------------------------------------------------------- recording

class Columns(list):
    """The column names a recorder is opened with, and in ``kinds`` each column's kind
    ('Real', 'Integer', 'Enumeration', 'Boolean', 'String', 'Binary' or 'Array'), so that a
    recorder can format non-Real values (:func:`cell`); a plain list means all Real."""

    def __init__(self, names=(), kinds=None):
        super().__init__(names)
        self.kinds = list(kinds) if kinds is not None else ["Real"] * len(self)


def cell(value) -> str:
    """One CSV cell as FMPy's writer (fmpy.util.write_csv) writes it: a float with ``repr``
    (full precision), an integer as digits, a Boolean as ``True``/``False``, an array as its
    values separated by spaces (``%.16g``), Binary as hex; a String as it is, quoted only when
    it holds a comma, quote or line break (FMPy does not quote, which breaks such files)."""
    if type(value) is float:
        return float.__repr__(value)
    if isinstance(value, bool):
        return "True" if value else "False"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, tuple):
        return " ".join(f"{v:.16g}" if isinstance(v, float) else str(v) for v in value)
    if isinstance(value, (bytes, bytearray)):
        return value.hex()
    text = str(value)
    if any(ch in text for ch in ',"\n\r'):
        return '"' + text.replace('"', '""') + '"'
    return text


class Recorder:
    """Where the rows go. ``open(columns)`` once, ``record(row)`` per recorded time (a tuple,
    time first), then ``close()`` (or ``abort()`` on the way out of a failed setup).
    ``rows`` is what ``Result.rows`` shows; ``budget`` the most values (rows x columns)
    it accepts before the run is refused (None: no limit)."""
    budget: Optional[float] = None

    def open(self, columns: List[str]) -> None:
        raise NotImplementedError

    def record(self, row: Tuple[float, ...]) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def abort(self) -> None:
        pass

    @property
    def rows(self) -> Sequence[Tuple[float, ...]]:
        raise NotImplementedError


class MemoryRecorder(Recorder):
    """Every row kept in a list (about 32 bytes per value)."""
    budget = 2e7          # values: ~0.7 GB

    def __init__(self):
        self._rows: List[Tuple[float, ...]] = []
        self.record = self._rows.append

    def open(self, columns):
        del self._rows[:]

    @property
    def rows(self):
        return self._rows


# ----------------------------------------------------------------------------- the run

class Interrupted(Exception):
    pass


class Signals:
    """SIGINT/SIGTERM set ``flag``, which the loop checks between steps; a second signal runs
    the registered ``cleanups`` and calls ``abort`` (leave at once), unless ``critical`` is set
    (while results are being put in place), where it is only recorded. Use as a context
    manager: the old handlers are restored on exit. Only the main thread can install them;
    elsewhere this does nothing."""

    def __init__(self, abort: Optional[Callable[[], None]] = None):
        self.flag: List[int] = []
        self.abort = abort
        self.cleanups: List[Callable[[], None]] = []
        self.critical = False
        self.old: Dict[int, object] = {}

    def _handler(self, signum, frame):
        if self.flag and not self.critical:
            for c in list(self.cleanups):
                try:
                    c()
                except Exception:  # noqa: BLE001 - leaving anyway
                    pass
            if self.abort is None:
                raise KeyboardInterrupt
            self.abort()
        self.flag.append(signum)

    def __enter__(self):
        import signal
        import threading
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self.old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc):
        import signal
        for s, h in self.old.items():
            signal.signal(s, h)
        self.old = {}
        return False


_Signals = Signals


class RealTime:
    """Real-time pacing (``cosim run --realtime [FACTOR]``; docs/hil.md).

    Step k (from t_k to t_k+1) starts no earlier than its deadline
    d_k = w0 + k*h/factor on the wall clock (``time.perf_counter``), w0 being the start
    of step 0: the loop sleeps until ``spin`` seconds before d_k, then spins. After the
    last step it waits for d_n, so a run takes (stop - start)/factor of wall time. The
    deadlines stay on this absolute grid: a late step is not skipped, the following
    ones run back to back until the loop is on time again.

    The lateness of step k is s_k - d_k, s_k the time it actually starts (k = 1..n,
    d_n being the end of the run): sleep and wake-up jitter plus any overrun of the steps
    before. A step is an *overrun* when its lateness exceeds ``tolerance`` (default
    10 % of the period h/factor). ``overrun="warn"`` counts them (and the run ends with a
    warning); ``"stop"`` ends the run at the first one with status 'failed' (the rows so
    far kept), naming the step and its lateness.

    ``clock`` and ``sleep`` (default ``time.perf_counter`` and ``time.sleep``) are the
    wall clock and the way to wait on it; the tests pass a simulated clock to check the
    schedule exactly, independently of the machine's load.
    """

    POLICIES = ("warn", "stop")

    def __init__(self, factor: float = 1.0, overrun: str = "warn", tolerance: Optional[float] = None,
                 spin: float = 2e-4, clock: Optional[Callable[[], float]] = None,
                 sleep: Optional[Callable[[float], None]] = None):
        problems = []
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not (
                math.isfinite(factor) and factor > 0):
            problems.append(f"`realtime` factor must be a positive number, got {factor!r}")
        if overrun not in self.POLICIES:
            problems.append(f"`overrun` must be one of {', '.join(self.POLICIES)}, got {overrun!r}")
        if tolerance is not None and not (isinstance(tolerance, (int, float)) and tolerance >= 0):
            problems.append(f"`overrun_tolerance` must be a number >= 0 [s], got {tolerance!r}")
        if problems:
            raise ConfigError(problems)
        self.factor, self.policy, self.tolerance, self.spin = float(factor), overrun, tolerance, spin
        self.clock, self.sleep = clock or _time.perf_counter, sleep or _time.sleep
        self.late = None
        self.overruns = 0
        self.first_overrun: Optional[Tuple[int, float]] = None

    def begin(self, n_steps: int, start: float, h: float) -> Callable[[int], None]:
        """Return wait(k), to be called before step k (and with k = n after the last)."""
        from array import array
        period = h / self.factor
        tol = self.tolerance if self.tolerance is not None else 0.1 * period
        self.period, self.tol, self.start, self.h = period, tol, start, h
        late = self.late = array("d")
        perf, sleep, spin = self.clock, self.sleep, self.spin
        w0 = [0.0]

        def wait(k: int) -> None:
            if k == 0:
                w0[0] = perf()
                return
            deadline = w0[0] + k * period
            now = perf()
            if now < deadline - spin:
                sleep(deadline - spin - now)
            while perf() < deadline:
                pass
            lateness = perf() - deadline
            late.append(lateness)
            if lateness > tol:
                self.overruns += 1
                if self.first_overrun is None:
                    self.first_overrun = (k, lateness)
                if self.policy == "stop":
                    raise StepFailure(
                        f"real-time overrun: step {k} (t={_t(start + k * h)}) started "
                        f"{lateness * 1e3:.3f} ms after its deadline (tolerance {tol * 1e3:.3f} ms, "
                        f"period {period * 1e3:.3f} ms at factor {self.factor:g})")
        return wait

    def summary(self) -> Dict[str, object]:
        """What the sidecar records under ``realtime`` (seconds)."""
        late = sorted(self.late or ())
        n = len(late)

        def pct(q):
            return late[min(n - 1, int(math.ceil(q / 100.0 * n)) - 1)] if n else None
        out = dict(factor=self.factor, overrun_policy=self.policy, overrun_tolerance_s=getattr(self, "tol", None),
                   period_s=getattr(self, "period", None), spin_s=self.spin, paced_steps=n,
                   mean_lateness_s=(sum(late) / n) if n else None, min_lateness_s=late[0] if n else None,
                   max_lateness_s=late[-1] if n else None,
                   p50_lateness_s=pct(50), p90_lateness_s=pct(90), p99_lateness_s=pct(99),
                   p999_lateness_s=pct(99.9), overruns=self.overruns,
                   overruns_per_1000_steps=(1000.0 * self.overruns / n) if n else None)
        if self.first_overrun is not None:
            k, x = self.first_overrun
            out["first_overrun"] = dict(step=k, t=self.start + k * self.h, lateness_s=x)
        return out


class CoSimulation:
    """A checked system as running FMU instances: ``with CoSimulation(...) as sim:
    sim.initialize(); sim.step(k) ...``. Leaving the block terminates the initialized
    instances, frees all of them and deletes the unzipped FMUs, on every way out."""

    def __init__(self, checked: CheckedSystem, order: Sequence[str], algorithm: str,
                 start: float, stop: float, step: float, profile: bool = False,
                 trace: Optional[Callable[[str], None]] = None):
        self.trace = trace or (lambda what: None)
        self.cs = checked
        self.order = list(order)
        self.advance = ALGORITHM_STEPS[algorithm]
        self.start, self.stop, self.h = start, stop, step
        self.profile = profile
        self.instances: Dict[str, _Instance] = {}
        self.seq: List[_Instance] = []
        self.dirs: List[str] = []
        self.keep_alive: list = []         # ctypes callbacks must outlive their instance
        self.costs: Dict[str, float] = {}
        self.steps_done = 0
        spec = checked.spec
        self.columns = Columns(["time"])
        names = [c.name for c in spec.components]
        for n in names:
            outs = recorded_outputs(checked.models[n].md)
            self.columns += [f"{n}.{v.name}" for v in outs]
            self.columns.kinds += ["Array" if is_array(v) else kind(v) for v in outs]
        self.terminated: Optional[Terminated] = None

    # -- setup
    def __enter__(self) -> "CoSimulation":
        try:
            self._instantiate()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    def _extract(self, source: str) -> str:
        import tempfile
        import zipfile
        d = tempfile.mkdtemp(prefix="cosim_fmu_")
        self.dirs.append(d)
        with zipfile.ZipFile(source) as zf:
            zf.extractall(d)          # names were checked by check_system (_zip_problems)
        return d

    def _instantiate(self) -> None:
        spec = self.cs.spec
        for c in spec.components:
            self.instances[c.name] = _Instance(c.name, self.cs.models[c.name], self._extract(c.source))
        idx = {n: i for i, n in enumerate(self.order)}
        self.seq = [self.instances[n] for n in self.order]
        self.col_inst = [self.instances[c.name] for c in spec.components]
        for inst in self.seq:
            ins, srcs = [], []
            for con in spec.connections:
                if con.end_element == inst.name:
                    src = self.instances[con.start_element]
                    ins.append(con.end_connector)
                    srcs.append((idx[src.name], src.out_index[con.start_connector], con.factor, con.offset))
            inst.wire(ins, srcs)
        for inst in self.seq:
            cb = _LOG.callbacks(inst)
            self.keep_alive.append(cb)
            self.trace(f"instantiate {inst.name}")
            inst.instantiate(cb)
            if self.profile:
                inst.time_calls()

    def initialize(self) -> None:
        """setupExperiment, enter initialization, set the values, propagate the inputs through
        direct feedthrough (as many passes as instances), exit initialization."""
        seq = self.seq
        self.trace("initialize")
        for inst in seq:
            if inst.fmi3:
                inst.call("fmi3EnterInitializationMode", False, 0.0, self.start, True, self.stop)
            else:
                inst.call("fmi2SetupExperiment", 0, 0.0, self.start, 1, self.stop)
                inst.call("fmi2EnterInitializationMode")
            for var, value in self.cs.values[inst.name].items():
                inst.set_value(inst.model.vars[var], value)
        for _ in range(len(seq)):
            for inst in seq:
                inst.exchange(seq)
                inst.read()
        for inst in seq:
            inst.call(f"{inst.prefix}ExitInitializationMode")
            inst.initialized = True
            inst.read()
        for inst in seq:
            if any(s >= 3 for s, _ in inst.logs):
                raise StepFailure(f"component {inst.name!r} logged an error: {inst.last_error()}")

    # -- stepping
    def row(self, t: float) -> Tuple[float, ...]:
        r = [t]
        for inst in self.col_inst:
            r.extend(inst.values)
        return tuple(r)

    def run(self, n_steps: int, every: int, record: Callable, progress=None,
            stop_flag: Sequence = (), pacer: Optional[RealTime] = None) -> int:
        """Step ``n_steps`` times on t_k = start + k*h, recording every ``every`` steps; return
        the steps done. Stops between steps when ``stop_flag`` becomes true (raises Interrupted).
        ``pacer``: hold each step to the wall clock (:class:`RealTime`)."""
        start, h, seq, advance = self.start, self.h, self.seq, self.advance
        pace = pacer.begin(n_steps, start, h) if pacer is not None else None
        col_inst = self.col_inst

        def row(t):
            r = [t]
            for inst in col_inst:
                r.extend(inst.values)
            return tuple(r)
        perf = _time.perf_counter
        t_next = perf() + 0.25 if progress is not None else None
        record(row(start))
        done = 0
        try:
            for k in range(n_steps):
                if stop_flag:
                    raise Interrupted
                if pace is not None:
                    pace(k)
                try:
                    advance(seq, start + k * h, h)
                except Terminated as term:
                    self._terminate(term, start + k * h, h, record, row)
                    done = k + 1
                    return done
                done = k + 1
                if done % every == 0:
                    record(row(start + done * h))
                if t_next is not None and (done & 63 == 0 or done == n_steps):
                    now = perf()
                    if now >= t_next or done == n_steps:
                        progress(start + done * h, self.stop)
                        t_next = now + 0.25
            if pace is not None:
                pace(n_steps)
        finally:
            self.steps_done = done
        return n_steps

    def _terminate(self, term: "Terminated", t: float, h: float, record, row) -> None:
        """An FMU asked to end the simulation in the step [t, t + h]: read every output once
        more and record a last row at the time it reached (its last successful time where
        it gives one inside the step, else t + h), as FMPy does; then the run ends."""
        t_end = term.t_end
        if t_end is None or not math.isfinite(t_end) or not (t < t_end <= t + h * (1 + 1e-12)):
            t_end = t + h
        term.t_end = t_end
        self.terminated = term
        for inst in self.seq:
            if inst.c is not None:
                try:
                    read(inst, t)
                except (StepFailure, Terminated):
                    pass
        record(row(t_end))

    # -- teardown
    def close(self) -> None:
        import shutil
        for inst in self.instances.values():
            if inst.initialized:
                try:
                    inst.fmu._functions[f"{inst.prefix}Terminate"](inst.c)
                except Exception:  # noqa: BLE001 - best effort on the way out
                    pass
                inst.initialized = False
        for inst in self.instances.values():
            if inst.c is not None:
                try:
                    inst.fmu.freeInstance()
                except Exception:  # noqa: BLE001
                    pass
                inst.c = None
            _LOG.release(inst)
        self.costs = {n: i.cost for n, i in self.instances.items()}
        self.instances.clear()
        for d in self.dirs:
            shutil.rmtree(d, ignore_errors=True)
        self.dirs = []

    def remove_files(self) -> None:
        """For a hard abort: delete the unzipped FMUs without calling into them."""
        import shutil
        for d in self.dirs:
            shutil.rmtree(d, ignore_errors=True)


def _resolve_settings(spec: SystemSpec, start, stop, step, algorithm, output_interval):
    problems = []
    start = start if start is not None else (spec.start_time if spec.start_time is not None else 0.0)
    stop = stop if stop is not None else spec.stop_time
    step = step if step is not None else spec.step_size
    algorithm = algorithm or spec.algorithm or "gauss-seidel"
    if stop is None:
        problems.append("no stop time: give one, or set DefaultExperiment stopTime in the .ssd")
    if step is None:
        problems.append("no communication step size: give one, or set the "
                        f"{ANNOTATION_TYPE} annotation's stepSize in the .ssd")
    for name, v in (("start", start), ("stop", stop), ("step", step), ("output_interval", output_interval)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
            problems.append(f"`{name}` must be a finite number, got {v!r}")
    if problems:
        raise ConfigError(problems)
    if not step > 0:
        problems.append(f"`step` must be positive, got {step!r}")
    if not stop > start:
        problems.append(f"`stop` must be greater than `start`, got stop={stop!r} <= start={start!r}")
    if algorithm not in ALGORITHM_STEPS:
        problems.append(f"`algorithm` must be one of {', '.join(ALGORITHM_STEPS)}, got {algorithm!r}")
    every = 1
    if output_interval is not None:
        if not output_interval > 0:
            problems.append(f"`output_interval` must be positive, got {output_interval!r}")
        elif step and step > 0:
            every = int(round(output_interval / step))
            if every < 1 or abs(every * step - output_interval) > 1e-9 * max(1.0, output_interval):
                problems.append(f"`output_interval` ({output_interval!r}) must be a whole multiple "
                                f"of `step` ({step!r})")
    if problems:
        raise ConfigError(problems)
    n_steps = int(round((stop - start) / step))
    if n_steps < 1 or abs(n_steps * step - (stop - start)) > 1e-9 * max(1.0, abs(stop - start)):
        raise ConfigError([f"(stop - start) = {stop - start!r} is not a whole number of steps of {step!r}"])
    if every > n_steps:
        raise ConfigError([f"`output_interval` ({output_interval!r}) is longer than the run "
                           f"({stop - start!r} s): only the start would be recorded"])
    return float(start), float(stop), float(step), algorithm, every, n_steps


def _record_filter(columns: List[str], patterns: Optional[Sequence[str]]):
    """(recorded columns, row -> recorded row or None for all) for ``record`` globs."""
    kinds = getattr(columns, "kinds", None) or ["Real"] * len(columns)
    if patterns is None:
        return Columns(columns, kinds), None
    import fnmatch
    import operator
    pats = [p.strip() for p in patterns if p.strip()]
    if not pats:
        raise ConfigError(["`record` names no variable: give glob patterns such as 'plant.*'"])
    unmatched = [p for p in pats if not any(fnmatch.fnmatchcase(c, p) for c in columns)]
    if unmatched:
        raise ConfigError([f"`record` pattern {p!r} matches no output (outputs: "
                           f"{', '.join(columns[1:6])}{', ...' if len(columns) > 6 else ''})" for p in unmatched])
    keep = [0] + [i for i, c in enumerate(columns) if i and any(fnmatch.fnmatchcase(c, p) for p in pats)]
    if len(keep) == 1:
        return Columns(["time"], kinds[:1]), lambda row: (row[0],)
    return Columns([columns[i] for i in keep], [kinds[i] for i in keep]), operator.itemgetter(*keep)


def simulate(spec: SystemSpec, *, start: Optional[float] = None, stop: Optional[float] = None,
             step: Optional[float] = None, algorithm: Optional[str] = None,
             output_interval: Optional[float] = None, overrides: Optional[Mapping[str, object]] = None,
             allow_unconnected: bool = False, order: Optional[Sequence[str]] = None,
             progress: Optional[Callable[[float, float], None]] = None,
             profile: bool = False, recorder: Optional[Recorder] = None,
             max_values: Optional[float] = -1, handle_signals: Union[bool, "Signals"] = False,
             on_abort: Optional[Callable[[], None]] = None,
             record: Optional[Sequence[str]] = None, realtime: Optional[float] = None,
             overrun: str = "warn", overrun_tolerance: Optional[float] = None) -> Result:
    """Check and run ``spec``.

    Misuse raises ConfigError (nothing is run). An FMU failing mid-run returns a Result with
    ``status='failed'``, a message naming the FMU and time, and the rows so far; one that
    fails at instantiation or initialization returns ``status='failed'`` with
    ``failed_in`` set and no rows.

    ``recorder``: where rows go (default: in memory; ``cosim.results.CsvRecorder`` streams
    to a CSV). ``max_values``: refuse runs that would record more values (rows x columns);
    -1 = the recorder's budget, None = no limit. ``progress(t, stop)`` is called about every
    0.25 s. ``profile``: ``Result.step_cost`` holds each FMU's own time per step (timers
    around its FMI calls; the loop is the same). ``handle_signals``: SIGINT/SIGTERM stop the
    run between steps and return ``status='interrupted'`` with the rows so far; a second
    signal deletes the unzipped FMUs and the recorder's temporary file and calls ``on_abort``
    (default: raise KeyboardInterrupt). A ``Signals`` object may be passed instead, which the
    caller has entered (and can keep entered while it writes the results).
    ``record``: glob patterns (``plant.*``, ``controller.U_eq``): only the output columns matching
    one are recorded (``time`` always); a pattern that matches nothing is a ConfigError.
    ``realtime``: a factor (1 = real time, 0.5 = half speed) to hold each step to the wall
    clock; ``overrun`` ('warn' or 'stop') and ``overrun_tolerance`` [s]: see :class:`RealTime`;
    the achieved timing is in ``Result.realtime``.
    """
    pacer = RealTime(realtime, overrun, overrun_tolerance) if realtime is not None else None
    start, stop, step, algorithm, every, n_steps = _resolve_settings(
        spec, start, stop, step, algorithm, output_interval)
    cs = check_system(spec, overrides, allow_unconnected)
    order_names = stepping_order(cs, order or spec.order)
    names = [c.name for c in spec.components]
    recorder = recorder if recorder is not None else MemoryRecorder()

    settings = dict(system=os.path.abspath(spec.path), start=start, stop=stop, step=step,
                    algorithm=algorithm, output_interval=step * every, order=order_names,
                    overrides={k: v for k, v in (overrides or {}).items()},
                    allow_unconnected=allow_unconnected)
    if pacer is not None:
        settings.update(realtime=pacer.factor, overrun=pacer.policy, overrun_tolerance=overrun_tolerance)
    components = {c.name: dict(source=c.source, sha256=_sha256(c.source),
                               modelIdentifier=cs.models[c.name].md.coSimulation.modelIdentifier,
                               generationTool=cs.models[c.name].md.generationTool,
                               values={k: v for k, v in cs.values[c.name].items()})
                  for c in spec.components}

    sim = CoSimulation(cs, order_names, algorithm, start, stop, step, profile=profile)
    columns, pick = _record_filter(sim.columns, record)
    if record is not None:
        settings["record"] = list(record)
    budget = recorder.budget if max_values == -1 else max_values
    n_rows = n_steps // every + 1
    if budget is not None and budget > 0 and n_rows * len(columns) > budget:
        raise ConfigError([f"the run would record {n_rows} rows x {len(columns)} values = "
                           f"{n_rows * len(columns):.3g} values, more than the budget of {budget:.3g} "
                           f"for {type(recorder).__name__}; record less often (output_interval) or "
                           "raise the budget (max_values, --max-values; 0 = no limit)"])

    t_wall0 = _time.perf_counter()
    loop_time = 0.0
    status, message, failed_in = "ok", "", ""
    steps_done = 0
    sim.steps_done = 0

    own = handle_signals is True
    signals = Signals(on_abort) if own else (handle_signals or None)
    if signals is not None:
        signals.cleanups += [sim.remove_files, recorder.abort]
    phase = "instantiation"
    recorder.open(columns)
    rec = recorder.record
    if pick is not None:
        def rec(row, _r=rec, _pick=pick):
            _r(_pick(row))
    try:
        if own:
            signals.__enter__()
        with sim:
            phase = "initialization"
            sim.initialize()
            phase = "step"
            t_loop0 = _time.perf_counter()
            steps_done = sim.run(n_steps, every, rec, progress,
                                 signals.flag if signals is not None else (), pacer=pacer)
            loop_time = _time.perf_counter() - t_loop0
    except StepFailure as exc:
        status, message, failed_in = "failed", str(exc), phase
        if phase != "step":
            message = f"{phase} failed: {message}"
        steps_done = sim.steps_done
    except OSError as exc:    # the recorder could not write, even to a fallback file
        status, failed_in = "failed", "output"
        message = f"cannot write the results: {exc}"
        steps_done = sim.steps_done
    except Interrupted:
        status, failed_in = "interrupted", phase
        steps_done = sim.steps_done
        message = f"interrupted at t={_t(start + steps_done * step)} after {steps_done} steps"
    except BaseException:
        recorder.abort()
        raise
    finally:
        if signals is not None:
            for c in (sim.remove_files, recorder.abort):
                if c in signals.cleanups:
                    signals.cleanups.remove(c)
        if own:
            signals.__exit__(None, None, None)
    try:
        recorder.close()
    except OSError as exc:   # a streaming recorder could not write (and had no fallback)
        status, failed_in = "failed", "output"
        message = f"cannot write the results: {exc}"
    wall = _time.perf_counter() - t_wall0
    terminated = {}
    if sim.terminated is not None and status == "ok":
        terminated = {"component": sim.terminated.component, "time": sim.terminated.t_end}
        message = str(sim.terminated)
    result = Result(columns, recorder.rows, status, message, settings, components, cs.warnings,
                    wall, steps_done, failed_in=failed_in, loop_time=loop_time, terminated=terminated)
    if pacer is not None:
        result.realtime = pacer.summary()
        if pacer.overruns and pacer.policy == "warn":
            k, x = pacer.first_overrun
            result.warnings.append(
                f"real time: {pacer.overruns} of {len(pacer.late)} steps overran (started more than "
                f"{pacer.tol * 1e3:.3g} ms late); the first at step {k} (t={_t(start + k * step)}), "
                f"{x * 1e3:.3f} ms late; max lateness {max(pacer.late) * 1e3:.3f} ms")
    if profile and steps_done:
        result.step_cost = {n: sim.costs.get(n, 0.0) / steps_done for n in names}
    return result


# ----------------------------------------------------------------------------- trial in a child

def probe(spec: SystemSpec, overrides: Optional[Mapping[str, object]] = None,
          allow_unconnected: bool = False, timeout: float = 120.0) -> List[str]:
    """Instantiate and initialize every FMU of ``spec`` once, in a child process (an FMU can
    crash the process that loads it: a pythonfmu FMU without its slave module does), and
    return the problems found ([] if none). Everything the child unzips goes into a folder
    that is deleted afterwards, also when the child crashes."""
    import json
    import shutil
    import subprocess
    import sys
    import tempfile
    from dataclasses import asdict
    tmp = tempfile.mkdtemp(prefix="cosim_probe_")
    try:
        arg = json.dumps({"spec": asdict(spec), "overrides": dict(overrides or {}),
                          "allow_unconnected": allow_unconnected})
        env = dict(os.environ, TMPDIR=tmp, TEMP=tmp, TMP=tmp)
        try:
            p = subprocess.run([sys.executable, "-c", "import cosim.master as m; m._probe_child()"],
                               input=arg, capture_output=True, text=True, env=env, timeout=timeout)
        except subprocess.TimeoutExpired:
            return [f"instantiating and initializing the FMUs took longer than {timeout:g} s"]
        lines = [line for line in p.stdout.splitlines() if line.strip()]
        if p.returncode == 0:
            return [line[len("problem "):] for line in lines if line.startswith("problem ")]
        stage = next((line for line in reversed(lines) if line.startswith("stage ")), "stage start")[6:]
        how = (f"signal {-p.returncode}" if p.returncode < 0 else f"exit code {p.returncode}")
        err = [line for line in p.stderr.strip().splitlines() if line.strip()]
        return [f"the FMUs crashed the process loading them ({how}) in {stage}"
                + (f": {err[-1]}" if err else "")]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _probe_child() -> None:
    import json
    import sys
    from .ssp import ComponentSpec, ConnectionSpec
    a = json.loads(sys.stdin.read())
    d = a["spec"]
    spec = SystemSpec(**{**d, "components": [ComponentSpec(**c) for c in d["components"]],
                         "connections": [ConnectionSpec(**c) for c in d["connections"]]})

    def trace(what):
        sys.stdout.write(f"stage {what}\n")
        sys.stdout.flush()
    try:
        cs = check_system(spec, a["overrides"], a["allow_unconnected"])
        start = spec.start_time or 0.0
        sim = CoSimulation(cs, stepping_order(cs, spec.order), "gauss-seidel", start,
                           spec.stop_time if spec.stop_time and spec.stop_time > start else start + 1.0,
                           spec.step_size or 1e-3, trace=trace)
        with sim:
            sim.initialize()
    except ConfigError as exc:
        for p in exc.problems:
            print(f"problem {p}")
    except StepFailure as exc:
        print(f"problem {exc}")
    sys.stdout.flush()
    sys.stderr.flush()
    # leave without finalizing the interpreter: pythonfmu 0.7.0's binary can read freed memory
    # there (docs/reliability.md); the instances are already freed and nothing is left to write
    os._exit(0)
