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

The behaviour is written once for both FMI versions in
:class:`legsea_fmi_common.ComponentInstance` (bundled beside this package); this class
registers pythonfmu's variable types, writes the FMI 2.0 modelDescription and maps the
FMI 2.0 calls onto it.
"""
from __future__ import annotations

from typing import Dict, List, Optional, Sequence
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Status

from legsea_core.component import Component
from legsea_fmi_common import ComponentInstance, check_declaration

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


class ComponentSlave(ComponentInstance, Fmi2Slave):
    """A pythonfmu slave whose variables and behaviour come from ``component`` (module docstring)."""

    component: Optional[Component] = None
    author = "legsea project"

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        decl = check_declaration(cls)
        if "description" not in cls.__dict__:
            cls.description = decl.description
        _pin_module_globals(cls)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        decl = self.component
        self._init_parameters()
        self._units: Dict[str, str] = {}
        for v in self._pvars:
            self._register_parameter(v)
        self._u: List[float] = [0.0] * len(decl.inputs)
        self._vr_in: Dict[int, int] = {}
        for i, s in enumerate(decl.inputs):
            var = Real(s.name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                       description=s.description, getter=lambda i=i: self._u[i],
                       setter=lambda x, i=i: self._set_input(i, x))
            self._add(var, s.unit)
            self._vr_in[var.value_reference] = i
        self._vr_out: Dict[int, int] = {}
        self._direct = [bool(decl.feedthrough.get(s.name)) for s in decl.outputs]
        for i, s in enumerate(decl.outputs):
            var = Real(s.name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                       initial=Fmi2Initial.calculated, description=s.description,
                       getter=lambda i=i: self._output(i))
            self._add(var, s.unit)
            self._vr_out[var.value_reference] = i
        self.time = 0.0
        self._init_instance()

    # ------------------------------------------------------------------ registration

    def _add(self, var, unit: str) -> None:
        self.register_variable(var, nested=False)
        self._units[var.name] = unit

    def _register_parameter(self, v) -> None:
        path = v.path

        def get(_p=path):
            return self._p[_p]

        if v.kind == "String":
            var = String(v.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability[v.variability],
                         description=v.description, getter=get,
                         setter=lambda x, _p=path: self._set_parameter(_p, str(x)))
        else:
            var = Real(v.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability[v.variability],
                       description=v.description, getter=get,
                       setter=lambda x, _p=path: self._set_parameter(_p, float(x)))
        self._add(var, v.unit)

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

    # ------------------------------------------------------------------ ComponentInstance's hooks

    def _log_error(self, message: str) -> None:
        self.log(message, Fmi2Status.error)

    def _set_other(self, vr: int, value) -> None:
        Fmi2Slave.set_real(self, [vr], [value])

    # ------------------------------------------------------------------ FMI 2.0

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = float(start_time)
        self._stop = None if stop_time is None else float(stop_time)
        self._enter_initialization()

    def exit_initialization_mode(self):
        self._exit_initialization(getattr(self, "_stop", None))

    def get_real(self, vrs: Sequence[int]):
        return self._get_values(vrs)

    def set_real(self, vrs: Sequence[int], values: Sequence[float]):
        self._set_values(vrs, values)

    def do_step(self, current_time: float, step_size: float) -> bool:
        return self._do_step(current_time, step_size)
