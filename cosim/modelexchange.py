"""Model Exchange FMUs integrated together: one stiff integrator for all ME members of a
system, behind a co-simulation-like interface (docs/modelexchange.md).

The group's state vector is the concatenation of every member's continuous states,
y = (x_1, …, x_M). Its right-hand side (FMI 2.0.4 §3.1, FMI 3.0 §3.1: ẋ = f(x, u, t)) is
evaluated by setting time and states on every member, resolving the connections
u_dst = factor · y_src + offset in dependency order (an algebraic loop among them solved by
Newton's method), and getting every member's derivatives. The event indicators of all members
form CVODE's root function. Hybrid behaviour follows the ME state machines of FMI 2.0.4 §3.2.3
and FMI 3.0 §3.3: time events (nextEventTime), state events (roots of the indicators), step
events (completedIntegratorStep asking for Event Mode), and the event iteration
(fmi2NewDiscreteStates / fmi3UpdateDiscreteStates until no member needs another).

Every event is group-wide: all members enter Event Mode together, since a discrete change in
one member's outputs reaches the others' inputs through the connections (as OMSimulator's
ME system does).
"""
from __future__ import annotations

import math
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .errors import CosimError
from .fmitypes import settable_init, settable_instantiated
from .me_cvode import CV_ROOT_RETURN, Cvode
from .me_fmi import Member
from .me_links import Connections, Link

DEFAULT_RTOL = 1e-6
MAX_EVENT_ITERATIONS = 100
MAX_STEPS_PER_CALL = 100_000       # CVODE's mxstep, counted here since we step one by one


