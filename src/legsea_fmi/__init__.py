"""legsea_fmi: the one base class of the project's pythonfmu slaves (layer 2, no physics).

A slave module is a few lines::

    from legsea_core.components import PLANT
    from legsea_fmi import ComponentSlave

    class LegSeaPlant(ComponentSlave):
        component = PLANT

pythonfmu (>= 0.6.5) instantiates the *deepest* ``Fmi2Slave`` subclass of the slave
module (its builder takes the class with the longest MRO; its binary walks
``__mro__`` the same way), so the shared behaviour lives in this bundled base class,
written once. Give each slave module and bundled package a unique name (pythonfmu
#228: two FMUs whose modules share a name clash in one process).

What :class:`ComponentSlave` derives from the component's declaration
(:class:`legsea_core.component.Component`):

- the variables: every parameter field by the one flattening rule of
  :mod:`legsea_core.component` (``gamma_x11``, ``Bm_1``, ``nominal.D``, NaN = derived),
  the inputs and the outputs, with units and descriptions, in that order;
- a complete ModelStructure (Outputs with ``dependencies`` from the declared
  feedthrough, InitialUnknowns) and UnitDefinitions, so ``fmpy validate`` passes;
- evaluation once per sample: the component's ``evaluate`` runs at most once per
  (state, inputs, sample interval); ``get_real`` serves its outputs; setting an input
  makes only the outputs with direct feedthrough stale (in initialization mode: every output),
  and only when the value changed;
  ``do_step`` reuses the evaluation the outputs were served from when the step needs it;
- ``latch`` on the first input set of a new sample;
- FMU state get/set/serialize of the parameters, inputs, the component's state, time
  and flags (pythonfmu's default saves only registered variables);
- errors: a bad parameter or a failed/rejected step is logged once as fmi2Error and
  ``do_step`` returns False (fmi2Discard); a Python exception never reaches the C layer.
  After a step every output is checked with ``math.isfinite`` one by one.

Contract for implementers (in the manner of scipy's ``OdeSolver``)
------------------------------------------------------------------
A subclass sets one class attribute, ``component``, and its class name must be the
component's ``name`` (the FMU's modelName). It does not override the FMI methods.
The declaration's functions must be pure (all state in ``state``), and:

``constants(*groups)``
    validates the parameter groups and returns resolved constants; raise
    ``ParameterError`` with a message naming the parameter and the constraint.
``initial_state(k, t0)``
    returns the state at ``t0`` (JSON-serializable: floats and lists of floats).
``evaluate(k, state, u, h)``
    returns ``(y, aux)``; ``y`` the outputs in declared order. Outputs not named in
    ``feedthrough`` must not depend on ``u`` (they are served from an evaluation made
    with earlier inputs).
``step(k, state, u, t, h, aux)``
    returns the state at ``t + h``; raise ``StepRejected(message)`` to refuse.
``latch(state, u_previous)`` (optional)
    the per-sample memory update.
``sample_interval(state)``
    the ``h`` passed to ``evaluate`` when outputs are served between steps.

Attributes a subclass may read: ``state``, ``time``, ``constants_`` (None until the
parameters are applied), ``error`` (None or the message that stopped the instance).
"""
from __future__ import annotations

import copy
import math
from typing import Any, Dict, List, Optional, Sequence
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Status

from legsea_core.component import Component, StepRejected

__all__ = ["ComponentSlave"]



# references to slave modules' globals, one per execution of a slave's class statement
_PINNED: List[dict] = []


def _pin_module_globals(cls) -> None:
    """Give back the reference to the slave module's globals that pythonfmu's binary takes away.

    pythonfmu 0.7.0's binary (PySlaveInstance.cpp, ``findClass``) imports the slave module,
    executes its source once more in the module's globals (to list its classes) and ends
    with ``Py_DECREF(pGlobals)`` on the *borrowed* result of ``PyModule_GetDict``: each
    instantiation takes one reference from the slave module's ``__dict__``. A slave module
    that defines no functions of its own (ours: a class statement) holds few references to
    it, so the second or third instance in a process found a freed dict (the class without
    its attributes, then a segmentation fault). The class statement runs at the import and
    at each of those executions, so one reference held here per run balances the binary,
    with one to spare (a list entry per instance; in a plain import, one per import).
    """
    import sys
    module = sys.modules.get(cls.__module__)
    if module is not None:
        _PINNED.append(module.__dict__)


