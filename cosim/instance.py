"""One FMU instance, FMI 2 or FMI 3 behind one API.

The run's whole exchange goes through three methods, written once:

- ``set_inputs(seq, t)``: each connected input from its source's current output
  (``factor * value + offset`` for Real; other kinds copied), one Set call per type;
- ``step(t, h)``: doStep;
- ``read_outputs(t)``: the recorded outputs into ``values``.

and the rest of what algorithms need: ``get_state``/``set_state``/``free_state`` (rollback),
``set_input_derivatives``/``get_output_derivatives`` (input approximation), the FMU's
``capabilities``, ``set_real_inputs`` (values an algorithm computed itself) and
``input_values`` (what ``set_inputs`` would set). Every call that fails raises
:class:`FmiCallError` naming the component, the function (with the FMU's FMI version:
``fmi3SetFloat64``, not ``fmi2SetReal``), the status and the time; a doStep that ends because
the FMU asks to terminate raises :class:`TerminationRequest` instead.

An instance whose outputs are all scalar Real (Float64) and whose connected inputs are all
Real takes the fast path: one Get/SetReal per step into prepared ctypes arrays (``fast_out`` /
``fast_in`` say whether the outputs / the inputs take it; ``n_out`` / ``n_in`` count them either
way). Any other instance reads and sets through typed groups (``getters`` / ``setters``).
"""
from __future__ import annotations

import ctypes
import os
import time as _time
from typing import List, Optional, Sequence, Tuple

from .errors import FmiCallError
from .events import EventMode
from .fmicalls import CALLS, FmiCalls, Terminated, TerminationRequest, _load_reason, failure  # noqa: F401 - re-exported
from .fmilog import CapturedStderr
from .fmitypes import accessor, is_array, is_fmi3, kind, recorded_outputs, size, to_c, to_python

# Set once a pythonfmu binary was instantiated in this process: its exit-time destructor
# reads freed memory (docs/reliability.md, "pythonfmu at process exit"); the command line
# then leaves with os._exit after writing and flushing everything.
PYTHONFMU_LOADED = False


