"""Model Exchange FMUs in a co-simulation: every ME component of a system is integrated
by one :class:`cosim.modelexchange.MEGroup` (one CVODE for all of them, their connections
resolved in each right-hand side), and each ME component appears to the algorithms and the
recorder as an :class:`MEMember`, an instance with the ordinary API.

- The group steps once per communication step, when the first of its members is stepped;
  before that it takes every member's inputs from outside the group (from co-simulation FMUs
  or tables, held over the step). Connections between ME members are not exchanged by the
  master: the group resolves them in every evaluation of the right-hand side.
- Initialization: the values are collected while the members are in initialization mode;
  the group initializes all members together (connections resolved, the initial event
  iteration) at the first read of an ME output or at the exit from initialization.
- Rollback: the first member of the group saves and restores the group's whole state
  (every member's FMU state and the integrator's time); the others return no state.
"""
from __future__ import annotations

from typing import Dict, List, Optional, Sequence

from .checking import Capabilities
from .errors import CosimError, FmiCallError
from .instance import CALLS, Instance


def me_capabilities(md) -> Capabilities:
    me = md.modelExchange
    return Capabilities(can_get_and_set_state=bool(getattr(me, "canGetAndSetFMUstate", False)),
                        can_serialize_state=bool(getattr(me, "canSerializeFMUstate", False)),
                        can_interpolate_inputs=False, max_output_derivative_order=0,
                        can_handle_variable_step=True,
                        provides_directional_derivatives=bool(getattr(me, "providesDirectionalDerivative", False)))


class MEDriver:
    """The group and its members for one run."""

    def __init__(self, rtol: Optional[float] = None):
        self.members: List["MEMember"] = []
        self.rtol = rtol
        self.group = None
        self.values: Dict[str, Dict[str, object]] = {}
        self.started = False
        self.stepped_to: Optional[float] = None
        self.start = self.stop = 0.0
        self.seq: Sequence[Instance] = ()

    def add(self, member: "MEMember") -> None:
        self.members.append(member)
        self.values[member.name] = {}

    def build(self, connections) -> None:
        """``connections``: (src, src_var, dst, dst_var, factor, offset) between ME members."""
        from .modelexchange import MEGroup
        try:
            self.group = MEGroup([(m.name, m.model.md, m.unzipdir) for m in self.members], connections,
                                 rtol=self.rtol)
        except CosimError as exc:
            raise FmiCallError(self.members[0].name, "fmi2Instantiate", None, None,
                               message=str(exc)) from None

    def _guard(self, fn, function: str, t: Optional[float], *args):
        try:
            return fn(*args)
        except FmiCallError:
            raise
        except CosimError as exc:
            names = [m.name for m in self.members]
            who = next((n for n in names if f"'{n}'" in str(exc) or str(exc).startswith(n)), names[0])
            raise FmiCallError(who, function, None, t, message=str(exc)) from None

    def ensure_initialized(self) -> None:
        if self.started:
            return
        self.started = True
        for m in self.members:          # inputs from outside the group, as set so far
            for var, value in m.pending.items():
                self.values[m.name][var] = value
            m.pending = {}
        self._guard(self.group.initialize, "fmi2ExitInitializationMode", self.start, self.start, self.stop,
                    self.values)

    def step(self, t: float, h: float) -> None:
        if self.stepped_to is not None and abs(self.stepped_to - (t + h)) <= 1e-12 * max(1.0, abs(t)):
            return
        for m in self.members:
            m.push_inputs(t)
        self._guard(self.group.do_step, "fmi2DoStep", t, t, h)
        self.stepped_to = t + h
        if self.group.ended_by:
            from .instance import TerminationRequest
            who = self.group.ended_by.get("member", self.members[0].name)
            raise TerminationRequest(who, t, self.group.ended_by.get("time"))


class MEMember(Instance):
    """One ME component of the group, with the instance API."""

    def __init__(self, name: str, model, unzipdir: str, driver: MEDriver, recorded=None):
        super().__init__(name, model, unzipdir, recorded)
        self.driver = driver
        self.capabilities = me_capabilities(model.md)
        self.pending: Dict[str, object] = {}
        self.seq = ()
        driver.add(self)

    def instantiate(self, callbacks=None) -> None:
        d = self.driver
        if d.group is None:
            raise CosimError("ME members: the group was not built")
        if self is d.members[0]:
            d._guard(d.group.instantiate, "fmi2Instantiate", None)
        self.c = True

    def _bind(self, f) -> None:
        pass

    def enter_initialization(self, start: float, stop: float) -> None:
        self.driver.start, self.driver.stop = start, stop

    def set_value(self, var, value) -> None:
        self.driver.values[self.name][var.name] = value

    def exit_initialization(self) -> None:
        self.driver.ensure_initialized()
        self.read_outputs()

    def terminate(self) -> None:
        if self is self.driver.members[0] and self.driver.started:
            self.driver.group.terminate()

    def free(self) -> None:
        if self is self.driver.members[0]:
            self.driver.group.free()
        self.c = None

    def termination_time(self) -> Optional[float]:
        return None

    def call(self, function: str, *args, t: Optional[float] = None) -> int:
        raise NotImplementedError("an ME member's FMI calls are the group's")

    def time_calls(self) -> None:
        pass

    # -- the exchange
    def set_inputs(self, seq, t: Optional[float] = None) -> None:
        self.seq = seq
        if not self.input_names:
            return
        vals = self.source_values(seq)
        if not self.driver.started:
            for name, v in zip(self.input_names, vals):
                self.pending[name] = v
            return
        for name, v in zip(self.input_names, vals):
            self.driver._guard(self.driver.group.set_input, CALLS[self.fmi3]["set_real"], t, self.name, name, v)

    def push_inputs(self, t: float) -> None:
        if self.seq:
            self.set_inputs(self.seq, t)

    def set_real_inputs(self, values, t: Optional[float] = None) -> None:
        for name, v in zip(self.input_names, values):
            self.driver._guard(self.driver.group.set_input, CALLS[self.fmi3]["set_real"], t, self.name, name, v)

    set_input_values = set_real_inputs

    def step(self, t: float, h: float) -> None:
        self.driver.step(t, h)

    def read_outputs(self, t: Optional[float] = None) -> None:
        d = self.driver
        d.ensure_initialized()
        get = d.group.get
        self.values = [get(self.name, v.name) for v in self.outputs]

    def get_value(self, var):
        return self.driver.group.get(self.name, var.name)

    # -- rollback: the first member holds the group's state
    def get_state(self, t: Optional[float] = None):
        d = self.driver
        if self is d.members[0]:
            return ("group", d.group.get_state(), d.stepped_to)
        return None

    def set_state(self, state, t: Optional[float] = None) -> None:
        if state is not None:
            _, s, stepped = state
            self.driver.group.set_state(s)
            self.driver.stepped_to = stepped

    def free_state(self, state) -> None:
        if state is not None:
            self.driver.group.free_state(state[1])
