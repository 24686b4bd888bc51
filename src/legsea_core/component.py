"""What a component declaration is, and the one flattening rule (layer 1, standard library only).

A :class:`Component` says everything the layers above need to know about one
model, once: its named inputs and outputs with units and descriptions, its
parameter groups (frozen dataclasses whose fields carry ``_meta`` metadata:
unit, description, variability, the "derived" rule), its feedthrough (which
outputs depend directly on which inputs) and its functions (constants, initial
state, evaluate, step, latch). From it are derived: the FMU slaves' variables
(legsea_fmi.ComponentSlave), the system files' connectors and wiring
(legsea_tools.ssd), the in-process loop's wiring (closed_loop), the C plant's
header (legsea_tools.native) and the plots' axis labels (legsea_tools.analysis).
The declarations themselves are in :mod:`legsea_core.components` (and the bridge's in :mod:`legsea_core.bridge`).

The flattening rule (:func:`flatten`) maps dataclass fields to scalar FMU variables:

- a float field ``k`` -> ``k``; an int field -> an Integer parameter (FMI 2 Integer, FMI 3
  Int32; ``port``); a str field -> a String parameter of that name;
- a 2x2 matrix ``Am`` -> ``Am11 Am12 Am21 Am22`` ("element (i,j)"); a symmetric one
  (metadata ``symmetric``) only the upper triangle ``P11 P12 P22``;
- a vector ``Bm`` -> ``Bm_1 Bm_2`` ("element i"); metadata ``sep`` changes the
  separator (the Fourier coefficients ``a1 .. a4``); ``unit`` may be a tuple, one unit
  per element (``xm0``: rad, rad/s);
- a nested dataclass ``nominal`` -> ``nominal.m``, ``nominal.D``, ... with the
  description prefixed;
- a field whose default is ``None`` ("derived", e.g. ``alpha``, ``P``) has start value
  NaN: NaN means "derive it" (core: ``None``); any number, 0 included, is used as given.

Variability is ``tunable`` unless the metadata says ``fixed``.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

from .errors import ParameterError

Path = Tuple[Any, ...]


@dataclass(frozen=True)
class Signal:
    """A named input or output with its unit and description."""
    name: str
    unit: str
    description: str


@dataclass(frozen=True)
class Variable:
    """One scalar variable of a flattened parameter group.

    ``path`` locates it in the dataclass: field names and element indices,
    e.g. ``("gamma_x", 0, 1)`` or ``("nominal", "alpha")``.
    """
    name: str
    kind: str            # "Real", "Integer" or "String"
    unit: str
    description: str
    start: Any
    variability: str     # "tunable" or "fixed"
    path: Path


def _shape(f, default) -> Tuple[int, ...]:
    if "shape" in f.metadata:
        return tuple(f.metadata["shape"])
    if isinstance(default, tuple) and default and isinstance(default[0], tuple):
        return (len(default), len(default[0]))
    if isinstance(default, tuple):
        return (len(default),)
    return ()


def _field_default(f):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()                     # type: ignore[misc]
    raise ParameterError(f"field {f.name!r} has no default; a declared parameter needs one")


def flatten(cls, prefix: str = "", description_prefix: str = "") -> List[Variable]:
    """The scalar variables of dataclass ``cls`` by the one rule (module docstring), in field order."""
    out: List[Variable] = []
    for f in dataclasses.fields(cls):
        default = _field_default(f)
        meta = f.metadata
        desc = description_prefix + meta.get("description", f.name)
        var = meta.get("variability", "tunable")
        derived = meta.get("derived")
        note = f"; NaN -> {derived} (docs/model.md)" if derived is not None else ""
        if dataclasses.is_dataclass(default):
            for v in flatten(type(default), prefix + f.name + ".", description_prefix + meta.get("prefix", "")):
                out.append(dataclasses.replace(v, path=(f.name,) + v.path))
            continue
        if isinstance(default, str):
            out.append(Variable(prefix + f.name, "String", "", desc, default, meta.get("variability", "fixed"),
                                (f.name,)))
            continue
        if isinstance(default, int) and not isinstance(default, bool):
            out.append(Variable(prefix + f.name, "Integer", "", desc, int(default), var, (f.name,)))
            continue
        shape = _shape(f, default)
        unit = meta.get("unit", "")

        def element_unit(i):
            return unit[i] if isinstance(unit, tuple) else unit

        if shape == ():
            start = math.nan if default is None else float(default)
            out.append(Variable(prefix + f.name, "Real", unit, desc + note, start, var, (f.name,)))
        elif len(shape) == 1:
            sep = meta.get("sep", "_")
            for i in range(shape[0]):
                start = math.nan if default is None else float(default[i])
                out.append(Variable(f"{prefix}{f.name}{sep}{i + 1}", "Real", element_unit(i),
                                    f"{desc}, element {i + 1}{note}", start, var, (f.name, i)))
        else:
            for i in range(shape[0]):
                for j in range(shape[1]):
                    if meta.get("symmetric") and j < i:
                        continue
                    start = math.nan if default is None else float(default[i][j])
                    out.append(Variable(f"{prefix}{f.name}{i + 1}{j + 1}", "Real", unit,
                                        f"{desc}, element ({i + 1},{j + 1}){note}", start, var, (f.name, i, j)))
    return out


def _is_nan(v) -> bool:
    return isinstance(v, float) and math.isnan(v)


def assemble(cls, values: Mapping[Path, Any], prefix: str = ""):
    """The validated ``cls`` instance from flattened values (the inverse of :func:`flatten`).

    A derived field is ``None`` when all its elements are NaN; some NaN and some
    numbers is an error naming the field.
    """
    kwargs: Dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        default = _field_default(f)
        name = f.name
        if dataclasses.is_dataclass(default):
            sub = {p[1:]: v for p, v in values.items() if p[0] == name}
            kwargs[name] = assemble(type(default), sub, prefix + name + ".")
            continue
        if isinstance(default, str):
            kwargs[name] = values[(name,)]
            continue
        shape = _shape(f, default)
        if shape == ():
            v = values[(name,)]
            kwargs[name] = None if (default is None and _is_nan(v)) else v
            continue
        if len(shape) == 1:
            items = [values[(name, i)] for i in range(shape[0])]
            flat = items
            value: Any = tuple(items)
        else:
            sym = f.metadata.get("symmetric")
            value = tuple(tuple(values[(name, min(i, j), max(i, j)) if sym else (name, i, j)]
                                for j in range(shape[1])) for i in range(shape[0]))
            flat = [x for row in value for x in row]
        if default is None:
            nans = [_is_nan(x) for x in flat]
            if all(nans):
                value = None
            elif any(nans):
                raise ParameterError(f"`{prefix}{name}`: set all of its elements, or none (NaN = derived); "
                                     f"got {value!r}")
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        if not prefix:
            raise
        # a nested group's check names its own field (`k`): name it as the FMU does (`nominal.k`)
        import re
        raise ParameterError(re.sub(r"`([A-Za-z_][\w.]*)`", lambda m: f"`{prefix}{m.group(1)}`",
                                    str(exc), count=1)) from None


def values_of(params, variables: Sequence[Variable]) -> Dict[Path, Any]:
    """The flattened values of a dataclass instance (NaN for a derived field left at None)."""
    out: Dict[Path, Any] = {}
    for v in variables:
        obj: Any = params
        for i, key in enumerate(v.path):
            if obj is None:
                break
            obj = getattr(obj, key) if isinstance(key, str) else obj[key]
        if obj is None:
            obj = math.nan
        elif v.kind == "Real":
            obj = float(obj)
        elif v.kind == "Integer":
            obj = int(obj)
        out[v.path] = obj
    return out


@dataclass(frozen=True)
class ParameterGroup:
    """A dataclass of parameters, its FMU name prefix and its description prefix."""
    cls: type
    prefix: str = ""
    description_prefix: str = ""

    def variables(self) -> List[Variable]:
        return flatten(self.cls, self.prefix, self.description_prefix)


def _no_interval(state) -> float:
    return 0.0


@dataclass(frozen=True)
class Component:
    """One component, declared once. The contract of the functions:

    - ``constants(*groups) -> k``: validate (raise :class:`ParameterError`) and resolve the
      parameter groups, given as instances in the order of ``parameters``;
    - ``initial_state(k, t0) -> state``: a fresh state (a JSON-serializable value: floats,
      lists of floats);
    - ``evaluate(k, state, u, h) -> (y, aux)``: ``y`` the outputs in the order of
      ``outputs`` at the current state and inputs ``u`` (in the order of ``inputs``);
      ``h`` the sample interval (``sample_interval(state)`` when outputs are served,
      the step size before a step); ``aux`` what ``step`` may reuse;
    - ``step(k, state, u, t, h, aux) -> state``: the state at ``t + h`` with ``u`` held;
      ``aux`` is ``evaluate(k, state, u, h)[1]`` when ``step_uses_evaluation`` (else
      ``None``); raise :class:`StepRejected` with a message to refuse the step;
    - ``latch(state, u_previous) -> state`` (optional): called once per sample, before
      the first input of a new sample is set, with the inputs of the previous one;
    - ``check_experiment(k, start, stop) -> None`` (optional): called when initialization
      ends, with the experiment's start and stop time (``stop`` None when the host gave
      none); raise :class:`ParameterError` to refuse an experiment the component cannot
      run (a table too short for it, an internal step count beyond a limit);
    - ``directional(k, state, u, h, du) -> dy`` (optional): the outputs' partial derivatives
      with respect to the inputs along ``du`` (one value per input, in the order of ``inputs``),
      ``dy`` one value per output, at the point ``evaluate(k, state, u, h)`` serves the outputs
      from (``h`` = ``sample_interval(state)``): what the FMU's GetDirectionalDerivative gives.
      None: the component provides no derivatives (its FMU answers that call with an error and
      its modelDescription does not declare them).

    Pure functions: they never keep state of their own, so the FMU state is ``state``.
    """
    name: str
    description: str
    parameters: Tuple[ParameterGroup, ...]
    inputs: Tuple[Signal, ...]
    outputs: Tuple[Signal, ...]
    feedthrough: Mapping[str, Tuple[str, ...]]
    constants: Callable
    initial_state: Callable
    evaluate: Callable
    step: Callable
    latch: Optional[Callable] = None
    step_uses_evaluation: bool = False
    sample_interval: Callable = _no_interval
    check_experiment: Optional[Callable] = None
    # which inputs each output depends on during initialization (the knowns of FMI's
    # InitialUnknowns besides the parameters); None: unknown, every input (FMI's default)
    initial_feedthrough: Optional[Mapping[str, Tuple[str, ...]]] = None
    # the outputs' derivatives with respect to the inputs (see above); None: not provided
    directional: Optional[Callable] = None

    def __post_init__(self):
        ins, outs = self.input_names(), self.output_names()
        for o, deps in self.feedthrough.items():
            if o not in outs:
                raise ParameterError(f"{self.name}: feedthrough names unknown output {o!r}")
            bad = [d for d in deps if d not in ins]
            if bad:
                raise ParameterError(f"{self.name}: feedthrough of {o!r} names unknown input(s) {bad}")

    def input_names(self) -> Tuple[str, ...]:
        return tuple(s.name for s in self.inputs)

    def output_names(self) -> Tuple[str, ...]:
        return tuple(s.name for s in self.outputs)

    def variables(self) -> List[Variable]:
        """Every parameter as a scalar variable, group after group."""
        out: List[Variable] = []
        for gi, g in enumerate(self.parameters):
            out += [dataclasses.replace(v, path=(gi,) + v.path) for v in g.variables()]
        return out

    def groups_from(self, values: Mapping[Path, Any]) -> List[Any]:
        """The parameter group instances from flattened values keyed by ``(group index,) + path``."""
        return [assemble(g.cls, {p[1:]: v for p, v in values.items() if p[0] == gi})
                for gi, g in enumerate(self.parameters)]

    def signal(self, name: str) -> Signal:
        for s in self.inputs + self.outputs:
            if s.name == name:
                return s
        raise KeyError(f"{self.name} has no signal {name!r}")


class StepRejected(Exception):
    """Raised by a component's ``step`` to refuse a step; the message says why."""
