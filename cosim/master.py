"""The master's public names in one place (the implementation lives in small modules, one
concept each; docs/cosim.md):

============================  ===============================================================
``cosim.fmitypes``            FMI variable types, kinds, accessors, conversions
``cosim.fmumodel``            reading an FMU as tools write it, its capabilities and feedthrough
``cosim.checking``            checking a system, overrides
``cosim.graph``               the feedthrough graph, algebraic loops (SCCs), stepping order
``cosim.instance``            one FMU instance, FMI 2 and 3 behind one API: the exchange
``cosim.fmicalls``            the FMI names by version, failures, state and derivative calls
``cosim.approximation``       input approximation (polynomials through the history)
``cosim.coupling``            implicit coupling (fixed point, Aitken, IQN-ILS, Newton)
``cosim.adaptive``            error-controlled communication steps
``cosim.isolation``           FMUs in worker processes
``cosim.virtual``             components the master computes (CSV tables)
``cosim.me_members``          Model Exchange FMUs as instances of one integrated group
``cosim.algorithms``          the algorithm contract and the registered schemes
``cosim.cosimulation``        instantiate, initialize, the run loop (in time), teardown
``cosim.recording``           the recorder contract, the in-memory recorder, CSV cells
``cosim.realtime``            real-time pacing
``cosim.signals``             signals that end a run orderly
``cosim.driver``              ``simulate`` and ``Result``
``cosim.probe``               instantiation in a child process
============================  ===============================================================
"""
from __future__ import annotations

from .algorithms import ALGORITHMS, Algorithm, GaussSeidel, Jacobi, make as make_algorithm, register
from . import adaptive as _adaptive, coupling as _coupling  # noqa: F401 - register their schemes
from .checking import (Capabilities, CheckedSystem, Model, _convert, _Model, _read_model, check_system,
                       convert, parse_overrides, read_model, split_name, zip_problems)
from .cosimulation import CoSimulation
from .driver import Result, _record_filter, _resolve_settings, _sha256, simulate
from .errors import FmiCallError, Phase, RunAborted, Status, StepFailure, _t
from .errors import STATUS_NAMES as STATUS
from .errors import status_label as _status_label
from .fmilog import LOG as _LOG
from .fmilog import CapturedStderr as _CapturedStderr
from .fmilog import LogRouter as _LogRouter
from .fmitypes import (KINDS, accessor as _accessor, is_array, is_fmi3 as _fmi3, kind, kind_of_type,
                       recorded_outputs, size, to_c as _to_c, to_python as _to_python)
from .graph import _algebraic_loop, algebraic_loops, feedthrough_graph, stepping_order, strongly_connected
from .instance import CALLS, Instance, Terminated, TerminationRequest, _Instance, failure
from .probe import _probe_child, probe
from .realtime import RealTime
from .recording import Columns, MemoryRecorder, Recorder, cell
from .signals import Interrupted, Signals, _Signals


def __getattr__(name):
    # a flag that the instance module sets when a pythonfmu binary is loaded: read it live
    if name == "PYTHONFMU_LOADED":
        from . import instance
        return instance.PYTHONFMU_LOADED
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ALGORITHMS", "Algorithm", "GaussSeidel", "Jacobi", "make_algorithm", "register", "Capabilities",
           "CheckedSystem", "Model", "check_system", "convert", "parse_overrides", "read_model", "split_name",
           "zip_problems", "CoSimulation", "Result", "simulate", "FmiCallError", "Phase", "RunAborted", "Status",
           "StepFailure", "STATUS", "KINDS", "is_array", "kind", "kind_of_type", "recorded_outputs", "size",
           "algebraic_loops", "feedthrough_graph", "stepping_order", "strongly_connected", "CALLS", "Instance",
           "TerminationRequest", "Terminated", "failure", "probe", "RealTime", "Columns", "MemoryRecorder", "Recorder", "cell",
           "Interrupted", "Signals"]
