"""legsea_fmi.fmi3: the FMI 3.0 twin of :mod:`legsea_fmi.fmi2` (layer 2, no physics), for pythonfmu3.

A slave module is a few lines; the class statement must name ``Fmi3Slave`` itself,
because pythonfmu3 (0.3.4) finds the slave class *textually* (its builder and its
binary search the module's source with the regex ``class (\\w+)\\(...\\bFmi3Slave\\b...\\):``)::

    from pythonfmu3 import Fmi3Slave
    from legsea_core.components import PLANT
    from legsea_fmi.fmi3 import ComponentSlave3

    class LegSeaPlant(ComponentSlave3, Fmi3Slave):
        component = PLANT

pythonfmu3 therefore has no "deepest subclass" rule, and its binary takes the class
with ``PyObject_GetAttr`` on the imported module (no re-execution of the module source,
no ``Py_DECREF`` of a borrowed module dict), so pythonfmu 0.7.0's refcount bug that
``legsea_fmi.fmi2.ComponentSlave.__init_subclass__`` works around is absent here
(tests/test_fmi3_builds.py runs several instances of one FMU in one process).

Everything else is the one contract of both FMI versions, written in
:mod:`legsea_fmi.common` beside the behaviour (:class:`legsea_fmi.common.ComponentInstance`,
bundled in the FMI 3 FMUs without pythonfmu); this class gives pythonfmu3's variable types,
writes the FMI 3.0 modelDescription (ModelStructure by value reference) and maps the FMI 3.0
calls onto it.

FMI 3 differences: a Float64 ``time`` variable of causality ``independent`` (pythonfmu3
requires it); pythonfmu3 0.3.4 drops the start and stop time of
``fmi3EnterInitializationMode``, so the instance starts at t = 0 and the stop time is not
known to ``check_experiment``; a first ``fmi3DoStep`` at another time is refused with a
message saying so.
"""
from __future__ import annotations

from typing import Dict, Optional, Sequence
from xml.etree.ElementTree import Element, SubElement

from pythonfmu3 import Fmi3Causality, Fmi3Initial, Fmi3Slave, Fmi3Variability, Float64, Int32, String
from pythonfmu3.enums import Fmi3Status

from legsea_core.component import Component
from legsea_fmi.common import (ComponentInstance, VariableTypes, add_unit_definitions, check_declaration,
                               dependency_attributes)

__all__ = ["ComponentSlave3"]


class ComponentSlave3(ComponentInstance, Fmi3Slave):
    """A pythonfmu3 slave whose variables and behaviour come from ``component``."""

    component: Optional[Component] = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        check_declaration(cls)

    _types = VariableTypes(Float64, String, Fmi3Causality, Fmi3Variability, Fmi3Initial,
                           units_in_type=True, input_start=True, integer=Int32)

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
        self._register_variables()
        self._init_instance()

    # ------------------------------------------------------------------ model description

    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        root = Fmi3Slave.to_xml(self, model_options)
        vr = {v.name: v.value_reference for v in self.vars.values()}
        for el in root.find("ModelVariables"):
            if el.get("start") == "nan":   # xs:double spells it NaN
                el.set("start", "NaN")
        add_unit_definitions(root, self._units.values())
        root.remove(root.find("ModelStructure"))
        ms = SubElement(root, "ModelStructure")
        structure = self._structure(vr)
        for n, d, _ in structure:
            SubElement(ms, "Output", {"valueReference": str(vr[n]), **dependency_attributes(d)})
        for n, _, d in structure:         # d None: not declared (no dependencies attribute)
            SubElement(ms, "InitialUnknown", {"valueReference": str(vr[n]), **({} if d is None else dependency_attributes(d))})
        return root

    # ------------------------------------------------------------------ ComponentInstance's hooks

    def _log_error(self, message: str) -> None:
        self.log(message, Fmi3Status.error)

    def _set_other(self, vr: int, value) -> None:
        Fmi3Slave.set_float64(self, [vr], [value])

    def _first_step_problem(self, current_time: float) -> Optional[str]:
        if current_time != self.time:
            return (f"the first step is at t={current_time!r}, but the instance started at t={self.time!r}: "
                    "pythonfmu3 0.3.4 does not pass fmi3EnterInitializationMode's startTime, "
                    "so these FMI 3 FMUs start at t=0 only")
        return None

    # ------------------------------------------------------------------ FMI 3.0

    def enter_initialization_mode(self):
        self._enter_initialization()

    def exit_initialization_mode(self):
        # pythonfmu3 0.3.4 does not pass the stop time: check_experiment gets None
        self._exit_initialization(None)

    def get_float64(self, vrs: Sequence[int]):
        return self._get_values(vrs)

    def set_float64(self, vrs: Sequence[int], values: Sequence[float]):
        self._set_values(vrs, values)

    def do_step(self, current_time: float, step_size: float) -> bool:
        return self._do_step(current_time, step_size)

    def terminate(self):
        self._on_terminate()
