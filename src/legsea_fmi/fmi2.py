"""legsea_fmi.fmi2: the one base class of the project's pythonfmu (FMI 2.0) slaves (layer 2, no physics).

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

The contract of a slave (what a subclass sets, what the base class guarantees, the
lifecycle hooks) is written once, in :mod:`legsea_fmi.common` (where the behaviour is,
:class:`legsea_fmi.common.ComponentInstance`); the contract of the declaration's functions
is :class:`legsea_core.component.Component`'s docstring. This class gives pythonfmu's
variable types, writes the FMI 2.0 modelDescription (units, ModelStructure by index) and
maps the FMI 2.0 calls onto the shared behaviour.
"""
from __future__ import annotations

from typing import Dict, List, Optional, Sequence
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from legsea_core.component import Component
from legsea_fmi.common import (ComponentInstance, VariableTypes, add_unit_definitions, check_declaration,
                               dependency_attributes)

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

    _types = VariableTypes(Real, String, Fmi2Causality, Fmi2Variability, Fmi2Initial,
                           units_in_type=False, input_start=False, integer=Integer)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._register_variables()
        self.time = 0.0
        self._init_instance()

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
        add_unit_definitions(root, self._units.values())
        root.remove(root.find("ModelStructure"))
        ms = SubElement(root, "ModelStructure")
        structure = self._structure(index)
        if structure:
            o = SubElement(ms, "Outputs")
            for n, d, _ in structure:
                SubElement(o, "Unknown", {"index": str(index[n]), **dependency_attributes(d)})
            iu = SubElement(ms, "InitialUnknowns")
            for n, _, d in structure:     # d None: not declared (no dependencies attribute)
                SubElement(iu, "Unknown", {"index": str(index[n]), **({} if d is None else dependency_attributes(d))})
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

    def terminate(self):
        self._on_terminate()
