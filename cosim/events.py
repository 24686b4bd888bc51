"""FMI 3 Co-Simulation in Event Mode: events handled by the master at the time they happen,
and the FMU's next time event announced to the run loop.

An FMI 3 CS FMU that declares ``hasEventMode="true"`` is instantiated with
``eventModeUsed = fmi3True`` (unless the run says ``event_mode="off"``). Then (FMI 3.0,
section 4.2 "Co-Simulation", state machine of Fig. 42):

1. after ``fmi3ExitInitializationMode`` the FMU is in Event Mode: the master calls
   ``fmi3UpdateDiscreteStates`` until ``discreteStatesNeedUpdate`` is false, then
   ``fmi3EnterStepMode``;
2. a ``fmi3DoStep`` that returns ``eventHandlingNeeded = fmi3True`` ends with the FMU waiting
   at the step's end (``lastSuccessfulTime``) for the same event iteration:
   ``fmi3EnterEventMode``, ``fmi3UpdateDiscreteStates`` until settled, ``fmi3EnterStepMode``,
   with the inputs the step was taken with (the event is this FMU's own: the other FMUs'
   outputs at that instant come after it, one communication step later; an event iteration
   across FMUs, superdense time, is not done);
3. every ``fmi3UpdateDiscreteStates`` reports ``nextEventTimeDefined`` / ``nextEventTime``:
   ``next_event_time(t)`` gives it to the run loop, which ends a variable step there exactly
   (``CoSimulation.next_event``); fixed-step schemes keep their grid and the FMU handles the
   event at the end of the step it falls in;
4. ``terminateSimulation`` from an event iteration ends the run orderly at that time, as the
   same flag from ``fmi3DoStep`` does.

The next event time belongs to the FMU's state: ``get_state`` keeps it with the handle and
``set_state`` brings it back, so a rolled-back step does not forget an event it passed.
An event iteration that does not settle in ``max_event_iterations`` calls is one error naming
the FMU and the time.
"""
from __future__ import annotations

import ctypes
import math
import os
from typing import Optional

from .errors import FmiCallError, _t

EVENT_MODES = ("auto", "off")


class EventMode:
    """Mixed into :class:`cosim.instance.Instance` (before :class:`cosim.fmicalls.FmiCalls`)."""

    use_event_mode = "auto"        # "auto": where the FMU declares hasEventMode; "off": never
    event_mode = False             # eventModeUsed for this instance (decided at instantiation)
    next_event: Optional[float] = None
    events_handled = 0
    max_event_iterations = 100
    notes: tuple = ()              # what the run should say about this instance (Instance: a list of its own)

    def wants_event_mode(self) -> bool:
        """FMI 3 CS with hasEventMode, and the run did not turn event mode off."""
        cs = getattr(self.model.md, "coSimulation", None)
        return bool(self.fmi3 and self.use_event_mode != "off" and getattr(cs, "hasEventMode", False))

    def _instantiate3(self, env) -> None:
        """fmi3InstantiateCoSimulation with the router's instanceEnvironment token and logger
        (fmpy's FMU3Slave.instantiate passes no environment), eventModeUsed where wanted, no
        early return. An FMU that declares hasEventMode and then refuses eventModeUsed (the
        Reference FMUs' Roberts does) is instantiated again without it, with a note."""
        from fmpy.fmi3 import fmi3IntermediateUpdateCallback
        token, logger = env
        self.fmu.logMessage = logger
        self.fmu.intermediateUpdate = fmi3IntermediateUpdateCallback()
        md = self.model.md
        res = os.path.join(self.fmu.unzipDirectory, "resources") + os.path.sep

        def make(event_mode: bool):
            return self.fmu.fmi3InstantiateCoSimulation(
                self.name.encode("utf-8"), (md.guid or "").encode("utf-8"), res.encode("utf-8"),
                False, True, event_mode, False, (ctypes.c_uint * 0)(), 0, ctypes.c_void_p(token),
                logger, self.fmu.intermediateUpdate)
        self.event_mode = self.wants_event_mode()
        n_logs, n_errors = len(self.logs), self.n_errors
        self.fmu.component = make(self.event_mode)
        if not self.fmu.component and self.event_mode:
            why = self.last_error() or "it returned no instance"
            del self.logs[n_logs:]
            self.n_errors = n_errors
            self.event_mode = False
            self.fmu.component = make(False)
            if self.fmu.component:
                self.notes.append(f"component {self.name!r} declares hasEventMode but refused eventModeUsed "
                                  f"({why}): it runs without Event Mode")
        if not self.fmu.component:
            raise RuntimeError("NULL instance")

    def update_discrete_states(self, t: float) -> None:
        """fmi3UpdateDiscreteStates until ``discreteStatesNeedUpdate`` is false; the next
        event time (or None) kept; ``terminateSimulation`` recorded as a stop request at t."""
        need, term, nominals, values, defined = (ctypes.c_bool() for _ in range(5))
        nxt = ctypes.c_double()
        refs = [ctypes.byref(x) for x in (need, term, nominals, values, defined, nxt)]
        for _ in range(self.max_event_iterations):
            self.call("fmi3UpdateDiscreteStates", *refs, t=t)
            if term.value:
                self.stop_requested = t
                break
            if not need.value:
                break
        else:
            raise FmiCallError(self.name, "fmi3UpdateDiscreteStates", None, t, prefix="fmi3",
                               message=f"component {self.name!r}: its event iteration at t={_t(t)} did not settle "
                                       f"in {self.max_event_iterations} fmi3UpdateDiscreteStates calls "
                                       "(discreteStatesNeedUpdate stays true)")
        self.next_event = float(nxt.value) if defined.value and math.isfinite(nxt.value) else None

    def exit_initialization(self) -> None:
        """fmi3ExitInitializationMode, then, in event mode, the initial event iteration and
        fmi3EnterStepMode."""
        self.call(self.fn["exit_initialization"])
        if self.event_mode:
            t0 = getattr(self, "start_time", 0.0)
            self.update_discrete_states(t0)
            if self.stop_requested is None:
                self.call("fmi3EnterStepMode", t=t0)

    def handle_event(self, t: float) -> None:
        """The event a doStep ended with (eventHandlingNeeded) at time t."""
        self.call("fmi3EnterEventMode", t=t)
        self.events_handled += 1
        self.update_discrete_states(t)
        if self.stop_requested is None:
            self.call("fmi3EnterStepMode", t=t)

    def next_event_time(self, t: float) -> Optional[float]:
        """The FMU's announced next time event after t (event mode only), else None."""
        te = self.next_event
        return te if te is not None and te > t else None

    def get_state(self, t: Optional[float] = None):
        state = super().get_state(t)
        state.next_event = self.next_event
        return state

    def set_state(self, state, t: Optional[float] = None) -> None:
        super().set_state(state, t)
        if hasattr(state, "next_event"):
            self.next_event = state.next_event
