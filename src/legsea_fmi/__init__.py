"""legsea_fmi: what the three pythonfmu slaves share (layer 2, no physics).

pythonfmu's binary finds the slave class by the literal text
``class Name(Fmi2Slave):``, so a common base class is not possible; the
:func:`slave` class decorator adds the shared behaviour instead:

- variables with units and descriptions (:func:`real`, :func:`string`);
- a complete ModelStructure (Outputs with ``dependencies``, InitialUnknowns)
  and UnitDefinitions in modelDescription.xml, so ``fmpy validate`` passes;
- lazy outputs: any ``set_*`` marks outputs stale and the next ``get_real``
  recomputes them from the current inputs, which gives correct direct
  feedthrough (the controller's U_eq follows the measurements it was given);
- a per-sample hook (``_on_new_sample``) called on the first input set after
  initialization or a step;
- FMU state get/set that includes the internal state named in
  ``_state_attrs`` (pythonfmu's default saves only registered variables);
- ``do_step`` errors become a logged fmi2Error message and ``False``
  (fmi2Discard), never a Python exception (which would be fmi2Fatal).
"""
from __future__ import annotations

import copy
import math
from typing import Callable, Dict, Optional, Sequence
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Status

__all__ = ["slave", "real", "string", "parameter", "output", "input_", "zero_is_none",
           "plant_parameters", "plant_params", "controller_inputs", "CONTROLLER_INPUTS"]


def _init_registry(sl) -> None:
    if not hasattr(sl, "_meta"):
        sl._meta = {}           # name -> {unit, kind}
        sl._getters = {}        # value reference -> getter
        sl._stale = True
        sl._sample_open = True  # inputs may be set without starting a new sample
        sl._error = None
        sl._params_changed = True
        sl._vr_out = {}         # output value reference -> index in sl._out
        sl._vr_in = {}          # input value reference -> attribute name


def real(sl, name: str, *, causality: str, description: str, unit: str = "",
         variability: Optional[str] = None, getter: Optional[Callable] = None,
         setter: Optional[Callable] = None, attr: Optional[str] = None) -> None:
    """Register a Real. Parameters/inputs are plain attributes ``attr`` (default: name)."""
    _init_registry(sl)
    attr = attr or name
    caus = Fmi2Causality[causality]
    if causality == "output":
        var = Real(name, causality=caus, variability=Fmi2Variability[variability or "continuous"],
                   initial=Fmi2Initial.calculated, description=description,
                   getter=getter or (lambda: getattr(sl, attr)))
    else:
        var_kind = variability or ("continuous" if causality == "input" else "tunable")

        def _set(v, _a=attr):
            setattr(sl, _a, float(v))
            if causality == "parameter":
                sl._params_changed = True

        var = Real(name, causality=caus, variability=Fmi2Variability[var_kind],
                   description=description, getter=getter or (lambda: getattr(sl, attr)),
                   setter=setter or _set)
    sl.register_variable(var, nested=False)
    sl._meta[name] = {"unit": unit, "causality": causality, "attr": attr}
    sl._getters[var.value_reference] = var.getter
    if causality == "input":
        sl._vr_in[var.value_reference] = attr


def string(sl, name: str, *, description: str, attr: Optional[str] = None) -> None:
    """Register a fixed String parameter stored in attribute ``attr``."""
    _init_registry(sl)
    attr = attr or name

    def _set(v, _a=attr):
        setattr(sl, _a, str(v))
        sl._params_changed = True

    var = String(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                 description=description, getter=lambda: getattr(sl, attr), setter=_set)
    sl.register_variable(var, nested=False)
    sl._meta[name] = {"unit": "", "causality": "parameter", "attr": attr}


def parameter(sl, name, description, unit="", variability="tunable", attr=None):
    real(sl, name, causality="parameter", description=description, unit=unit,
         variability=variability, attr=attr)


def input_(sl, name, description, unit=""):
    real(sl, name, causality="input", description=description, unit=unit)


def output(sl, name, description, unit="", index=None):
    """An output read from ``sl._out[index]`` (the cache filled by ``_refresh``)."""
    real(sl, name, causality="output", description=description, unit=unit,
         getter=lambda: sl._out[index])
    sl._vr_out[len(sl.vars) - 1] = index


