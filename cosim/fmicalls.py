"""What an instance calls outside the exchange's hot path, FMI 2 and FMI 3 from one table:
the FMI function names by version (``CALLS``), the failure builder, and the mixin of calls
that algorithms and recorders add to the exchange (any variable's value, the termination
request, FMU state, input and output derivatives)."""
from __future__ import annotations

import ctypes
import math
import os
from typing import List, Optional, Sequence

from .errors import FmiCallError, _t
from .fmitypes import accessor, is_array, size, to_python

# The FMI functions an instance calls, by version: one table instead of two code paths.
CALLS = {
    False: dict(step="fmi2DoStep", set_real="fmi2SetReal", get_real="fmi2GetReal",
                get_state="fmi2GetFMUstate", set_state="fmi2SetFMUstate", free_state="fmi2FreeFMUstate",
                set_input_derivatives="fmi2SetRealInputDerivatives",
                get_output_derivatives="fmi2GetRealOutputDerivatives",
                directional_derivative="fmi2GetDirectionalDerivative",
                exit_initialization="fmi2ExitInitializationMode", terminate="fmi2Terminate",
                instantiate="fmi2Instantiate"),
    True: dict(step="fmi3DoStep", set_real="fmi3SetFloat64", get_real="fmi3GetFloat64",
               get_state="fmi3GetFMUState", set_state="fmi3SetFMUState", free_state="fmi3FreeFMUState",
               set_input_derivatives="fmi3SetInputDerivatives",
               get_output_derivatives="fmi3GetOutputDerivatives",
               directional_derivative="fmi3GetDirectionalDerivative",
               exit_initialization="fmi3ExitInitializationMode", terminate="fmi3Terminate",
               instantiate="fmi3InstantiateCoSimulation"),
}



class TerminationRequest(Exception):
    """An FMU asked to end the simulation (FMI 2: fmi2DoStep returned fmi2Discard and
    fmi2GetBooleanStatus(fmi2Terminated) is true; FMI 3: fmi3DoStep set terminateSimulation).
    Not a failure: the run ends orderly after recording the outputs at ``t_end``."""

    def __init__(self, component: str, t: Optional[float], t_end: Optional[float]):
        super().__init__(f"component {component!r} requested termination at t="
                         f"{_t(t_end) if t_end is not None and math.isfinite(t_end) else _t(t)}")
        self.component, self.t, self.t_end = component, t, t_end


# the name before TerminationRequest, still accepted (deprecated): "terminated" also named an
# instance's state and a result's record, so the request got a name of its own
Terminated = TerminationRequest


def failure(inst, function: str, st: int, t: Optional[float] = None) -> Exception:
    """The one builder of failures for an FMI call that returned ``st``; a doStep that
    ended because the FMU asks to terminate gives ``TerminationRequest`` instead."""
    if function.endswith("DoStep") and st == 2:
        t_end = inst.termination_time()
        if t_end is not None:
            return TerminationRequest(inst.name, t, t_end)
    return FmiCallError(inst.name, function, st, t, inst.last_error(), inst.prefix)


def _load_reason(exc: Exception) -> str:
    """dlopen's reason, naming the missing library: 'libblas.so.3: cannot open shared object
    file: No such file or directory' (fmpy says "Failed to load shared library <path>. " first)."""
    import re
    text = str(exc).strip()
    m = re.match(r"Failed to load shared library (.+?\.(?:so|dll|dylib))\. (.*)", text, re.S)
    if m:
        return f"{os.path.basename(m.group(1))} needs {m.group(2).strip()}" if ": cannot open shared object" in m.group(2) \
            else f"{os.path.basename(m.group(1))}: {m.group(2).strip()}"
    return text.splitlines()[-1] if text else type(exc).__name__


