"""A checked system as running FMU instances, and the run loop.

``with CoSimulation(checked, order, algorithm, start, stop, h) as sim: sim.initialize();
sim.run(record)``. Leaving the block terminates the initialized instances, frees all of them
and deletes the unzipped FMUs, on every way out. The loop works in simulated time: it asks
the algorithm to step from t by at most h_max, records a row whenever t reaches the next
output time, paces each step to the wall clock and reports progress, all by time; a
fixed-step algorithm is driven on the exact grid t_k = start + k*h."""
from __future__ import annotations

import math
import os
import time as _time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from .algorithms import Algorithm, make
from .errors import FmiCallError
from .fmilog import LOG
from .fmitypes import is_array, kind, recorded_variables, settable_instantiated
from .instance import Instance, TerminationRequest
from .recording import Columns
from .signals import Interrupted
from .fmu_folders import FOLDER_PREFIX, clean_stale_folders, unzip  # noqa: F401 - FOLDER_PREFIX, clean_stale_folders: also from here
from .util import no_startup_progress, same_values


class CoSimulation:
    """See the module's docstring. ``algorithm``: a name or an :class:`Algorithm`."""
    output_times = None       # record only at these times (grid points), else every output_interval
    signals: list = []        # system connectors recorded (component, output index, factor, offset)
    tolerance = None          # the relative tolerance handed to the FMUs' solvers
    me = None                 # the Model Exchange group (cosim.me_members), if any
    clock = "grid"            # fixed-step communication times: "grid" (start + k*h) or "sum"

    def __init__(self, checked, order: Sequence[str], algorithm, start: float, stop: float,
                 step: float, profile: bool = False, trace: Optional[Callable[[str], None]] = None,
                 output_interval: Optional[float] = None, isolate: bool = False,
                 step_timeout: Optional[float] = None, stop_flag: Sequence = (),
                 record: Optional[Sequence[str]] = None, me_rtol: Optional[float] = None,
                 output_times: Optional[Sequence[float]] = None, tolerance: Optional[float] = None,
                 event_mode: str = "auto", startup: Optional[Callable[[str, int, int], None]] = None,
                 clock: str = "grid"):
        self.trace = trace or (lambda what: None)
        # startup(what, done, total): after each instance is instantiated / initialized
        self.tick = startup or no_startup_progress
        self.cs = checked
        self.order = list(order)
        self.algorithm: Algorithm = make(algorithm) if isinstance(algorithm, str) else algorithm
        self.start, self.stop, self.h = start, stop, step
        # None with a variable-step algorithm: a row at every accepted step
        self.output_interval = output_interval if output_interval is not None or not self.algorithm.fixed_step else step
        self.profile = profile
        # the watchdog needs the FMUs in worker processes: a step timeout implies isolation
        self.isolate = bool(isolate or step_timeout)
        self.step_timeout, self.stop_flag = step_timeout, stop_flag
        self.instances: Dict[str, Instance] = {}
        self.me = None                      # the Model Exchange group (cosim.me_members), if any
        self.output_times = None if output_times is None else sorted(set(output_times))
        self.tolerance = tolerance
        self.event_mode = event_mode        # FMI 3 CS event mode: "auto" (where declared) or "off" (cosim.events)
        self.clock = clock                  # fixed-step communication times: "grid" (start + k*h) or "sum"
        self.me_rtol = me_rtol
        self.seq: List[Instance] = []
        self.dirs: List[str] = []
        self.keep_alive: list = []         # ctypes callbacks must outlive their instance
        self.costs: Dict[str, float] = {}
        self.steps_done = 0
        self.t = start
        spec = checked.spec
        self.columns = Columns(["time"])
        self.recorded: Dict[str, list] = {}
        self.notes: List[str] = []
        pats = [p.strip() for p in record or () if p.strip()]
        for c in spec.components:
            outs, note = recorded_variables(checked.models[c.name].md, c.name, pats)
            self.recorded[c.name] = outs
            if note:
                self.notes.append(note)
            self.columns += [f"{c.name}.{v.name}" for v in outs]
            self.columns.kinds += ["Array" if is_array(v) else kind(v) for v in outs]
        # the systems' connectors, from the outputs that drive them (factor * value + offset)
        self.signals = []
        taken = set(self.columns)
        for sig in getattr(spec, "signals", None) or ():
            outs = self.recorded.get(sig.component, [])
            pos = next((i for i, v in enumerate(outs) if v.name == sig.variable), None)
            if pos is None or sig.name in taken or kind(outs[pos]) != "Real" or is_array(outs[pos]):
                continue
            taken.add(sig.name)
            self.signals.append((sig.component, pos, sig.factor, sig.offset))
            self.columns.append(sig.name)
            self.columns.kinds.append("Real")
        self.termination_request: Optional[TerminationRequest] = None   # the one that ended the run

    # -- setup
    def __enter__(self) -> "CoSimulation":
        try:
            self._instantiate()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    def _extract(self, source: str, shared: bool = True) -> str:
        """The FMU's folder (:func:`cosim.fmu_folders.unzip`): extracted once per file (instances
        of one FMU share the folder), unless ``shared`` is false (an FMU that can be instantiated
        only once per process gets a copy per instance, each loading its own binary)."""
        if os.path.isdir(source):
            return source
        cache = getattr(self, "_extracted", None)
        if cache is None:
            cache = self._extracted = {}
        key = os.path.realpath(source)
        if not (shared and key in cache):
            cache[key] = unzip(source)
            self.dirs.append(cache[key])
        return cache[key]

    def _instantiate(self) -> None:
        spec = self.cs.spec
        me = None
        for c in spec.components:
            m = self.cs.models[c.name]
            if getattr(c, "kind", "fmu") == "table":
                from .virtual import TableInstance
                self.instances[c.name] = TableInstance(c.name, m, m.table, recorded=self.recorded[c.name])
                continue
            once = bool(getattr(m.md.coSimulation, "canBeInstantiatedOnlyOncePerProcess", False))
            where = self._extract(c.source, shared=(not once or self.isolate) and m.implementation == "CoSimulation")
            if m.implementation == "ModelExchange":
                from .me_members import MEDriver, MEMember
                if me is None:
                    me = self.me = MEDriver(rtol=self.me_rtol)
                self.instances[c.name] = MEMember(c.name, m, where, me, recorded=self.recorded[c.name])
            elif self.isolate:
                from .isolation import ProxyInstance
                self.instances[c.name] = ProxyInstance(c.name, m, where, self.step_timeout, self.stop_flag,
                                                       recorded=self.recorded[c.name])
            else:
                self.instances[c.name] = Instance(c.name, m, where, recorded=self.recorded[c.name])
        idx = {n: i for i, n in enumerate(self.order)}
        self.seq = [self.instances[n] for n in self.order]
        self.col_inst = [self.instances[c.name] for c in spec.components]
        internal = []            # connections between ME members: resolved inside their group
        for inst in self.seq:
            ins, srcs = [], []
            for con in spec.connections:
                if con.end_element == inst.name:
                    src = self.instances[con.start_element]
                    if me is not None and src in me.members and inst in me.members:
                        internal.append((src.name, con.start_connector, inst.name, con.end_connector,
                                         con.factor, con.offset))
                        continue
                    ins.append(con.end_connector)
                    srcs.append((idx[src.name], src.out_index[con.start_connector], con.factor, con.offset))
            inst.wire(ins, srcs)
        if me is not None:
            me.build(internal)
        n = len(self.seq)
        for k, inst in enumerate(self.seq):
            cb = LOG.callbacks(inst)
            self.keep_alive.append(cb)
            self.trace(f"instantiate {inst.name}")
            inst.use_event_mode = self.event_mode
            inst.instantiate(cb)
            self.cs.warnings.extend(getattr(inst, "notes", ()))
            if self.profile:
                inst.time_calls()
            if self.tolerance is not None:
                inst.tolerance = self.tolerance
            self.tick("instantiate", k + 1, n)
        self.algorithm.setup(self)

    def initialize(self) -> None:
        """Set the values an FMU takes before initialization mode (parameters, inputs: fmpy's
        and OMSimulator's order, fmitypes.settable_instantiated), setupExperiment and enter
        initialization, set the others, propagate the inputs through direct feedthrough
        (passes until no output changes, at most as many as instances), exit initialization.
        Dymola's FMUs compute what depends on a parameter when they enter initialization
        mode: a parameter set after that changes their run (docs/interop.md, "embrace")."""
        seq = self.seq
        self.trace("initialize")
        n = len(seq)
        for k, inst in enumerate(seq):
            values = [(inst.model.vars[var], value) for var, value in self.cs.values[inst.name].items()]
            late = []
            for var, value in values:
                if settable_instantiated(var):
                    inst.set_value(var, value)
                else:
                    late.append((var, value))
            inst.enter_initialization(self.start, self.stop)
            for var, value in late:
                inst.set_value(var, value)
            self.tick("initialize", min(k + 1, n - 1), n)     # n: when initialization has ended
        for _ in range(len(seq)):
            changed = False
            for inst in seq:
                before = list(inst.values)
                inst.set_inputs(seq)
                inst.read_outputs()
                changed = changed or not same_values(before, inst.values)
            if not changed:       # every input already equals its source's output: a fixed point
                break
        for inst in seq:
            inst.exit_initialization()
            inst.initialized = True
            inst.read_outputs()
        for inst in seq:
            if any(s >= 3 for s, _ in inst.logs):
                raise FmiCallError(inst.name, inst.fn["exit_initialization"], None, None,
                                   inst.last_error(), inst.prefix,
                                   message=f"component {inst.name!r} logged an error: {inst.last_error()}")
        self.algorithm.initialize(self.start)
        self.tick("initialize", n, n)

    # -- stepping
    def row(self, t: float) -> Tuple[float, ...]:
        r = [t]
        for inst in self.col_inst:
            r.extend(inst.values)
        if self.signals:
            inst = self.instances
            r.extend(f * inst[c].values[i] + o for c, i, f, o in self.signals)
        return tuple(r)

    def run(self, record: Callable, progress=None, stop_flag: Sequence = (), pacer=None) -> int:
        """Step from start to stop, recording a row at start and whenever t reaches the next
        output time (every ``output_interval``); return the steps done. Stops between steps
        when ``stop_flag`` becomes true (raises Interrupted). ``pacer``: hold each step to
        the wall clock (:class:`cosim.realtime.RealTime`)."""
        alg = self.algorithm
        if alg.fixed_step:
            return self._run_grid(record, progress, stop_flag, pacer)
        return self._run_variable(record, progress, stop_flag, pacer)

    def _run_grid(self, record, progress, stop_flag, pacer) -> int:
        """Fixed step: t_k = start + k*h exactly (``clock`` "grid"), or as a running sum
        t_k+1 = t_k + h with the step handed on as t_k+1 - t_k in floating point (``clock``
        "sum", as OMSimulator's SystemWC: its times drift by about 1e-13 s a second and its
        steps differ from h in the last bits; the last step ends on ``stop``); a row every
        ``output_interval``."""
        start, stop, h, advance = self.start, self.stop, self.h, self.algorithm.step
        summed = self.clock == "sum"
        t_sum = start
        n_steps = int(round((stop - start) / h))
        every = max(1, int(round(self.output_interval / h)))
        # output times given: a row at the grid point each one falls on (and none other)
        at = None if self.output_times is None else {int(round((x - start) / h)) for x in self.output_times}
        pace = pacer.begin(start, h) if pacer is not None else None
        row = self.row
        perf = _time.perf_counter
        t_next = perf() + 0.25 if progress is not None else None
        record(row(start))
        done = 0
        try:
            for k in range(n_steps):
                if stop_flag:
                    raise Interrupted
                if summed:       # the last step ends on stop, as OMSimulator clamps tNext
                    t, t_end = t_sum, (t_sum + h if k < n_steps - 1 else stop)
                    hk = t_end - t
                else:
                    t, hk = start + k * h, h
                if pace is not None:
                    pace(t)
                try:
                    advance(t, hk)
                except TerminationRequest as term:
                    self._terminate(term, t, hk, record)
                    done = k + 1
                    return done
                done = k + 1
                if summed:
                    self.t = t_sum = t_end
                else:
                    self.t = start + done * h
                if (done in at) if at is not None else (done % every == 0):
                    record(row(self.t))
                if t_next is not None and (done & 63 == 0 or done == n_steps):
                    now = perf()
                    if now >= t_next or done == n_steps:
                        progress(self.t, stop)
                        t_next = now + 0.25
            if pace is not None:
                pace(stop)
        finally:
            self.steps_done = done
        return n_steps

    def _run_variable(self, record, progress, stop_flag, pacer) -> int:
        """Variable step: the algorithm chooses h <= h_max; h_max ends at the next output
        time, time event or the stop time, which the step then lands on exactly."""
        start, stop, alg = self.start, self.stop, self.algorithm
        dt_out = self.output_interval
        pace = pacer.begin(start, self.h) if pacer is not None else None
        perf = _time.perf_counter
        t_next = perf() + 0.25 if progress is not None else None
        record(self.row(start))
        j, t, done = 1, start, 0
        every_step = dt_out is None          # no output interval: a row at every accepted step
        t_out = stop if every_step else min(start + dt_out, stop)
        eps = 1e-12 * max(1.0, abs(stop))
        try:
            while t < stop - eps:
                if stop_flag:
                    raise Interrupted
                if pace is not None:
                    pace(t)
                target = min(t_out, self.next_event(t), stop)
                h_max = target - t
                try:
                    h = alg.step(t, h_max)
                except TerminationRequest as term:
                    self._terminate(term, t, h_max, record)
                    return done + 1
                done += 1
                t = target if abs(t + h - target) <= eps else t + h
                self.t = t
                if every_step:
                    record(self.row(t))
                elif t >= t_out - eps:
                    record(self.row(t))
                    j += 1
                    t_out = min(start + j * dt_out, stop)
                if t_next is not None and perf() >= t_next:
                    progress(t, stop)
                    t_next = perf() + 0.25
            if progress is not None:
                progress(stop, stop)
            if pace is not None:
                pace(stop)
        finally:
            self.steps_done = done
        return done

    def nonfinite_outputs(self) -> List[str]:
        """'inst.var' of every Real output whose last value is NaN or infinite (the values are
        kept after close)."""
        out = []
        for inst in self.col_inst if hasattr(self, "col_inst") else ():
            for v, x in zip(inst.outputs, inst.values):
                if type(x) is float and not math.isfinite(x):
                    out.append(f"{inst.name}.{v.name}")
        return out

    def next_event(self, t: float) -> float:
        """The earliest time event after t that an instance announces (math.inf if none)."""
        nxt = math.inf
        for inst in self.seq:
            te = getattr(inst, "next_event_time", None)
            if te is not None:
                v = te(t)
                if v is not None and v > t and v < nxt:
                    nxt = v
        return nxt

    def _terminate(self, term: TerminationRequest, t: float, h: float, record) -> None:
        """An FMU asked to end the simulation in the step [t, t + h]: read every output once
        more and record a last row at the time it reached (its last successful time where
        it gives one inside the step, else t + h), as FMPy does; then the run ends."""
        t_end = term.t_end
        if t_end is None or not math.isfinite(t_end) or not (t < t_end <= t + h * (1 + 1e-12)):
            t_end = t + h
        term.t_end = t_end
        self.termination_request = term
        for inst in self.seq:
            if inst.c is not None:
                try:
                    inst.read_outputs(t)
                except (FmiCallError, TerminationRequest):
                    pass
        record(self.row(t_end))

    # -- teardown
    def close(self) -> None:
        import shutil
        for inst in self.instances.values():
            if inst.initialized:
                try:
                    inst.terminate()
                except Exception:  # noqa: BLE001 - best effort on the way out
                    pass
                inst.initialized = False
        for inst in self.instances.values():
            if inst.c is not None:
                try:
                    inst.free()
                except Exception:  # noqa: BLE001
                    pass
                inst.c = None
            LOG.release(inst)
        self.costs = {n: i.cost for n, i in self.instances.items()}
        self.instances.clear()
        for d in self.dirs:
            shutil.rmtree(d, ignore_errors=True)
        self.dirs = []

    def remove_files(self) -> None:
        """For a hard abort: delete the unzipped FMUs without calling into them."""
        import shutil
        for d in self.dirs:
            shutil.rmtree(d, ignore_errors=True)