# ----------------------------------------------------------------------------------------
# methods added by @slave

def _to_xml(self, model_options: Optional[Dict[str, str]] = None) -> Element:
    root = Fmi2Slave.to_xml(self, model_options or {})
    names = [v.name for v in self.vars.values()]
    index = {n: i + 1 for i, n in enumerate(names)}
    # units on the <Real> elements, and their definitions
    variables = root.find("ModelVariables")
    for sv in variables.findall("ScalarVariable"):
        unit = self._meta.get(sv.get("name"), {}).get("unit")
        typ = sv.find("Real")
        if unit and typ is not None:
            typ.set("unit", unit)
    units = sorted({m["unit"] for m in self._meta.values() if m["unit"]})
    if units:
        ud = Element("UnitDefinitions")
        for u in units:
            SubElement(ud, "Unit", {"name": u})
        pos = list(root).index(root.find("CoSimulation")) + 1
        root.insert(pos, ud)
    # complete ModelStructure
    old = root.find("ModelStructure")
    root.remove(old)
    ms = SubElement(root, "ModelStructure")
    outs = [n for n in names if self._meta.get(n, {}).get("causality") == "output"]
    deps = getattr(self, "_output_dependencies", {})
    if outs:
        o = SubElement(ms, "Outputs")
        for n in outs:
            d = sorted(index[i] for i in deps.get(n, ()))
            SubElement(o, "Unknown", {"index": str(index[n]),
                                      "dependencies": " ".join(map(str, d)),
                                      "dependenciesKind": " ".join("dependent" for _ in d)})
        iu = SubElement(ms, "InitialUnknowns")
        for n in outs:
            SubElement(iu, "Unknown", {"index": str(index[n])})
    return root


def _ensure_fresh(self) -> None:
    if self._params_changed:
        self._apply_parameters()
    if self._stale:
        if self._error is None:
            try:
                self._refresh()
            except Exception as exc:  # never let an exception reach the C layer
                self._fail(f"computing outputs failed: {exc}")
        if self._error is not None:
            self._out = [math.nan] * len(self._out)
        self._stale = False


def _apply_parameters(self) -> None:
    self._params_changed = False
    try:
        self._configure()
        self._error = None
    except Exception as exc:
        self._fail(str(exc))
    self._stale = True


def _fail(self, message: str) -> None:
    if self._error is None:
        self._error = message
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error)


def _get_real(self, vrs: Sequence[int]):
    if self._stale or self._params_changed:
        self._ensure_fresh()
    out, idx, g = self._out, self._vr_out, self._getters
    return [out[idx[vr]] if vr in idx else float(g[vr]()) for vr in vrs]


def _set_real(self, vrs, values):
    if not self._sample_open:
        self._sample_open = True
        self._on_new_sample()
    inputs = self._vr_in
    for vr, v in zip(vrs, values):
        attr = inputs.get(vr)
        if attr is not None:
            setattr(self, attr, float(v))
        else:                       # parameters: type check and change flag
            Fmi2Slave.set_real(self, [vr], [v])
    self._stale = True


def _set_string(self, vrs, values):
    Fmi2Slave.set_string(self, vrs, values)
    self._stale = True


def _exit_initialization_mode(self):
    self._ensure_fresh()
    self._initialized = True
    self._sample_open = False


def _do_step(self, current_time: float, step_size: float) -> bool:
    if self._stale or self._params_changed:
        self._ensure_fresh()
    if self._error is not None:
        self.log(f"{self.instance_name}: cannot step at t={round(current_time, 12)!r}: {self._error}",
                 Fmi2Status.error)
        return False
    self._sample_open = False
    try:
        if self._step(current_time, step_size) is False:
            self._stale = True
            return False
        self._refresh()             # outputs at the end of the step, from the new state
    except Exception as exc:
        self._stale = True
        self._fail(f"step at t={round(current_time, 12)!r} failed: {exc}")
        return False
    self._stale = False
    # each value: math.fsum itself raises on [inf, -inf] and on overflow
    if not all(math.isfinite(v) for v in self._out):
        self._fail(f"non-finite output after the step at t={round(current_time, 12)!r} (h={step_size!r})")
        return False
    return True