class FmiCalls:
    """Mixed into :class:`cosim.instance.Instance`: calls through ``self.call`` (the status
    funnel) with the names of ``self.fn`` (this instance's FMI version)."""

    def get_value(self, var):
        """Any variable's current value (locals, states, parameters too), as Python."""
        getter, _, ct = accessor(self.fmi3, var.type)
        n = size(var, self.model.vars) if is_array(var) else 1
        vr = (ctypes.c_uint * 1)(var.valueReference)
        arr = (ct * max(1, n))()
        if self.fmi3:
            if var.type == "Binary":
                sizes = (ctypes.c_size_t * max(1, n))()
                self.call(getter, vr, 1, sizes, arr, n)
                vals = [to_python("Binary", arr[i], sizes[i]) for i in range(n)]
            else:
                self.call(getter, vr, 1, arr, n)
                vals = [to_python(var.type, arr[i]) for i in range(n)]
        else:
            self.call(getter, vr, 1, arr)
            vals = [to_python(var.type, arr[0])]
        return tuple(vals) if is_array(var) else vals[0]

    def termination_time(self) -> Optional[float]:
        """The time at which this instance asked to end the simulation, or None.

        FMI 2: fmi2Terminated after an fmi2Discard, unless the FMU logged an error (status
        fmi2Error or worse: a failure carrying that message) or was generated by pythonfmu:
        its 0.7.0 binary reports fmi2Terminated true after *every* refused step (a slave's
        do_step returning False), and a pythonfmu slave has no other way to refuse a step
        nor any way to ask to terminate, so its Discard is a failure."""
        if self.fmi3:
            return self.stop_requested
        if self.n_errors or (self.model.md.generationTool or "").lower().startswith("pythonfmu"):
            return None
        from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated
        flag, t_last = ctypes.c_int(0), ctypes.c_double(float("nan"))
        f = self.fmu._functions
        try:
            if f["fmi2GetBooleanStatus"](self.c, fmi2Terminated, ctypes.byref(flag)) > 1 or not flag.value:
                return None
            if f["fmi2GetRealStatus"](self.c, fmi2LastSuccessfulTime, ctypes.byref(t_last)) > 1:
                t_last.value = float("nan")
        except Exception:  # noqa: BLE001 - an FMU without the status functions
            return None
        return t_last.value

    def _state_ref(self):
        return ctypes.c_void_p()

    def get_state(self, t: Optional[float] = None):
        """Save the FMU's state (fmi2GetFMUstate / fmi3GetFMUState): a handle for set_state."""
        state = self._state_ref()
        self.call(self.fn["get_state"], ctypes.byref(state), t=t)
        return state

    def set_state(self, state, t: Optional[float] = None) -> None:
        """Restore a saved state (the outputs in ``values`` are not re-read: call read_outputs)."""
        self.call(self.fn["set_state"], state, t=t)

    def free_state(self, state) -> None:
        if state is not None and state.value:
            self.call(self.fn["free_state"], ctypes.byref(state))

    def set_input_derivatives(self, order: int, values: Sequence[float], t: Optional[float] = None) -> None:
        """The ``order``-th time derivatives of the connected Real inputs at the step's start
        (fmi2SetRealInputDerivatives / fmi3SetInputDerivatives)."""
        n = self.n_in
        orders = (ctypes.c_int * max(1, n))(*([order] * n))
        vals = (ctypes.c_double * max(1, n))(*values)
        if self.fmi3:
            self.call(self.fn["set_input_derivatives"], self.in_vr, n, orders, vals, n, t=t)
        else:
            self.call(self.fn["set_input_derivatives"], self.in_vr, n, orders, vals, t=t)

    def directional_derivative(self, outputs: Sequence[int], inputs: Sequence[int], seed: Sequence[float],
                               t: Optional[float] = None) -> List[float]:
        """The derivatives of the Real outputs ``outputs`` (indices into ``self.outputs``) along
        ``seed`` on the connected inputs ``inputs`` (indices into ``input_names``), at the FMU's
        current point (fmi2GetDirectionalDerivative / fmi3GetDirectionalDerivative)."""
        nz, nk = len(outputs), len(inputs)
        unknowns = (ctypes.c_uint * max(1, nz))(*[self.out_vr[i] for i in outputs])
        knowns = (ctypes.c_uint * max(1, nk))(*[self.in_vr[j] for j in inputs])
        dv = (ctypes.c_double * max(1, nk))(*seed)
        dz = (ctypes.c_double * max(1, nz))()
        if self.fmi3:
            self.call(self.fn["directional_derivative"], unknowns, nz, knowns, nk, dv, nk, dz, nz, t=t)
        else:
            self.call(self.fn["directional_derivative"], unknowns, nz, knowns, nk, dv, dz, t=t)
        return dz[:nz]

    def get_output_derivatives(self, order: int, t: Optional[float] = None) -> List[float]:
        """The ``order``-th time derivatives of the Real outputs (fast path) at the end of the
        last step (fmi2GetRealOutputDerivatives / fmi3GetOutputDerivatives)."""
        n = self.n_out
        orders = (ctypes.c_int * max(1, n))(*([order] * n))
        vals = (ctypes.c_double * max(1, n))()
        if self.fmi3:
            self.call(self.fn["get_output_derivatives"], self.out_vr, n, orders, vals, n, t=t)
        else:
            self.call(self.fn["get_output_derivatives"], self.out_vr, n, orders, vals, t=t)
        return vals[:n]

