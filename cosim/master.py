"""Check and run a co-simulation of FMI 2.0 co-simulation FMUs with fmpy.

Algorithms (docs/cosim.md), on the integer grid t_k = start + k*step:

- ``gauss-seidel`` (default): FMUs step one after another in an order derived
  from the connections (upstream first; inside a feedback loop, an FMU whose
  outputs do not depend directly on its inputs goes first). Each FMU gets its
  inputs from the latest outputs, i.e. from FMUs already stepped to t_k+1.
- ``jacobi``: every FMU gets the outputs at t_k, then all step. A direct
  feedthrough in a loop thereby lags one communication step.

Before the first step the inputs are propagated through the system during
initialization mode, so that outputs with direct feedthrough are consistent
at the start time. Only Real signals are connected; parameters and input
start values of any FMI type can be set.
"""
from __future__ import annotations

import ctypes
import hashlib
import math
import os
import time as _time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

from .errors import ConfigError
from .ssp import ComponentSpec, ConnectionSpec, SystemSpec

ALGORITHMS = ("gauss-seidel", "jacobi")
STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]

# fmpy's C logger proxy (which formats the printf-style messages) keeps a single
# callback per process, so one logger routes every message by its instance name.
_ACTIVE: Dict[str, "_Instance"] = {}
_LOGGER_CB = None


def _route_log(env, instance_name, status, category, message) -> None:
    name = instance_name.decode("utf-8", "replace") if instance_name else ""
    inst = _ACTIVE.get(name)
    if inst is not None:
        inst.logger(env, instance_name, status, category, message)


def _callbacks():
    global _LOGGER_CB
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    if _LOGGER_CB is None:
        _LOGGER_CB = fmi2CallbackLoggerTYPE(_route_log)
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER_CB
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(ctypes.byref(cb))
    except Exception:
        pass
    return cb


def _t(t: float) -> str:
    # a grid time for messages: 0.3, not 0.30000000000000004
    return repr(round(t, 12))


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
    try:
        md = read_model_description(comp.source)
    except Exception as exc:  # fmpy raises plain exceptions for unreadable files
        problems.append(f"component {comp.name!r}: cannot read the modelDescription of "
                        f"{comp.source!r}: {exc}")
        return None
    if md.fmiVersion != "2.0":
        problems.append(f"component {comp.name!r}: FMI version {md.fmiVersion!r}, expected '2.0'")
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


def _convert(var, value, where: str, problems: List[str]):
    t = var.type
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
            elif v.type != "Real":
                problems.append(f"{where}: {elem}.{conn} is {v.type}; only Real signals can be connected")
                ok = False
        if ok:
            key = (con.end_element, con.end_connector)
            if key in driven:
                problems.append(f"input {key[0]}.{key[1]} is driven twice: by {driven[key]} and by {con}")
            else:
                driven[key] = con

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
            if v.causality == "input" and (inst, v.name) not in driven and v.name not in values[inst]:
                msg = f"input {inst}.{v.name} is not connected and has no value"
                if allow_unconnected:
                    warnings.append(msg + f"; it keeps its start value {v.start!r}")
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