class MEGroup(Connections):
    """All ME FMUs of a system integrated by one CVODE instance (BDF, Newton, dense).

    ``members``: ``(name, model_description, unzip_dir)`` (fmpy ``ModelDescription`` read with
    ``validate=False``; FMI 2 or FMI 3 with a ModelExchange interface). ``connections``:
    ``(src, src_var, dst, dst_var, factor, offset)`` among members. ``rtol``: CVODE's relative
    tolerance; default the smallest DefaultExperiment tolerance among the members, else 1e-6.
    ``atol``: absolute tolerance per state is ``atol · nominal`` (default ``rtol · nominal``).
    ``max_step``: CVODE's largest step (default (stop − start)/50, as FMPy).
    ``log``: a callable receiving one line per event and re-initialization.
    """

    def __init__(self, members: Sequence[Tuple[str, Any, str]], connections: Sequence[Tuple] = (),
                 *, rtol: Optional[float] = None, atol: Optional[float] = None,
                 max_step: Optional[float] = None, log: Optional[Callable[[str], None]] = None):
        if not members:
            raise CosimError("MEGroup: no members")
        self.time = float("nan")
        self.members: List[Member] = []
        self.by_name: Dict[str, Member] = {}
        try:
            self._build(members, connections, rtol, atol, max_step)
        except BaseException:
            for m in self.members:          # unload what was loaded before the refusal
                try:
                    m.fmu.freeLibrary()
                except Exception:           # noqa: BLE001 -- the first error is the one to see
                    pass
            raise
        self.log = log or (lambda msg: None)
        self.stages = self._plan()
        self.cvode: Optional[Cvode] = None
        self.ended_by: Optional[Dict[str, Any]] = None
        self.counts = {"time_events": 0, "state_events": 0, "step_events": 0,
                       "event_iterations": 0, "loop_solves": 0, "loop_iterations": 0,
                       "rhs_calls": 0}
        self._pending: List[Tuple[Member, Any, Any]] = []     # discrete inputs for the next event
        self._reinit = False
        self._instantiated = False
        self.events: List[Tuple[float, str]] = []     # (time, "state"/"time"/"step" ...)

    def _build(self, members, connections, rtol, atol, max_step):
        for name, md, unzip in members:
            if name in self.by_name:
                raise CosimError(f"MEGroup: member name {name!r} given twice")
            m = Member(name, md, unzip, self)
            self.members.append(m)
            self.by_name[name] = m
        self.links: List[Link] = []
        for c in connections:
            if len(c) != 6:
                raise CosimError(f"MEGroup: connection {c!r}: expected (src, src_var, dst, dst_var,"
                                 f" factor, offset)")
            s, sv, d, dv, fac, off = c
            src, dst = self.member(s), self.member(d)
            self.links.append(Link(src, src.variable(sv), dst, dst.variable(dv), fac, off))
        dsts = {}
        for ln in self.links:
            key = (ln.dst.name, ln.dv.name)
            if key in dsts:
                raise CosimError(f"MEGroup: input {key[0]}.{key[1]} is driven by two connections "
                                 f"({dsts[key]} and {ln.label})")
            dsts[key] = ln.label
        if rtol is None:
            tols = [md.defaultExperiment.tolerance for _, md, _ in members
                    if md.defaultExperiment is not None and md.defaultExperiment.tolerance]
            rtol = min(float(t) for t in tols) if tols else DEFAULT_RTOL
        if not (rtol > 0 and math.isfinite(rtol)):
            raise CosimError(f"MEGroup: rtol must be positive and finite, got {rtol!r}")
        if atol is not None and not atol > 0:
            raise CosimError(f"MEGroup: atol must be positive, got {atol!r}")
        if max_step is not None and not max_step > 0:
            raise CosimError(f"MEGroup: max_step must be positive, got {max_step!r}")
        self.rtol, self.atol, self.max_step = float(rtol), atol, max_step

    # -- structure ----------------------------------------------------------------------------
    def member(self, name: str) -> Member:
        m = self.by_name.get(name)
        if m is None:
            raise CosimError(f"MEGroup: no member {name!r} (members: "
                             f"{', '.join(self.by_name)})")
        return m

    # -- life cycle ---------------------------------------------------------------------------
    def instantiate(self):
        for m in self.members:
            m.instantiate(logging_on=False)
        self._instantiated = True

    def initialize(self, start: float, stop: Optional[float] = None,
                   values: Optional[Dict[str, Dict[str, Any]]] = None):
        """Set ``values`` ({member: {variable: value}}), run every member's initialization with
        the connections resolved, then the initial event iteration, and start CVODE at
        ``start``."""
        if not self._instantiated:
            raise CosimError("MEGroup: initialize() before instantiate()")
        self.time = float(start)
        self.start, self.stop = float(start), (None if stop is None else float(stop))
        values = values or {}
        late: List[Tuple[Member, Any, Any]] = []
        for mname, vals in values.items():
            m = self.member(mname)
            for vname, value in vals.items():
                v = m.variable(vname)
                if settable_instantiated(v):
                    m.set(v, value)
                elif settable_init(v):
                    late.append((m, v, value))
                else:
                    raise CosimError(f"{mname}.{vname}: cannot be set before or during "
                                     f"initialization (causality {v.causality}, variability "
                                     f"{v.variability}, initial {v.initial})")
        for m in self.members:
            m.enter_init(None, self.start, self.stop)
        for m, v, value in late:
            m.set(v, value)
        self._resolve()
        for m in self.members:
            m.call("exit_init")
        for m in self.members:     # counts may depend on structural parameters (FMI 3)
            m.count()
        off_x = off_z = 0
        for m in self.members:
            m.offset_x, m.offset_z = off_x, off_z
            off_x += m.nx
            off_z += m.nz
        self.nx, self.nz = off_x, off_z
        self.n = max(self.nx, 1)       # CVODE needs one state: a dummy y' = 0 if none
        # after fmi2/3ExitInitializationMode an ME FMU is in Event Mode
        self._event_iteration(entered=True)
        if self.ended_by:
            return
        y0, atol = self._states()
        self.cvode = Cvode(self.n, self.nz, self._rhs, self._roots, self.time, y0, self.rtol,
                           atol, self.max_step if self.max_step is not None else
                           ((self.stop - self.start) / 50 if self.stop is not None else math.inf))

    def _states(self):
        y = np.zeros(self.n)
        nom = np.ones(self.n)
        for m in self.members:
            m.get_x(y[m.offset_x:m.offset_x + m.nx])
            m.get_nominals(nom[m.offset_x:m.offset_x + m.nx])
        scale = self.atol if self.atol is not None else self.rtol
        return y, scale * np.abs(np.where(nom == 0, 1.0, nom))

    # -- the model the integrator sees --------------------------------------------------------
    def _set(self, t: float, y: np.ndarray):
        self.time = t
        for m in self.members:
            m.set_time(t)
            if m.nx:
                m.set_x(y[m.offset_x:m.offset_x + m.nx])
        self._resolve()

    def _rhs(self, t, y, ydot):
        self.counts["rhs_calls"] += 1
        self._set(t, y)
        if self.nx == 0:
            ydot[0] = 0.0
        for m in self.members:
            if m.nx:
                m.get_dx(ydot[m.offset_x:m.offset_x + m.nx])
        return 0

    def _roots(self, t, y, gout):
        self._set(t, y)
        for m in self.members:
            if m.nz:
                m.get_z(gout[m.offset_z:m.offset_z + m.nz])
        return 0

    # -- events -------------------------------------------------------------------------------
    def _event_iteration(self, entered: bool = False):
        """Event Mode for every member: push the pending discrete inputs, then
        fmi2NewDiscreteStates / fmi3UpdateDiscreteStates until no member needs another and no
        connection changes (FMI 2.0.4 §3.2.3, FMI 3.0 §3.3.3 "super-dense time")."""
        if not entered:
            for m in self.members:
                m.call("enter_event")
        for m, v, value in self._pending:
            m.set(v, value)
        self._pending = []
        self._resolve()
        self.nominals_changed = False
        for k in range(MAX_EVENT_ITERATIONS):
            self.counts["event_iterations"] += 1
            need = False
            for m in self.members:
                n, term, nom, val = m.update_discrete()
                need |= n
                self.nominals_changed |= nom
                if term and not self.ended_by:
                    self.ended_by = {"member": m.name, "time": self.time}
            if self.ended_by:
                self.log(f"{self.ended_by['member']} requested termination at "
                         f"t={self.time!r}")
                return
            changed = self._resolve()
            if not need and not changed:
                break
        else:
            raise CosimError(f"MEGroup: event iteration at t={self.time!r} did not end in "
                             f"{MAX_EVENT_ITERATIONS} rounds")
        for m in self.members:
            if m.next_event is not None and m.next_event < self.time - 1e-12 * max(1.0, abs(self.time)):
                raise CosimError(f"{m.name}: nextEventTime {m.next_event!r} is before the current "
                                 f"time {self.time!r} after its event iteration (FMI 2.0.4 §3.2.2: "
                                 f"it must lie ahead); its time event was missed")
            m.call("enter_ct")

    def _next_time_event(self) -> Optional[float]:
        ts = [m.next_event for m in self.members if m.next_event is not None]
        return min(ts) if ts else None

    # -- stepping -----------------------------------------------------------------------------
    def do_step(self, t: float, h: float) -> float:
        """Integrate from ``t`` (the group's time) to exactly ``t + h`` (CVODE's stop time:
        never past it), handling every event on the way; events at ``t + h`` are handled
        before returning, so values read afterwards are those after the event. Returns the
        time reached: ``t + h``, or the time at which a member requested termination
        (``self.ended_by`` then says who)."""
        if self.cvode is None and not self.ended_by:
            raise CosimError("MEGroup: do_step() before initialize()")
        if self.ended_by:
            return self.time
        if not h > 0:
            raise CosimError(f"MEGroup: step size must be positive, got {h!r}")
        eps = 1e-12 * max(1.0, abs(t))
        if abs(t - self.time) > eps:
            raise CosimError(f"MEGroup: do_step from t={t!r} but the group is at t={self.time!r}")
        tend = t + h
        cv = self.cvode
        if self._pending:
            self._event_iteration()
            if self.ended_by:
                return self.time
            self._reinit = True
        if self._reinit:
            y, _ = self._states()
            cv.reinit(self.time, y)
            self._reinit = False
        stuck = 0                  # rounds without progress in time (an event loop: Zeno)
        steps = 0
        while True:
            t_before = self.time
            te = self._next_time_event()
            tstop = tend
            if te is not None and te <= tend + eps:
                tstop = max(te, self.time) if te < tend - eps else tend
            if tstop > self.time:
                flag, tr = cv.step(tstop)
            else:                      # a time event at the current instant
                flag, tr = 0, self.time
            self._set(tr, cv.yv)
            if self._events_after_step(tr, flag == CV_ROOT_RETURN, te is not None and tr >= te - eps):
                return tr
            if tr >= tend - eps:
                break
            steps += 1
            if steps > MAX_STEPS_PER_CALL:
                raise CosimError(f"MEGroup: more than {MAX_STEPS_PER_CALL} integrator steps "
                                 f"from t={t!r} to t={tr!r} towards t={tend!r}")
            stuck = stuck + 1 if tr <= t_before else 0
            if stuck > MAX_EVENT_ITERATIONS:
                raise CosimError(f"MEGroup: no progress at t={tr!r}: {stuck} events in a row at "
                                 f"the same instant (last: {self.events[-1][1] if self.events else 'none'})")
        self.time = tend
        return tend

    def _events_after_step(self, tr: float, state_event: bool, time_event: bool) -> bool:
        """After an integrator step to ``tr``: completedIntegratorStep for the members that
        need it (step events, termination requests), then the event iteration if any event
        happened and CVODE's restart from the new states. True if a member asked to
        terminate."""
        step_event = False
        for m in self.members:
            if m.needs_completed:
                e, term = m.completed_step()
                step_event |= e
                if term and not self.ended_by:
                    self.ended_by = {"member": m.name, "time": tr}
        if self.ended_by:
            self.log(f"{self.ended_by['member']} requested termination at t={tr!r}")
            return True
        if not (state_event or time_event or step_event):
            return False
        self.counts["state_events"] += state_event
        self.counts["time_events"] += time_event
        self.counts["step_events"] += step_event
        self.events.append((tr, " ".join(k for k, on in (("state", state_event),
                            ("time", time_event), ("step", step_event)) if on)))
        self._event_iteration()
        if self.ended_by:
            return True
        y, atol = self._states()
        self.cvode.reinit(tr, y, atol if self.nominals_changed else None)
        self.log(f"event at t={tr!r} ({'state ' if state_event else ''}"
                 f"{'time ' if time_event else ''}{'step' if step_event else ''})")
        return False

    def stats(self) -> Dict[str, int]:
        out = dict(self.counts)
        if self.cvode is not None:
            out.update({k.lower(): v for k, v in self.cvode.stats().items()})
        return out

    # -- rollback -----------------------------------------------------------------------------
    def get_state(self):
        """Every member's FMU state plus the group's (time, pending inputs, connection values,
        next event times). CVODE's history cannot be saved, so the integrator restarts from
        (t, y) on the next do_step -- both after this call and after set_state, so that the
        two paths from t are the same computation."""
        s = {"fmu": {m.name: m.get_state() for m in self.members}, "time": self.time,
             "pending": list(self._pending), "links": [ln.value for ln in self.links],
             "next": {m.name: m.next_event for m in self.members},
             "ended_by": self.ended_by}
        self._reinit = True
        return s

    def set_state(self, s):
        for m in self.members:
            m.set_state(s["fmu"][m.name])
        self.time = s["time"]
        self._pending = list(s["pending"])
        for ln, v in zip(self.links, s["links"]):
            ln.value = v
        for m in self.members:
            m.next_event = s["next"][m.name]
        self.ended_by = s["ended_by"]
        self._reinit = True

    def free_state(self, s):
        for m in self.members:
            m.free_state(s["fmu"][m.name])
        s["fmu"] = {}

    def terminate(self):
        for m in self.members:
            m.call("terminate")

    def free(self):
        if self.cvode is not None:
            self.cvode.free()
            self.cvode = None
        for m in self.members:
            try:
                m.fmu.freeInstance()
            except Exception as e:          # noqa: BLE001
                raise m.failure("fmi3FreeInstance" if m.v3 else "fmi2FreeInstance", e) from None
        self._instantiated = False
