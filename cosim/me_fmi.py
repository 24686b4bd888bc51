"""One Model Exchange FMU instance behind one interface for FMI 2 and FMI 3.

Every FMI-version difference the ME group needs is in the table ``CALLS`` and in the typed
get/set below; nothing else in ``cosim.modelexchange`` looks at the version. The calling
sequence follows FMI 2.0.4 §3.2.3 (state machine of Model Exchange) and FMI 3.0 §3.3
(Model Exchange: Initialization, Event, Continuous-Time mode)."""
from __future__ import annotations

from ctypes import c_double, c_size_t
from typing import Any, Dict, List, Optional

import numpy as np

from .errors import CosimError

# role -> (FMI 2 function, FMI 3 function) as fmpy names them
CALLS = {
    "set_time": ("fmi2SetTime", "fmi3SetTime"),
    "set_x": ("fmi2SetContinuousStates", "fmi3SetContinuousStates"),
    "get_x": ("fmi2GetContinuousStates", "fmi3GetContinuousStates"),
    "get_dx": ("fmi2GetDerivatives", "fmi3GetContinuousStateDerivatives"),
    "get_z": ("fmi2GetEventIndicators", "fmi3GetEventIndicators"),
    "get_nominals": ("fmi2GetNominalsOfContinuousStates", "fmi3GetNominalsOfContinuousStates"),
    "enter_event": ("fmi2EnterEventMode", "fmi3EnterEventMode"),
    "update_discrete": ("fmi2NewDiscreteStates", "fmi3UpdateDiscreteStates"),
    "enter_ct": ("fmi2EnterContinuousTimeMode", "fmi3EnterContinuousTimeMode"),
    "completed_step": ("fmi2CompletedIntegratorStep", "fmi3CompletedIntegratorStep"),
    "enter_init": ("fmi2EnterInitializationMode", "fmi3EnterInitializationMode"),
    "exit_init": ("fmi2ExitInitializationMode", "fmi3ExitInitializationMode"),
    "get_state": ("fmi2GetFMUstate", "fmi3GetFMUState"),
    "set_state": ("fmi2SetFMUstate", "fmi3SetFMUState"),
    "free_state": ("fmi2FreeFMUstate", "fmi3FreeFMUState"),
    "terminate": ("fmi2Terminate", "fmi3Terminate"),
    "free": ("fmi2FreeInstance", "fmi3FreeInstance"),
}
# FMI type -> fmpy getter/setter suffix; FMI 2 Enumeration is an Integer
_FMI2_TYPES = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
               "Boolean": "Boolean", "String": "String"}
_FMI3_TYPES = {t: t for t in ("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32",
                              "UInt32", "Int64", "UInt64", "Boolean", "String", "Binary")}
_FMI3_TYPES["Enumeration"] = "Int64"
REAL_TYPES = {"Real", "Float64", "Float32"}
_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


def _flag(value) -> bool:
    """fmpy copies some FMI 3 attributes as strings."""
    return value in (True, 1, "true", "1")