def _get_fmu_state(self):
    variables = {}
    for v in self.vars.values():
        if v.setter is not None:
            variables[v.name] = v.getter()
    internal = {a: copy.deepcopy(getattr(self, a)) for a in self._state_attrs}
    internal["_sample_open"] = self._sample_open
    internal["_initialized"] = getattr(self, "_initialized", False)
    return {"variables": variables, "internal": internal}


def _set_fmu_state(self, state) -> None:
    by_name = {v.name: v for v in self.vars.values()}
    for name, value in state["variables"].items():
        by_name[name].setter(value)
    for a, value in state["internal"].items():
        setattr(self, a, copy.deepcopy(value))
    # constants are rebuilt from the restored parameters without resetting the state
    self._params_changed = False
    self._configure(keep_state=True)
    self._stale = True


def slave(cls):
    """Class decorator adding the shared behaviour to a pythonfmu slave class.

    The class provides ``_configure(keep_state=False)`` (validate parameters,
    build constants, initial state), ``_refresh()`` (fill ``self._out``),
    ``_step(t, h)``, ``_state_attrs`` and optionally ``_on_new_sample()`` and
    ``_output_dependencies``.
    """
    cls.to_xml = _to_xml
    cls._ensure_fresh = _ensure_fresh
    cls._apply_parameters = _apply_parameters
    cls._fail = _fail
    cls.get_real = _get_real
    cls.set_real = _set_real
    cls.set_string = _set_string
    cls.exit_initialization_mode = _exit_initialization_mode
    cls.do_step = _do_step
    cls._get_fmu_state = _get_fmu_state
    cls._set_fmu_state = _set_fmu_state
    if not hasattr(cls, "_on_new_sample"):
        cls._on_new_sample = lambda self: None
    cls.__abstractmethods__ = frozenset()  # do_step is provided above
    return cls


def zero_is_none(value: float) -> Optional[float]:
    """FMU convention for derived parameters: 0 means 'derive it' (core: None)."""
    return None if value == 0.0 else value


# ----------------------------------------------------------------------------------------
# what several slaves register the same way

# the measurements and reference every controller FMU takes (same names, so they swap)
CONTROLLER_INPUTS = (("r", "reference angle", "rad"), ("r_dot", "reference rate", "rad/s"),
                     ("r_ddot", "reference acceleration", "rad/s2"), ("x1", "measured link angle phi", "rad"),
                     ("x2", "measured link rate", "rad/s"), ("z1", "measured SEA torque", "N.m"),
                     ("z2", "measured SEA torque rate", "N.m/s"))


def controller_inputs(sl) -> None:
    for name, desc, unit in CONTROLLER_INPUTS:
        setattr(sl, name, 0.0)
        input_(sl, name, desc, unit)


def plant_parameters(sl, defaults, name_prefix: str = "", attr_prefix: str = "",
                     description_prefix: str = "", derived_note: str = "; 0 -> derived") -> None:
    """Register every field of a PlantParams as a tunable Real parameter.

    The optional (derived) fields have start value 0, which means "derive it"
    (:func:`zero_is_none`); read them back with :func:`plant_params`.
    """
    import dataclasses
    for f in dataclasses.fields(defaults):
        value = getattr(defaults, f.name)
        attr = attr_prefix + f.name
        setattr(sl, attr, 0.0 if value is None else float(value))
        derived = f.default is None
        parameter(sl, name_prefix + f.name, description_prefix + f.metadata["description"]
                  + (derived_note if derived else ""), f.metadata["unit"], attr=attr)


def plant_params(sl, attr_prefix: str = ""):
    """The PlantParams held in the attributes registered by :func:`plant_parameters` (validated)."""
    import dataclasses
    from legsea_core.params import PlantParams
    values = {}
    for f in dataclasses.fields(PlantParams):
        v = getattr(sl, attr_prefix + f.name)
        values[f.name] = zero_is_none(v) if f.default is None else v
    return PlantParams(**values)
