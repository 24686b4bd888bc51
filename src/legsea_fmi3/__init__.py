"""legsea_fmi3: the FMI 3.0 twin of :mod:`legsea_fmi` (layer 2, no physics), for pythonfmu3.

A slave module is a few lines; the class statement must name ``Fmi3Slave`` itself,
because pythonfmu3 (0.3.4) finds the slave class *textually* (its builder and its
binary search the module's source with the regex ``class (\\w+)\\(...\\bFmi3Slave\\b...\\):``)::

    from pythonfmu3 import Fmi3Slave
    from legsea_core.components import PLANT
    from legsea_fmi3 import ComponentSlave3

    class LegSeaPlant(ComponentSlave3, Fmi3Slave):
        component = PLANT

pythonfmu3 therefore has no "deepest subclass" rule, and its binary takes the class
with ``PyObject_GetAttr`` on the imported module (no re-execution of the module source,
no ``Py_DECREF`` of a borrowed module dict), so pythonfmu 0.7.0's refcount bug that
``legsea_fmi.ComponentSlave.__init_subclass__`` works around is absent here
(tests/test_fmi3_builds.py runs several instances of one FMU in one process).

Everything else is :class:`legsea_fmi.ComponentSlave`'s contract (read its docstring):
the same variables from the same declaration (``legsea_core.components``), evaluation
once per sample, ``latch`` on the first input of a new sample, FMU state get/set of
parameters, inputs, state, time and flags, errors logged once and ``do_step`` returning
False (fmi3Discard), never a Python exception into the C layer, ``math.isfinite`` per
output, the ``check_experiment`` hook, ModelStructure dependencies from the feedthrough,
units. The glue is duplicated from legsea_fmi rather than shared, so that the FMI 2
FMUs' sources (and bundles) stay byte-identical.

FMI 3 differences: a Float64 ``time`` variable of causality ``independent`` (pythonfmu3
requires it); pythonfmu3 0.3.4 drops the start and stop time of
``fmi3EnterInitializationMode``, so the instance starts at t = 0 and the stop time is not
known to ``check_experiment``; a first ``fmi3DoStep`` at another time is refused with a
message saying so.
"""
from __future__ import annotations

import copy
import math
from typing import Any, Dict, List, Optional, Sequence
from xml.etree.ElementTree import Element, SubElement

from pythonfmu3 import Fmi3Causality, Fmi3Initial, Fmi3Slave, Fmi3Variability, Float64, String
from pythonfmu3.enums import Fmi3Status

from legsea_core.component import Component, StepRejected

__all__ = ["ComponentSlave3"]