class Member:
    """An instantiated ME FMU; ``offset_x``/``offset_z`` locate its states and event
    indicators in the group's vectors."""

    def __init__(self, name: str, md, unzip_dir: str, group):
        from fmpy.fmi2 import FMU2Model
        from fmpy.fmi3 import FMU3Model
        if md.modelExchange is None:
            raise CosimError(f"{name}: the FMU has no Model Exchange interface "
                             f"(modelDescription.xml has no <ModelExchange>)")
        self.name, self.md, self.group = name, md, group
        self.v3 = md.fmiVersion.startswith("3")
        cls = FMU3Model if self.v3 else FMU2Model
        self.fmu = cls(guid=md.guid, unzipDirectory=str(unzip_dir),
                       modelIdentifier=md.modelExchange.modelIdentifier, instanceName=name)
        self.vars = {v.name: v for v in md.modelVariables}
        self.nx = self.nz = 0
        self.offset_x = self.offset_z = 0
        self.needs_completed = _flag(getattr(md.modelExchange, "needsCompletedIntegratorStep",
                                             False))
        self.next_event: Optional[float] = None
        self.can_state = _flag(getattr(md.modelExchange, "canGetAndSetFMUstate", False))

    # -- the one place where FMI calls are made and their failures named --------------------
    def call(self, role: str, *args):
        fname = CALLS[role][1 if self.v3 else 0]
        try:
            return getattr(self.fmu, fname)(self.fmu.component, *args)
        except Exception as e:          # fmpy's FMICallException or a ctypes error
            raise self.failure(fname, e) from None

    def failure(self, fname: str, e: Exception) -> CosimError:
        status = getattr(e, "status", None)
        label = _STATUS[status] if isinstance(status, int) and 0 <= status < 6 else str(e)
        return CosimError(f"{self.name}: {fname} failed at t={self.group.time!r} with status "
                          f"{label}" + (f" ({status})" if isinstance(status, int) else ""))

    def instantiate(self, logging_on: bool):
        try:
            self.fmu.instantiate(loggingOn=logging_on)
        except Exception as e:
            raise CosimError(f"{self.name}: {'fmi3InstantiateModelExchange' if self.v3 else 'fmi2Instantiate'}"
                             f" failed ({e})") from None

    def count(self):
        """Numbers of continuous states and event indicators (FMI 3 asks the instance: they may
        depend on structural parameters)."""
        if self.v3:
            try:
                self.nx = self.fmu.getNumberOfContinuousStates()
                self.nz = self.fmu.getNumberOfEventIndicators()
            except Exception as e:
                raise self.failure("fmi3GetNumberOfContinuousStates", e) from None
        else:
            self.nx = self.md.numberOfContinuousStates
            self.nz = self.md.numberOfEventIndicators

    # -- modes ---------------------------------------------------------------------------------
    def enter_init(self, tol: Optional[float], start: float, stop: Optional[float]):
        if self.v3:
            try:
                self.fmu.enterInitializationMode(tolerance=tol, startTime=start, stopTime=stop)
            except Exception as e:
                raise self.failure("fmi3EnterInitializationMode", e) from None
        else:
            try:
                self.fmu.setupExperiment(tolerance=tol, startTime=start, stopTime=stop)
            except Exception as e:
                raise self.failure("fmi2SetupExperiment", e) from None
            self.call("enter_init")

    def update_discrete(self):
        """(new discrete states needed, terminate, nominals changed, values changed,
        next event time or None)."""
        fname = CALLS["update_discrete"][1 if self.v3 else 0]
        try:
            r = self.fmu.updateDiscreteStates() if self.v3 else self.fmu.newDiscreteStates()
        except Exception as e:
            raise self.failure(fname, e) from None
        need, term, nom, val, defined, tnext = r
        self.next_event = float(tnext) if defined else None
        return bool(need), bool(term), bool(nom), bool(val)

    def completed_step(self):
        """(enter event mode, terminate) after an accepted integrator step."""
        fname = CALLS["completed_step"][1 if self.v3 else 0]
        try:
            a, b = self.fmu.completedIntegratorStep(True)
        except Exception as e:
            raise self.failure(fname, e) from None
        return bool(a), bool(b)

    # -- continuous-time vectors (views into the group's arrays) -------------------------------
    def set_time(self, t: float):
        self.call("set_time", c_double(t))

    def set_x(self, x: np.ndarray):
        if self.nx:
            self.call("set_x", x.ctypes.data_as(_PD), c_size_t(self.nx))

    def get_x(self, out: np.ndarray):
        if self.nx:
            self.call("get_x", out.ctypes.data_as(_PD), c_size_t(self.nx))

    def get_dx(self, out: np.ndarray):
        if self.nx:
            self.call("get_dx", out.ctypes.data_as(_PD), c_size_t(self.nx))

    def get_z(self, out: np.ndarray):
        if self.nz:
            self.call("get_z", out.ctypes.data_as(_PD), c_size_t(self.nz))

    def get_nominals(self, out: np.ndarray):
        if self.nx:
            self.call("get_nominals", out.ctypes.data_as(_PD), c_size_t(self.nx))

    # -- typed values -------------------------------------------------------------------------
    def variable(self, name: str):
        v = self.vars.get(name)
        if v is None:
            raise CosimError(f"{self.name}: no variable {name!r} in its modelDescription.xml")
        return v

    def _suffix(self, v) -> str:
        table = _FMI3_TYPES if self.v3 else _FMI2_TYPES
        s = table.get(v.type)
        if s is None:
            raise CosimError(f"{self.name}.{v.name}: variables of type {v.type} cannot be read "
                             f"or set by the ME group")
        return s

    def size(self, v) -> int:
        """Number of elements of an FMI 3 array variable (1 for a scalar); a dimension is a
        literal ``start`` or the current value of a structural parameter."""
        n = 1
        for d in getattr(v, "dimensions", None) or []:
            if d.start not in (None, ""):
                n *= int(d.start)
            else:
                n *= int(self.fmu.getUInt64([d.valueReference])[0])
        return n

    def get(self, v) -> Any:
        s = self._suffix(v)
        n = self.size(v) if self.v3 else 1
        try:
            vals = getattr(self.fmu, "get" + s)([v.valueReference], *([n] if self.v3 else []))
        except Exception as e:
            raise self.failure(("fmi3Get" if self.v3 else "fmi2Get") + s, e) from None
        if s == "String":
            vals = [x.decode() if isinstance(x, bytes) else x for x in vals]
        return vals[0] if n == 1 and not getattr(v, "dimensions", None) else list(vals)

    def set(self, v, value):
        s = self._suffix(v)
        vals = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
        if s == "String":
            vals = [x.encode() if isinstance(x, str) else x for x in vals]
        elif s == "Boolean":
            vals = [bool(x) for x in vals]
        elif s not in ("Real", "Float64", "Float32", "Binary"):
            vals = [int(x) for x in vals]
        else:
            vals = [float(x) for x in vals] if s != "Binary" else vals
        try:
            getattr(self.fmu, "set" + s)([v.valueReference], vals)
        except Exception as e:
            raise self.failure(("fmi3Set" if self.v3 else "fmi2Set") + s, e) from None

    # -- FMU state -----------------------------------------------------------------------------
    def get_state(self):
        if not self.can_state:
            raise CosimError(f"{self.name}: cannot save its state (canGetAndSetFMUstate is not "
                             f"true in its modelDescription.xml)")
        fname = CALLS["get_state"][1 if self.v3 else 0]
        try:
            return self.fmu.getFMUState() if self.v3 else self.fmu.getFMUstate()
        except Exception as e:
            raise self.failure(fname, e) from None

    def set_state(self, s):
        fname = CALLS["set_state"][1 if self.v3 else 0]
        try:
            self.fmu.setFMUState(s) if self.v3 else self.fmu.setFMUstate(s)
        except Exception as e:
            raise self.failure(fname, e) from None

    def free_state(self, s):
        fname = CALLS["free_state"][1 if self.v3 else 0]
        try:
            self.fmu.freeFMUState(s) if self.v3 else self.fmu.freeFMUstate(s)
        except Exception as e:
            raise self.failure(fname, e) from None


from ctypes import POINTER  # noqa: E402
_PD = POINTER(c_double)


def output_dependencies(md) -> Dict[str, Optional[List[str]]]:
    """Output name -> names of the variables it depends on (None: undeclared, i.e. on all
    inputs, FMI 2.0.4 §2.2.8 / FMI 3.0 §2.4.8)."""
    out = {}
    for u in md.outputs:
        out[u.variable.name] = (None if u.dependencies is None
                                else [d.name for d in u.dependencies])
    return out