@dataclass
class Result:
    """Outcome of a run: the recorded rows, status and everything needed to reproduce it."""
    columns: List[str]
    rows: List[Tuple[float, ...]]
    status: str                 # 'ok' or 'failed'
    message: str
    settings: Dict[str, object]
    components: Dict[str, Dict[str, object]]
    warnings: List[str]
    wall_time: float
    steps: int
    step_cost: Dict[str, float] = field(default_factory=dict)  # seconds per step per FMU (if profiled)

    @property
    def df(self):
        import pandas as pd
        return pd.DataFrame(self.rows, columns=self.columns)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class _Instance:
    def __init__(self, name: str, model: _Model, unzipdir: str):
        from fmpy.fmi2 import FMU2Slave
        self.name = name
        self.model = model
        md = model.md
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.logs: List[Tuple[int, str]] = []
        self.outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.out_index = {v.name: i for i, v in enumerate(self.outputs)}
        self.n_out = len(self.outputs)
        self.out_vr = (ctypes.c_uint * max(1, self.n_out))(*[v.valueReference for v in self.outputs])
        self.out_vals = (ctypes.c_double * max(1, self.n_out))()
        self.values = [0.0] * self.n_out
        self.inputs: List[Tuple[int, int, float, float]] = []   # (src instance, src output, factor, offset)
        self.in_vr = None
        self.in_vals = None
        self.n_in = 0
        self.initialized = False

    def logger(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        self.logs.append((int(status), text))
        if len(self.logs) > 200:
            del self.logs[:100]

    def last_error(self) -> str:
        for status, text in reversed(self.logs):
            if status >= 2:
                return text
        return ""

    def wire(self, in_names: List[str], sources: List[Tuple[int, int, float, float]]):
        self.n_in = len(in_names)
        vrs = [self.model.vars[n].valueReference for n in in_names]
        self.in_vr = (ctypes.c_uint * max(1, self.n_in))(*vrs)
        self.in_vals = (ctypes.c_double * max(1, self.n_in))()
        self.inputs = sources

    def bind(self):
        f = self.fmu._functions
        self.c = self.fmu.component
        self.do_step = f["fmi2DoStep"]
        self.get_real = f["fmi2GetReal"]
        self.set_real = f["fmi2SetReal"]


def _set_value(inst: _Instance, var, value) -> None:
    vr = [var.valueReference]
    if var.type == "Real":
        inst.fmu.setReal(vr, [value])
    elif var.type in ("Integer", "Enumeration"):
        inst.fmu.setInteger(vr, [value])
    elif var.type == "Boolean":
        inst.fmu.setBoolean(vr, [value])
    else:
        inst.fmu.setString(vr, [value])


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
                        "org.legsea.cosim annotation's stepSize in the .ssd")
    for name, v in (("start", start), ("stop", stop), ("step", step), ("output_interval", output_interval)):
        if v is not None and (not isinstance(v, (int, float)) or not math.isfinite(v)):
            problems.append(f"`{name}` must be a finite number, got {v!r}")
    if problems:
        raise ConfigError(problems)
    if not step > 0:
        problems.append(f"`step` must be positive, got {step!r}")
    if not stop > start:
        problems.append(f"`stop` must be greater than `start`, got stop={stop!r} <= start={start!r}")
    if algorithm not in ALGORITHMS:
        problems.append(f"`algorithm` must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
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
    if abs(n_steps * step - (stop - start)) > 1e-9 * max(1.0, abs(stop - start)):
        raise ConfigError([f"(stop - start) = {stop - start!r} is not a whole number of steps of {step!r}"])
    return float(start), float(stop), float(step), algorithm, every, n_steps


def simulate(spec: SystemSpec, *, start: Optional[float] = None, stop: Optional[float] = None,
             step: Optional[float] = None, algorithm: Optional[str] = None,
             output_interval: Optional[float] = None, overrides: Optional[Mapping[str, object]] = None,
             allow_unconnected: bool = False, order: Optional[Sequence[str]] = None,
             progress: Optional[Callable[[float, float], None]] = None,
             profile: bool = False) -> Result:
    """Check and run ``spec``. Misuse raises ConfigError; an FMU failing mid-run returns
    a Result with ``status='failed'``, a message naming the FMU and time, and the rows so far."""
    from fmpy import extract

    start, stop, step, algorithm, every, n_steps = _resolve_settings(
        spec, start, stop, step, algorithm, output_interval)
    cs = check_system(spec, overrides, allow_unconnected)
    order_names = stepping_order(cs, order or spec.order)
    names = [c.name for c in spec.components]

    settings = dict(system=os.path.abspath(spec.path), start=start, stop=stop, step=step,
                    algorithm=algorithm, output_interval=step * every, order=order_names,
                    overrides={k: v for k, v in (overrides or {}).items()},
                    allow_unconnected=allow_unconnected)
    components = {c.name: dict(source=c.source, sha256=_sha256(c.source),
                               modelIdentifier=cs.models[c.name].md.coSimulation.modelIdentifier,
                               generationTool=cs.models[c.name].md.generationTool,
                               values={k: v for k, v in cs.values[c.name].items()})
                  for c in spec.components}

    instances: Dict[str, _Instance] = {}
    keep_alive = []
    t_wall0 = _time.perf_counter()
    rows: List[Tuple[float, ...]] = []
    columns = ["time"]
    status, message = "ok", ""
    steps_done = 0
    cost = {n: 0.0 for n in names}
    try:
        for c in spec.components:
            inst = _Instance(c.name, cs.models[c.name], extract(c.source))
            instances[c.name] = inst
        idx = {n: i for i, n in enumerate(order_names)}
        seq = [instances[n] for n in order_names]
        for n in names:
            columns += [f"{n}.{v.name}" for v in instances[n].outputs]
        col_inst = [instances[n] for n in names]
        # wiring: inputs of each instance from (instance position in seq, output position)
        for inst in seq:
            ins, srcs = [], []
            for con in spec.connections:
                if con.end_element == inst.name:
                    src = instances[con.start_element]
                    ins.append(con.end_connector)
                    srcs.append((idx[src.name], src.out_index[con.start_connector],
                                 con.factor, con.offset))
            inst.wire(ins, srcs)

        for inst in seq:
            cb = _callbacks()
            keep_alive.append(cb)          # ctypes callbacks must outlive the instance
            _ACTIVE[inst.name] = inst
            inst.fmu.instantiate(callbacks=cb, loggingOn=True)
            inst.bind()

        def fail(inst: _Instance, what: str, t: float, st: int) -> str:
            detail = inst.last_error()
            return (f"component {inst.name!r} failed in {what} at t={_t(t)} with "
                    f"fmi2{STATUS[st].capitalize() if 0 <= st < len(STATUS) else st}"
                    + (f": {detail}" if detail else ""))

        from fmpy.fmi1 import FMICallException
        try:
            for inst in seq:
                inst.fmu.setupExperiment(startTime=start, stopTime=stop)
                inst.fmu.enterInitializationMode()
                for var, value in cs.values[inst.name].items():
                    _set_value(inst, inst.model.vars[var], value)
            # propagate through direct feedthrough (as many passes as instances)
            for _ in range(len(seq)):
                for inst in seq:
                    _exchange(seq, inst)
                    _read(inst)
            for inst in seq:
                inst.fmu.exitInitializationMode()
                inst.initialized = True
                _read(inst)
        except (FMICallException, _StepFailure) as exc:
            bad = next((i for i in seq if i.last_error()), None)
            msg = (f"initialization failed: {bad.name!r}: {bad.last_error()}" if bad
                   else f"initialization failed: {exc}")
            return Result(columns, rows, "failed", msg, settings, components, cs.warnings,
                          _time.perf_counter() - t_wall0, 0)
        for inst in seq:
            if any(s >= 3 for s, _ in inst.logs):
                msg = f"initialization failed: {inst.name!r}: {inst.last_error()}"
                return Result(columns, rows, "failed", msg, settings, components, cs.warnings,
                              _time.perf_counter() - t_wall0, 0)

        def record(t):
            row = [t]
            for inst in col_inst:
                row.extend(inst.values)
            rows.append(tuple(row))

        record(start)
        report_every = max(1, n_steps // 20)
        perf = _time.perf_counter
        gs = algorithm == "gauss-seidel"
        for k in range(n_steps):
            t = start + k * step
            if gs and not profile:
                # the hot loop: _exchange and _read written out (same calls, same checks)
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
                            raise _call_failed(inst, "fmi2SetReal", st)
                    st = inst.do_step(c, t, step, 1)
                    if st > 1:
                        raise _StepFailure(fail(inst, "fmi2DoStep", t, st))
                    if inst.n_out:
                        st = inst.get_real(c, inst.out_vr, inst.n_out, inst.out_vals)
                        if st > 1:
                            raise _call_failed(inst, "fmi2GetReal", st)
                        inst.values = inst.out_vals[:inst.n_out]
            elif gs:
                for inst in seq:
                    t0 = perf()
                    if inst.n_in:
                        _exchange(seq, inst)
                    st = inst.do_step(inst.c, t, step, 1)
                    if st > 1:
                        raise _StepFailure(fail(inst, "fmi2DoStep", t, st))
                    _read(inst)
                    cost[inst.name] += perf() - t0
            else:
                for inst in seq:
                    if inst.n_in:
                        _exchange(seq, inst)
                for inst in seq:
                    st = inst.do_step(inst.c, t, step, 1)
                    if st > 1:
                        raise _StepFailure(fail(inst, "fmi2DoStep", t, st))
                for inst in seq:
                    _read(inst)
            steps_done = k + 1
            if steps_done % every == 0:
                record(start + steps_done * step)
            if progress is not None and (steps_done % report_every == 0):
                progress(start + steps_done * step, stop)
    except _StepFailure as exc:
        status, message = "failed", str(exc)
    finally:
        for name in list(instances):
            _ACTIVE.pop(name, None)
        for inst in instances.values():
            try:
                if inst.initialized:
                    inst.fmu.terminate()
            except Exception:
                pass
            try:
                if getattr(inst.fmu, "component", None) is not None:
                    inst.fmu.freeInstance()
            except Exception:
                pass
    wall = _time.perf_counter() - t_wall0
    result = Result(columns, rows, status, message, settings, components, cs.warnings, wall, steps_done)
    if profile and steps_done:
        result.step_cost = {n: v / steps_done for n, v in cost.items()}
    return result


class _StepFailure(Exception):
    pass


def _call_failed(inst: "_Instance", function: str, st: int) -> _StepFailure:
    label = STATUS[st].capitalize() if 0 <= st < len(STATUS) else str(st)
    detail = inst.last_error()
    return _StepFailure(f"component {inst.name!r} failed in {function} with fmi2{label}"
                        + (f": {detail}" if detail else ""))


def _exchange(seq: List[_Instance], inst: _Instance) -> None:
    vals = inst.in_vals
    for j, (si, so, f, o) in enumerate(inst.inputs):
        vals[j] = f * seq[si].values[so] + o
    if inst.n_in:
        st = inst.set_real(inst.c, inst.in_vr, inst.n_in, vals)
        if st > 1:
            raise _call_failed(inst, "fmi2SetReal", st)


def _read(inst: _Instance) -> None:
    if inst.n_out:
        st = inst.get_real(inst.c, inst.out_vr, inst.n_out, inst.out_vals)
        if st > 1:
            raise _call_failed(inst, "fmi2GetReal", st)
        inst.values = inst.out_vals[:inst.n_out]