class ComponentSlave(Fmi2Slave):
    """A pythonfmu slave whose variables and behaviour come from ``component`` (module docstring)."""

    component: Optional[Component] = None
    author = "legsea project"

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        decl = cls.component
        if not isinstance(decl, Component):
            raise TypeError(f"{cls.__name__}.component must be a legsea_core Component, got {decl!r}")
        if cls.__name__ != decl.name:
            raise TypeError(f"slave class {cls.__name__!r} must be named after its component {decl.name!r}")
        if "description" not in cls.__dict__:
            cls.description = decl.description
        _pin_module_globals(cls)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        decl = self.component
        # parameters: flattened values keyed by (group index,) + path, from the dataclass defaults
        self._pvars = decl.variables()
        self._p: Dict[tuple, Any] = {v.path: v.start for v in self._pvars}
        self._units: Dict[str, str] = {}
        self._causality: Dict[str, str] = {}
        for v in self._pvars:
            self._register_parameter(v)
        n_in = len(decl.inputs)
        self._u: List[float] = [0.0] * n_in
        self._vr_in: Dict[int, int] = {}
        for i, s in enumerate(decl.inputs):
            var = Real(s.name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                       description=s.description, getter=lambda i=i: self._u[i],
                       setter=lambda x, i=i: self._set_input(i, x))
            self._add(var, s.unit, "input")
            self._vr_in[var.value_reference] = i
        self._vr_out: Dict[int, int] = {}
        ins = decl.input_names()
        self._direct = [bool(decl.feedthrough.get(s.name)) for s in decl.outputs]
        for i, s in enumerate(decl.outputs):
            var = Real(s.name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                       initial=Fmi2Initial.calculated, description=s.description,
                       getter=lambda i=i: self._output(i))
            self._add(var, s.unit, "output")
            self._vr_out[var.value_reference] = i
        self._dependencies = {o: tuple(d for d in ins if d in deps) for o, deps in decl.feedthrough.items()}
        # run-time state
        self.state: Any = None
        self.time = 0.0
        self.constants_: Any = None
        self.error: Optional[str] = None
        self._initialized = False
        self._params_changed = True
        self._sample_open = True        # inputs may be set without starting a new sample
        self._ev = None                 # (y, aux) of the last evaluation, for self.state
        self._ev_h: Optional[float] = None
        self._ev_inputs_stale = False   # an input changed since that evaluation
        self._y_failed: Optional[List[float]] = None

    # ------------------------------------------------------------------ registration

    def _add(self, var, unit: str, causality: str) -> None:
        self.register_variable(var, nested=False)
        self._units[var.name] = unit
        self._causality[var.name] = causality

    def _register_parameter(self, v) -> None:
        path = v.path

        def get(_p=path):
            return self._p[_p]

        if v.kind == "String":
            def set_(x, _p=path):
                self._p[_p] = str(x)
                self._params_changed = True
            var = String(v.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability[v.variability],
                         description=v.description, getter=get, setter=set_)
        else:
            def set_(x, _p=path):
                self._p[_p] = float(x)
                self._params_changed = True
            var = Real(v.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability[v.variability],
                       description=v.description, getter=get, setter=set_)
        self._add(var, v.unit, "parameter")

    # ------------------------------------------------------------------ model description

    def to_xml(self, model_options: Optional[Dict[str, str]] = None) -> Element:
        root = Fmi2Slave.to_xml(self, model_options or {})
        names = [v.name for v in self.vars.values()]
        index = {n: i + 1 for i, n in enumerate(names)}
        for sv in root.find("ModelVariables").findall("ScalarVariable"):
            typ = sv.find("Real")
            if typ is None:
                continue
            unit = self._units.get(sv.get("name"))
            if unit:
                typ.set("unit", unit)
            if typ.get("start") == "nan":   # xs:double spells it NaN
                typ.set("start", "NaN")
        units = sorted({u for u in self._units.values() if u})
        if units:
            ud = Element("UnitDefinitions")
            for u in units:
                SubElement(ud, "Unit", {"name": u})
            root.insert(list(root).index(root.find("CoSimulation")) + 1, ud)
        root.remove(root.find("ModelStructure"))
        ms = SubElement(root, "ModelStructure")
        outs = [s.name for s in self.component.outputs]
        if outs:
            o = SubElement(ms, "Outputs")
            for n in outs:
                d = sorted(index[i] for i in self._dependencies.get(n, ()))
                SubElement(o, "Unknown", {"index": str(index[n]), "dependencies": " ".join(map(str, d)),
                                          "dependenciesKind": " ".join("dependent" for _ in d)})
            iu = SubElement(ms, "InitialUnknowns")
            for n in outs:
                SubElement(iu, "Unknown", {"index": str(index[n])})
        return root

    # ------------------------------------------------------------------ errors

    def _fail(self, message: str) -> None:
        if self.error is None:
            self.error = message
            self.log(f"{self.instance_name}: {message}", Fmi2Status.error)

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
        # in initialization mode every output may depend on the inputs (InitialUnknowns without
        # dependencies: on all knowns), e.g. SampleDelay's outputs are its inputs until it is primed
        if self._ev is None or (self._ev_inputs_stale and self._direct[i]) or \
                (self._ev_inputs_stale and not self._initialized):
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

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = float(start_time)
        self._stop = None if stop_time is None else float(stop_time)
        if not self._initialized:
            self._params_changed = True   # the initial state is taken at the start time

    def exit_initialization_mode(self):
        if self._params_changed:
            self._apply_parameters()
        check = self.component.check_experiment
        if check is not None and self.error is None and self.constants_ is not None:
            try:
                check(self.constants_, self.time, getattr(self, "_stop", None))
            except Exception as exc:   # refused: logged as fmi2Error, never raised into the C layer
                self._fail(str(exc))
        self._initialized = True
        self._sample_open = False

    def get_real(self, vrs: Sequence[int]):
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

    def set_real(self, vrs: Sequence[int], values: Sequence[float]):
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
                Fmi2Slave.set_real(self, [vr], [v])

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._params_changed:
            self._apply_parameters()
        if self.error is not None:
            self.log(f"{self.instance_name}: cannot step at t={round(current_time, 12)!r}: {self.error}",
                     Fmi2Status.error)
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
                "initialized": self._initialized, "sample_open": self._sample_open, "error": self.error}

    def _set_fmu_state(self, st) -> None:
        self._p = {tuple(p): v for p, v in st["parameters"]}
        self._u = list(st["inputs"])
        self._initialized = st["initialized"]
        self._sample_open = st["sample_open"]
        self.time = st["time"]
        # constants are rebuilt from the restored parameters, then the state is restored
        self._apply_parameters()
        self.state = copy.deepcopy(st["state"])
        self.error = st["error"] if self.error is None else self.error
        self._ev = None

