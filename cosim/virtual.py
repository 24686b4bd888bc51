"""Components the master computes itself, behind the instance API: a CSV table as a signal
source (``ComponentSpec(kind="table")``, as OMSimulator's table components). They take part
in checking, wiring, stepping, recording and rollback like an FMU.

A virtual component has a :class:`Model` built from an fmpy ``ModelDescription`` made here
(its variables: the table's columns as Real outputs), so that the checks and the recorder
treat it as any FMU; its ``Instance`` computes its outputs in Python."""
from __future__ import annotations

from typing import List, Optional

from .checking import Capabilities, Model
from .instance import Instance

TABLE_TOOL = "cosim (CSV table)"


def table_model(comp, table) -> Model:
    """The Model of a table component: one Real output per column, no inputs, no feedthrough;
    it can roll back (its state is the time) and take any step."""
    from fmpy.model_description import CoSimulation, ModelDescription, ModelVariable
    md = ModelDescription(fmiVersion="2.0", modelName=comp.name, generationTool=TABLE_TOOL,
                          instantiationToken="{00000000-0000-0000-0000-000000000000}")
    md.coSimulation = CoSimulation(modelIdentifier="table", canGetAndSetFMUstate=True,
                                   canHandleVariableCommunicationStepSize=True)
    for i, name in enumerate(table.names):
        md.modelVariables.append(ModelVariable(name=name, valueReference=i, type="Real", causality="output",
                                               variability="continuous", initial="calculated",
                                               description=f"column {i + 1} of {comp.source}"))
    caps = Capabilities(can_get_and_set_state=True, can_serialize_state=False, can_interpolate_inputs=False,
                        max_output_derivative_order=0, can_handle_variable_step=True)
    return Model(comp, md, {v.name: v for v in md.modelVariables}, {v.name: frozenset() for v in md.modelVariables},
                 caps, [])


class VirtualInstance(Instance):
    """An instance computed in Python; the FMI functions are no-ops."""

    def instantiate(self, callbacks=None) -> None:
        self.c = True

    def _bind(self, f) -> None:
        pass

    def enter_initialization(self, start: float, stop: float) -> None:
        self.t = start

    def exit_initialization(self) -> None:
        self.read_outputs()

    def set_value(self, var, value) -> None:
        pass

    def terminate(self) -> None:
        pass

    def free(self) -> None:
        self.c = None

    def termination_time(self) -> Optional[float]:
        return None

    def set_inputs(self, seq, t: Optional[float] = None) -> None:
        pass

    def time_calls(self) -> None:
        pass

    def get_state(self, t: Optional[float] = None):
        return self.t

    def set_state(self, state, t: Optional[float] = None) -> None:
        self.t = state

    def free_state(self, state) -> None:
        pass


class TableInstance(VirtualInstance):
    """A CSV table's columns as outputs: linearly interpolated between rows, the right limit
    at a repeated time stamp (a step) once the time reached it; its breakpoints are time
    events (``next_event_time``) that a variable-step algorithm lands on."""

    def __init__(self, name: str, model: Model, table, recorded: Optional[list] = None):
        super().__init__(name, model, "", recorded)
        self.table = table
        self.index = [table.names.index(v.name) for v in self.outputs]
        self.t = 0.0
        self.breaks: List[float] = sorted(getattr(table, "breakpoints", ()) or ())

    def step(self, t: float, h: float) -> None:
        self.t = t + h

    def read_outputs(self, t: Optional[float] = None) -> None:
        value = self.table.value
        self.values = [value(i, self.t) for i in self.index]

    def next_event_time(self, t: float) -> Optional[float]:
        import bisect
        k = bisect.bisect_right(self.breaks, t + 1e-12 * max(1.0, abs(t)))
        return self.breaks[k] if k < len(self.breaks) else None