class ComponentSlave3(Fmi3Slave):
    """A pythonfmu3 slave whose variables and behaviour come from ``component``."""

    component: Optional[Component] = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        decl = cls.component
        if not isinstance(decl, Component):
            raise TypeError(f"{cls.__name__}.component must be a legsea_core Component, got {decl!r}")
        if cls.__name__ != decl.name:
            raise TypeError(f"slave class {cls.__name__!r} must be named after its component {decl.name!r}")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        decl = self.component
        self.author = "legsea project"
        self.description = decl.description
        self.time = 0.0
        self._units: Dict[str, str] = {}
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       description="simulation time", unit="s"))
        self._units["time"] = "s"
        self._pvars = decl.variables()
        self._p: Dict[tuple, Any] = {v.path: v.start for v in self._pvars}
        for v in self._pvars:
            self._register_parameter(v)
        self._u: List[float] = [0.0] * len(decl.inputs)
        self._vr_in: Dict[int, int] = {}
        for i, s in enumerate(decl.inputs):
            var = Float64(s.name, causality=Fmi3Causality.input, variability=Fmi3Variability.continuous,
                          description=s.description, unit=s.unit or None, start=0.0,
                          getter=lambda i=i: self._u[i], setter=lambda x, i=i: self._set_input(i, x))
            self._add(var, s.unit)
            self._vr_in[var.value_reference] = i
        self._vr_out: Dict[int, int] = {}
        ins = decl.input_names()
        self._direct = [bool(decl.feedthrough.get(s.name)) for s in decl.outputs]
        for i, s in enumerate(decl.outputs):
            var = Float64(s.name, causality=Fmi3Causality.output, variability=Fmi3Variability.continuous,
                          initial=Fmi3Initial.calculated, description=s.description, unit=s.unit or None,
                          getter=lambda i=i: self._output(i))
            self._add(var, s.unit)
            self._vr_out[var.value_reference] = i
        self._dependencies = {o: tuple(d for d in ins if d in deps) for o, deps in decl.feedthrough.items()}
        self.state: Any = None
        self.constants_: Any = None
        self.error: Optional[str] = None
        self._initialized = False
        self._stepped = False
        self._params_changed = True
        self._sample_open = True
        self._ev = None
        self._ev_h: Optional[float] = None
        self._ev_inputs_stale = False

    # ------------------------------------------------------------------ registration

    def _add(self, var, unit: str) -> None:
        self.register_variable(var, nested=False)
        self._units[var.name] = unit

    def _register_parameter(self, v) -> None:
        path = v.path

        def get(_p=path):
            return self._p[_p]

        if v.kind == "String":
            def set_(x, _p=path):
                self._p[_p] = str(x)
                self._params_changed = True
            var = String(v.name, causality=Fmi3Causality.parameter, variability=Fmi3Variability[v.variability],
                         description=v.description, getter=get, setter=set_)
        else:
            def set_(x, _p=path):
                self._p[_p] = float(x)
                self._params_changed = True
            var = Float64(v.name, causality=Fmi3Causality.parameter,
                          variability=Fmi3Variability[v.variability], description=v.description,
                          unit=v.unit or None, getter=get, setter=set_)
        self._add(var, v.unit)

    # ------------------------------------------------------------------ model description

    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        root = Fmi3Slave.to_xml(self, model_options)
        vr = {v.name: v.value_reference for v in self.vars.values()}
        for el in root.find("ModelVariables"):
            if el.get("start") == "nan":   # xs:double spells it NaN
                el.set("start", "NaN")
        units = sorted({u for u in self._units.values() if u})
        if units and root.find("UnitDefinitions") is None:
            ud = Element("UnitDefinitions")
            for u in units:
                SubElement(ud, "Unit", {"name": u})
            root.insert(list(root).index(root.find("CoSimulation")) + 1, ud)
        root.remove(root.find("ModelStructure"))
        ms = SubElement(root, "ModelStructure")
        outs = [s.name for s in self.component.outputs]
        for n in outs:
            d = sorted(vr[i] for i in self._dependencies.get(n, ()))
            SubElement(ms, "Output", {"valueReference": str(vr[n]), "dependencies": " ".join(map(str, d)),
                                      "dependenciesKind": " ".join("dependent" for _ in d)})
        for n in outs:
            SubElement(ms, "InitialUnknown", {"valueReference": str(vr[n])})
        return root

    # ------------------------------------------------------------------ errors

    def _fail(self, message: str) -> None:
        if self.error is None:
            self.error = message
            self.log(f"{self.instance_name}: {message}", Fmi3Status.error)

    # ------------------------------------------------------------------ parameters and evaluation

    def _apply_parameters(self) -> None:
        self._params_changed = False
        decl = self.component
        try:
            groups = decl.groups_from(self._p)
            self.constants_ = decl.constants(*groups)
            self.error = None
            if not self._initialized:
                self.state = decl.initial_state(self.constants_, self.time)
        except Exception as exc:   # never let an exception reach the C layer
            self.constants_ = None
            self.error = None
            self._fail(str(exc))
        self._ev = None

    def _evaluate(self, h: float):
        self._ev = self.component.evaluate(self.constants_, self.state, self._u, h)
        self._ev_h = h
        self._ev_inputs_stale = False
        return self._ev

    def _output(self, i: int) -> float:
        if self._params_changed:
            self._apply_parameters()
        if self.error is not None:
            return math.nan
        if self._ev is None or (self._ev_inputs_stale and self._direct[i]):
            try:
                self._evaluate(self.component.sample_interval(self.state))
            except Exception as exc:
                self._fail(f"computing outputs failed: {exc}")
                return math.nan
        return float(self._ev[0][i])

    def _set_input(self, i: int, value) -> None:
        value = float(value)
        if value != self._u[i] or value != value:
            self._u[i] = value
            self._ev_inputs_stale = True

    # ------------------------------------------------------------------ FMI

    def enter_initialization_mode(self):
        if not self._initialized:
            self._params_changed = True   # the initial state is taken at the start time

    def exit_initialization_mode(self):
        if self._params_changed:
            self._apply_parameters()
        check = self.component.check_experiment
        if check is not None and self.error is None and self.constants_ is not None:
            try:
                check(self.constants_, self.time, None)
            except Exception as exc:   # refused: logged as fmi3Error, never raised into the C layer
                self._fail(str(exc))
        self._initialized = True
        self._sample_open = False

    def get_float64(self, vrs: Sequence[int]):
        out, ins, g = self._vr_out, self._vr_in, self.vars
        vals = []
        for vr in vrs:
            i = out.get(vr)
            if i is not None:
                vals.append(self._output(i))
            else:
                j = ins.get(vr)
                vals.append(self._u[j] if j is not None else float(g[vr].getter()))
        return vals

    def set_float64(self, vrs: Sequence[int], values: Sequence[float]):
        if not self._sample_open:
            self._sample_open = True
            latch = self.component.latch
            if latch is not None and self.state is not None and self.error is None:
                self.state = latch(self.state, list(self._u))
                self._ev = None
        ins = self._vr_in
        for vr, v in zip(vrs, values):
            i = ins.get(vr)
            if i is not None:
                self._set_input(i, v)
            else:
                Fmi3Slave.set_float64(self, [vr], [v])

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._params_changed:
            self._apply_parameters()
        if self.error is None and not self._stepped and current_time != self.time:
            self._fail(f"the first step is at t={current_time!r}, but the instance started at t={self.time!r}: "
                       "pythonfmu3 0.3.4 does not pass fmi3EnterInitializationMode's startTime, "
                       "so these FMI 3 FMUs start at t=0 only")
        if self.error is not None:
            self.log(f"{self.instance_name}: cannot step at t={round(current_time, 12)!r}: {self.error}",
                     Fmi3Status.error)
            return False
        self._sample_open = False
        decl = self.component
        try:
            aux = None
            if decl.step_uses_evaluation:
                if self._ev is None or self._ev_inputs_stale or self._ev_h != step_size:
                    self._evaluate(step_size)
                aux = self._ev[1]
            self.state = decl.step(self.constants_, self.state, self._u, current_time, step_size, aux)
            self.time = current_time + step_size
            self._stepped = True
            self._evaluate(decl.sample_interval(self.state))
        except StepRejected as exc:
            self._ev = None
            self._fail(str(exc))
            return False
        except Exception as exc:
            self._ev = None
            self._fail(f"step at t={round(current_time, 12)!r} failed: {exc}")
            return False
        for name, v in zip(decl.output_names(), self._ev[0]):
            if not math.isfinite(v):
                self._fail(f"non-finite output {name}={v!r} after the step at t={round(current_time, 12)!r} "
                           f"(h={step_size!r})")
                return False
        return True

    # ------------------------------------------------------------------ FMU state

    def _get_fmu_state(self):
        return {"parameters": [[list(p), v] for p, v in self._p.items()],
                "inputs": list(self._u), "state": copy.deepcopy(self.state), "time": self.time,
                "initialized": self._initialized, "stepped": self._stepped,
                "sample_open": self._sample_open, "error": self.error}

    def _set_fmu_state(self, st) -> None:
        self._p = {tuple(p): v for p, v in st["parameters"]}
        self._u = list(st["inputs"])
        self._initialized = st["initialized"]
        self._stepped = st["stepped"]
        self._sample_open = st["sample_open"]
        self.time = st["time"]
        self._apply_parameters()
        self.state = copy.deepcopy(st["state"])
        self.error = st["error"] if self.error is None else self.error
        self._ev = None
