"""FMI variable types, for both FMI versions: a declared type -> its *kind* (what can be
connected to what: Float32 and Float64 are both Real, the integer widths all Integer), the
raw getter/setter with its ctypes element type, array sizes, and conversions between C and
Python values. FMI 2 getters take (c, vr*, nvr, values*), FMI 3 getters
(c, vr*, nvr, values*, nValues)."""
from __future__ import annotations

import ctypes
from typing import Mapping

KINDS = {"Real": "Real", "Float64": "Real", "Float32": "Real",
         "Integer": "Integer", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
         "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer",
         "UInt64": "Integer", "Enumeration": "Enumeration", "Boolean": "Boolean",
         "String": "String", "Binary": "Binary", "Clock": "Clock"}


def kind(var_or_type) -> str:
    """'Real', 'Integer', 'Enumeration', 'Boolean', 'String', 'Binary' or 'Clock': the kind of a
    model variable, or of a declared type name ("Float64"); an unknown name is its own kind."""
    type_ = var_or_type if isinstance(var_or_type, str) else var_or_type.type
    return KINDS.get(type_, type_)


def kind_of_type(type_: str) -> str:
    """Deprecated: :func:`kind` takes a type name too."""
    import warnings
    warnings.warn("cosim: kind_of_type(t) is deprecated, use kind(t)", DeprecationWarning, stacklevel=2)
    return kind(type_)


def is_fmi3(md) -> bool:
    return str(md.fmiVersion).startswith("3")


def accessor(fmi3: bool, type_: str):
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


def to_python(type_: str, raw, binary_size: int = 0):
    """A value read from C as Python: float, bool, str, bytes or int."""
    if type_ in ("Real", "Float64", "Float32"):
        return float(raw)
    if type_ == "Boolean":
        return bool(raw)
    if type_ == "String":
        return raw.decode("utf-8", "replace") if raw is not None else ""
    if type_ == "Binary":
        return bytes(ctypes.cast(raw, ctypes.POINTER(ctypes.c_uint8 * binary_size)).contents) if raw else b""
    return int(raw)


def to_c(type_: str, value):
    """A Python value as the ctypes array element of ``type_`` takes it."""
    if type_ == "String":
        return str(value).encode("utf-8")
    if type_ == "Boolean":
        return bool(value)
    if type_ in ("Real", "Float64", "Float32"):
        return float(value)
    return int(value)


def recorded_outputs(md) -> list:
    """The outputs that are recorded: every output of any type, in the model's order,
    except clocks (FMI 3 clocks tick, they carry no value to sample)."""
    return [v for v in md.modelVariables if v.causality == "output" and kind(v) != "Clock"]


def continuous_states(md) -> list:
    """The continuous state variables (those a ModelStructure derivative differentiates)."""
    out = []
    for u in getattr(md, "derivatives", None) or ():
        state = getattr(u.variable, "derivative", None)
        if state is not None and state not in out:
            out.append(state)
    return out


def recorded_variables(md, name: str, patterns=None) -> tuple:
    """(variables recorded for the instance ``name``, note): its outputs (not clocks), then the
    other variables (locals, states, parameters, derivatives) that a pattern of ``patterns``
    names, in the model's order. A pattern is an exact ``name.variable`` or a glob; a pattern
    that matches one of the instance's outputs stays with its outputs (``plant.*`` records the
    plant's outputs), one that matches none of them is matched against its other
    variables (``plant.D``, ``plant.der(*)``). An FMU without outputs records its continuous
    states (``note`` says so)."""
    import fnmatch
    outs = recorded_outputs(md)
    note = ""
    extra = []
    if patterns:
        seen = {v.name for v in outs}

        def hit(v, p):
            full = f"{name}.{v.name}"
            return full == p or fnmatch.fnmatchcase(full, p)
        beyond = [p for p in patterns if not any(hit(v, p) for v in outs)]
        for v in md.modelVariables:
            if v.name not in seen and kind(v) not in ("Clock", "Binary") and any(hit(v, p) for p in beyond):
                extra.append(v)
    if not outs and not extra:
        states = continuous_states(md)
        if states:
            extra = states
            note = (f"component {name!r} has no outputs: its continuous state{'s' if len(states) > 1 else ''} "
                    + ", ".join(v.name for v in states) + " recorded")
    return outs + extra, note


def settable_instantiated(v) -> bool:
    """May ``v`` be set before initialization mode (after Instantiate)? fmpy.simulation's rule,
    FMI 2.0.4 p. 111 (state "Instantiated"): inputs, and non-constant variables with
    ``initial`` exact or approx. FMI 3.0 has the same rule for state "Instantiated"."""
    return v.causality == "input" or (v.variability != "constant" and v.initial in ("approx", "exact"))


def settable_init(v) -> bool:
    """May ``v`` be set in initialization mode? Inputs, tunable non-parameters, and
    non-constant variables with ``initial`` exact (FMI 2.0.4 p. 111)."""
    return (v.causality == "input" or (v.causality != "parameter" and v.variability == "tunable")
            or (v.variability != "constant" and v.initial == "exact"))