class Instance(EventMode, FmiCalls):
    """One FMU instance (FMI 2 or FMI 3); see the module's docstring for its API."""

    # defaults (also for instances made without __init__, as the tests' fakes are)
    fmi3, prefix, n_errors, stop_requested = False, "fmi2", 0, None
    getters: list = []
    setters: list = []
    no_set_prior = 1          # doStep's noSetFMUStatePriorToCurrentPoint: 0 once rollback may happen

    def __init__(self, name: str, model, unzipdir: str, recorded: Optional[list] = None):
        self.name = name
        self.model = model
        md = model.md
        self.fmi3 = is_fmi3(md)
        self.prefix = "fmi3" if self.fmi3 else "fmi2"
        self.fn = CALLS[self.fmi3]
        self.capabilities = getattr(model, "capabilities", None)
        self.unzipdir = unzipdir
        self.fmu = None              # the fmpy slave, made (its binary loaded) by instantiate
        self.c = None
        self.logs: List[Tuple[int, str]] = []
        self.notes: List[str] = []     # warnings for the run (cosim.events: an event mode refused)
        # what is read after each step: the outputs, and variables recorded besides (cosim.fmitypes.recorded_variables)
        self.outputs = list(recorded) if recorded is not None else recorded_outputs(md)
        self.out_index = {v.name: i for i, v in enumerate(self.outputs)}
        self.sizes = [size(v, model.vars) for v in self.outputs]
        real = "Float64" if self.fmi3 else "Real"
        n = len(self.outputs)
        self.n_out = n
        # one GetReal into out_vals: every output a scalar Real (an instance with none reads nothing)
        self.fast_out = n > 0 and all(v.type == real and not is_array(v) for v in self.outputs)
        self.out_vr = (ctypes.c_uint * max(1, n))(*[v.valueReference for v in self.outputs])
        self.out_vals = (ctypes.c_double * max(1, n))()
        self.values: list = [0.0] * n
        self.getters = []        # typed read groups (not fast_out)
        self.inputs: List[Tuple[int, int, float, float]] = []   # (src position in seq, src output, factor, offset)
        self.input_names: List[str] = []
        self.setters = []        # typed write groups (an input that is not Real)
        self.in_vr = None
        self.in_vals = None
        self.n_in = 0            # connected inputs (wire)
        self.fast_in = False     # one SetReal from in_vals: every connected input Real (and one at least)
        self.initialized = False
        self.cost = 0.0
        self.stop_requested: Optional[float] = None   # FMI 3: terminateSimulation (its time)
        self.n_errors = 0                              # messages logged with fmi2Error/Fatal
        self.calls = 0                                 # doStep calls (counted by algorithms that report them)

    # ------------------------------------------------------------------ logging
    def logger(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        if status >= 3:
            self.n_errors += 1
        self.logs.append((int(status), text))
        if len(self.logs) > 200:
            del self.logs[:100]

    def last_error(self) -> str:
        """The FMU's last error message, on one line."""
        for status, text in reversed(self.logs):
            if status >= 2:
                return " ".join(line.strip() for line in text.splitlines() if line.strip())
        return ""

    # ------------------------------------------------------------------ setup
    def wire(self, in_names: List[str], sources: List[Tuple[int, int, float, float]]):
        """Connect inputs ``in_names`` to ``sources`` (position of the source instance in the
        stepping order, index of its output, factor, offset)."""
        real = "Float64" if self.fmi3 else "Real"
        vars_ = [self.model.vars[n] for n in in_names]
        self.input_names = list(in_names)
        self.sources = list(sources)
        self.input_real = [kind(v) == "Real" for v in vars_]
        self.n_in = len(in_names)
        self.fast_in = bool(vars_) and all(v.type == real for v in vars_)
        if self.fast_in or not vars_:
            self.in_vr = (ctypes.c_uint * max(1, self.n_in))(*[v.valueReference for v in vars_])
            self.in_vals = (ctypes.c_double * max(1, self.n_in))()
            self.inputs = sources
            return
        groups = {}
        for j, (v, src) in enumerate(zip(vars_, sources)):
            groups.setdefault(v.type, []).append((v, src, j))
        self.inputs = []
        for type_, members in groups.items():
            _, setter, ct = accessor(self.fmi3, type_)
            n = len(members)
            vr = (ctypes.c_uint * n)(*[v.valueReference for v, _, _ in members])
            self.setters.append([setter, type_, vr, (ct * n)(), n, [s for _, s, _ in members], setter,
                                 [j for _, _, j in members]])

    def _load(self) -> None:
        """Load the binary (fmpy's FMU2Slave / FMU3Slave)."""
        md = self.model.md
        if self.fmi3:
            from fmpy.fmi3 import FMU3Slave as Slave
        else:
            from fmpy.fmi2 import FMU2Slave as Slave
        # fmpy changes into the binary's folder to load it and does not change back when the
        # load fails: the process would be left in a folder that is deleted with the FMU
        cwd = os.getcwd()
        try:
            self.fmu = Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        finally:
            if os.getcwd() != cwd:
                os.chdir(cwd)

    def instantiate(self, callbacks) -> None:
        global PYTHONFMU_LOADED
        pythonfmu = (self.model.md.generationTool or "").lower().startswith("pythonfmu")
        if pythonfmu:
            PYTHONFMU_LOADED = True
        with CapturedStderr() as printed:
            try:
                if self.fmu is None:
                    self._load()
            except Exception as exc:  # noqa: BLE001 - fmpy: "Failed to load shared library ...", or OSError
                raise FmiCallError(self.name, self.fn["instantiate"], None, None,
                                   message=f"component {self.name!r}: cannot load its binary: {_load_reason(exc)}") from None
            try:
                if self.fmi3:
                    self._instantiate3(callbacks)
                else:
                    self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
                failed = False
            except Exception:  # noqa: BLE001 - fmpy raises a plain Exception for a NULL component
                failed = True
        if failed:
            detail = self.last_error()
            extra = printed.last_line()
            if extra and extra not in detail:
                detail = f"{detail} ({extra})" if detail else extra
            raise FmiCallError(self.name, self.fn["instantiate"], None, None,
                               detail or "it returned no instance", self.prefix)
        printed.replay()
        self.c = self.fmu.component
        if pythonfmu:
            from .pythonfmu_exit import remember
            remember(self.fmu)
        self._bind(self.fmu._functions)

    def _bind(self, f) -> None:
        """The raw functions of the hot path with FMI 2's call shapes, and the typed groups."""
        if self.fmi3:
            self._bind3(f)
        else:
            self._do_step, self._get_real, self._set_real = f["fmi2DoStep"], f["fmi2GetReal"], f["fmi2SetReal"]
        if not self.fast_out:
            groups = {}
            for pos, (v, n) in enumerate(zip(self.outputs, self.sizes)):
                groups.setdefault(v.type, []).append((v, pos, n))
            for type_, members in groups.items():
                getter, _, ct = accessor(self.fmi3, type_)
                nv = sum(n for _, _, n in members)
                vr = (ctypes.c_uint * len(members))(*[v.valueReference for v, _, _ in members])
                fn = self._getter(f, getter, type_, nv)
                self.getters.append((fn, getter, type_, vr, (ct * max(1, nv))(),
                                     [(p, n, is_array(v)) for v, p, n in members]))
        for g in self.setters:
            g[0] = self._setter(f, g[6])

    def _bind3(self, f) -> None:
        """FMI 3 functions with the FMI 2 call shapes. fmi3DoStep's terminateSimulation is
        reported as a status above fmi3Warning (one check catches it) and turned into an
        orderly end by ``failure``."""
        raw_step, raw_get, raw_set = f["fmi3DoStep"], f["fmi3GetFloat64"], f["fmi3SetFloat64"]
        ev, term, early = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()
        last = ctypes.c_double()
        refs = (ctypes.byref(ev), ctypes.byref(term), ctypes.byref(early), ctypes.byref(last))
        me = self

        def do_step(c, t, h, no_set_prior):
            st = raw_step(c, t, h, bool(no_set_prior), *refs)
            if term.value and st <= 1:
                me.stop_requested = last.value if early.value else t + h
                return 2
            if early.value and st <= 1:
                me.returned_early = last.value
            if ev.value and st <= 1 and me.event_mode:
                me.handle_event(last.value if early.value else t + h)
                if me.stop_requested is not None:
                    return 2
            return st
        self._do_step = do_step
        self._get_real = lambda c, vr, n, vals: raw_get(c, vr, n, vals, n)
        self._set_real = lambda c, vr, n, vals: raw_set(c, vr, n, vals, n)

    def _getter(self, f, name: str, type_: str, nv: int):
        raw = f[name]
        if not self.fmi3:
            return raw
        if type_ == "Binary":
            sizes = (ctypes.c_size_t * max(1, nv))()
            self.binary_sizes = sizes
            return lambda c, vr, n, vals: raw(c, vr, n, sizes, vals, nv)
        return lambda c, vr, n, vals: raw(c, vr, n, vals, nv)

    def _setter(self, f, name: str):
        raw = f[name]
        if not self.fmi3:
            return raw
        return lambda c, vr, n, vals: raw(c, vr, n, vals, n)

    # ------------------------------------------------------------------ calls outside the hot path
    def call(self, function: str, *args, t: Optional[float] = None) -> int:
        """The funnel: call the raw FMI ``function`` on this instance and check its status."""
        st = self.fmu._functions[function](self.c, *args)
        if st > 1:
            raise failure(self, function, st, t)
        return st

    def set_value(self, var, value) -> None:
        _, setter, ct = accessor(self.fmi3, var.type)
        n = size(var, self.model.vars) if is_array(var) else 1
        vals = value if isinstance(value, (list, tuple)) else [value] * max(1, n)
        vr = (ctypes.c_uint * 1)(var.valueReference)
        arr = (ct * len(vals))(*[to_c(var.type, x) for x in vals])
        if self.fmi3:
            self.call(setter, vr, 1, arr, len(vals))
        else:
            self.call(setter, vr, 1, arr)

    tolerance: Optional[float] = None     # the relative tolerance handed to the FMU (None: not defined)

    def enter_initialization(self, start: float, stop: float) -> None:
        """setupExperiment (FMI 2) and enter initialization mode, stop time defined, and the
        relative tolerance for the FMU's own solver when the run defines one."""
        tol = self.tolerance
        self.start_time = start
        on, value = (tol is not None), (float(tol) if tol is not None else 0.0)
        if self.fmi3:
            self.call("fmi3EnterInitializationMode", on, value, start, True, stop)
        else:
            self.call("fmi2SetupExperiment", 1 if on else 0, value, start, 1, stop)
            self.call("fmi2EnterInitializationMode")

    def terminate(self) -> None:
        """fmi2Terminate / fmi3Terminate, status not checked (on the way out)."""
        self.fmu._functions[self.fn["terminate"]](self.c)

    def free(self) -> None:
        self.fmu.freeInstance()

    # ------------------------------------------------------------------ the exchange (hot path)
    def set_inputs(self, seq: Sequence["Instance"], t: Optional[float] = None) -> None:
        """Every connected input from the current outputs of ``seq`` (the instances in
        stepping order): ``factor * value + offset`` for Real, other kinds copied."""
        if self.fast_in:
            vals = self.in_vals
            j = 0
            for si, so, f, o in self.inputs:
                vals[j] = f * seq[si].values[so] + o
                j += 1
            st = self._set_real(self.c, self.in_vr, self.n_in, vals)
            if st > 1:
                raise failure(self, self.fn["set_real"], st, t)
            return
        for fn, type_, vr, vals, n, srcs, name, _ in self.setters:
            real = kind(type_) == "Real"
            for j, (si, so, f, o) in enumerate(srcs):
                v = seq[si].values[so]
                vals[j] = to_c(type_, f * v + o if real else v)
            st = fn(self.c, vr, n, vals)
            if st > 1:
                raise failure(self, name, st, t)

    def step(self, t: float, h: float) -> None:
        """doStep from t to t + h."""
        st = self._do_step(self.c, t, h, self.no_set_prior)
        if st > 1:
            raise failure(self, self.fn["step"], st, t)

    def read_outputs(self, t: Optional[float] = None) -> None:
        """The recorded outputs into ``values``."""
        if self.fast_out:
            st = self._get_real(self.c, self.out_vr, self.n_out, self.out_vals)
            if st > 1:
                raise failure(self, self.fn["get_real"], st, t)
            self.values = self.out_vals[:self.n_out]
            return
        values = self.values
        for fn, name, type_, vr, vals, slots in self.getters:
            st = fn(self.c, vr, len(slots), vals)
            if st > 1:
                raise failure(self, name, st, t)
            k = 0
            for pos, n, arr in slots:
                if type_ == "Binary":
                    values[pos] = to_python(type_, vals[k], self.binary_sizes[k])
                elif arr:
                    values[pos] = tuple(to_python(type_, vals[k + i]) for i in range(n))
                else:
                    values[pos] = to_python(type_, vals[k])
                k += n

    # ------------------------------------------------------------------ what algorithms add
    def input_values(self, seq: Sequence["Instance"]) -> List[float]:
        """The Real inputs ``set_inputs`` would set now (fast path only; [] otherwise)."""
        return [f * seq[si].values[so] + o for si, so, f, o in self.inputs] if self.fast_in else []

    def set_real_inputs(self, values: Sequence[float], t: Optional[float] = None) -> None:
        """Set the connected Real inputs (in ``input_names`` order) to ``values``."""
        vals = self.in_vals
        for j, v in enumerate(values):
            vals[j] = v
        st = self._set_real(self.c, self.in_vr, self.n_in, vals)
        if st > 1:
            raise failure(self, self.fn["set_real"], st, t)

    def source_values(self, seq: Sequence["Instance"]) -> list:
        """Every connected input's value now, of any kind, in ``input_names`` order."""
        return [f * seq[si].values[so] + o if real else seq[si].values[so]
                for (si, so, f, o), real in zip(self.sources, self.input_real)]

    def set_input_values(self, values: Sequence[object], t: Optional[float] = None) -> None:
        """Set every connected input (``input_names`` order) to ``values`` (any kind)."""
        if self.fast_in:
            self.set_real_inputs(values, t)
            return
        for fn, type_, vr, vals, n, srcs, name, idx in self.setters:
            for j, i in enumerate(idx):
                vals[j] = to_c(type_, values[i])
            st = fn(self.c, vr, n, vals)
            if st > 1:
                raise failure(self, name, st, t)

    def time_calls(self) -> None:
        """Profile: wrap this instance's own FMI calls with timers (the loop stays the same)."""
        perf = _time.perf_counter
        me = self

        def timed(fn):
            def call(*args):
                t0 = perf()
                st = fn(*args)
                me.cost += perf() - t0
                return st
            return call
        self._do_step = timed(self._do_step)
        self._set_real = timed(self._set_real)
        self._get_real = timed(self._get_real)
        self.getters = [(timed(g[0]),) + tuple(g[1:]) for g in self.getters]
        for g in self.setters:
            g[0] = timed(g[0])


_Instance = Instance   # the name it had
