"""The run driver: ``simulate`` checks the settings and the system, then runs it through
:class:`cosim.cosimulation.CoSimulation` and returns a :class:`Result`."""
from __future__ import annotations

import os
import time as _time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from . import adaptive as _adaptive, coupling as _coupling  # noqa: F401 - register their schemes
from .algorithms import ALGORITHMS, Algorithm, make  # noqa: F401 - ALGORITHMS: the registry with every scheme registered (cli_parser)
from .checking import check_system
from .graph import stepping_order
from .cosimulation import CoSimulation
from .errors import ConfigError, FmiCallError, Phase, RunAborted, Status, _t
from .events import EVENT_MODES
from .realtime import RealTime
from .recording import MemoryRecorder, Recorder
from .signals import Interrupted, Signals
from .ssp import SystemSpec
from .ssp_spec import CLOCKS
from .run_settings import (_check_budget, _check_numbers, _check_output_times,  # noqa: F401 - also importable from here
                           _more_settings, _record_filter, _resolve_settings)
from .util import StartupProgress, sha256_file


@dataclass
class Result:
    """Outcome of a run: the recorded rows, status and everything needed to reproduce it.

    ``status`` is a :class:`cosim.errors.Status` ('ok', 'failed': an FMU failed, and
    ``failed_in`` — a :class:`cosim.errors.Phase` — says in which phase: 'instantiation',
    'initialization', 'step' or 'output'; or 'interrupted': a handled signal with
    ``handle_signals``). Both compare equal to their strings. The rows recorded up to then
    are kept.
    """
    columns: List[str]
    rows: Sequence[Tuple[float, ...]]
    status: Status
    message: str
    settings: Dict[str, object]
    components: Dict[str, Dict[str, object]]
    warnings: List[str]
    wall_time: float
    steps: int
    step_cost: Dict[str, float] = field(default_factory=dict)  # seconds per step in each FMU's own calls (profile)
    failed_in: Phase = Phase.NONE
    loop_time: float = 0.0      # seconds spent stepping (the loop alone: no setup, initialization, teardown)
    # an FMU asked to end the run (status stays 'ok'): {"component": name, "time": t}; the sidecar's "terminated"
    ended_by: Dict[str, object] = field(default_factory=dict)
    realtime: Dict[str, object] = field(default_factory=dict)  # achieved timing of a paced run (RealTime.summary)
    algorithm: Dict[str, object] = field(default_factory=dict)  # the algorithm's counters (Algorithm.stats)

    @property
    def terminated(self) -> Dict[str, object]:
        """Deprecated name of :attr:`ended_by`."""
        import warnings
        warnings.warn("cosim: Result.terminated is deprecated, use Result.ended_by", DeprecationWarning, stacklevel=2)
        return self.ended_by

    @property
    def df(self):
        import pandas as pd
        reader = getattr(self.rows, "dataframe", None)
        if reader is not None:
            return reader()
        rows = self.rows if isinstance(self.rows, list) else list(self.rows)
        return pd.DataFrame(rows, columns=self.columns)

    @property
    def ok(self) -> bool:
        return self.status == Status.OK

    def raise_for_status(self) -> "Result":
        """Raise :class:`cosim.errors.SimulationError` (carrying this result) unless ok."""
        from .errors import SimulationError
        if not self.ok:
            raise SimulationError(self.message, self)
        return self


def _sha256(path: str) -> str:
    """The SHA-256 of a file, or of an unzipped FMU folder's files (names and contents)."""
    import hashlib
    h = hashlib.sha256()
    if os.path.isdir(path):
        for root, dirs, files in os.walk(path):
            dirs.sort()
            for name in sorted(files):
                p = os.path.join(root, name)
                h.update(os.path.relpath(p, path).encode("utf-8") + b"\0")
                h.update(bytes.fromhex(_sha256(p)))
        return h.hexdigest()
    return sha256_file(path).hexdigest()


class _Outcome:
    """What the run ended with (status, message, phase, steps), filled in as it goes."""

    def __init__(self):
        self.status, self.message, self.failed_in, self.steps = Status.OK, "", Phase.NONE, 0


def _component_records(spec, cs) -> Dict[str, Dict[str, object]]:
    return {c.name: dict(source=c.source, sha256=_sha256(c.source),
                         modelIdentifier=cs.models[c.name].model_identifier,
                         implementation=cs.models[c.name].implementation,
                         generationTool=cs.models[c.name].md.generationTool,
                         values={k: v for k, v in cs.values[c.name].items()})
            for c in spec.components}


def _drive(sim, signals, own, recorder, rec, progress, pacer, out: _Outcome) -> float:
    """Initialize and step ``sim``; fill ``out``; return the loop's time."""
    phase = Phase.INSTANTIATION
    loop_time = 0.0
    try:
        if own:
            signals.__enter__()
        with sim:
            phase = Phase.INITIALIZATION
            sim.initialize()
            phase = Phase.STEP
            t_loop0 = _time.perf_counter()
            out.steps = sim.run(rec, progress, signals.flag if signals is not None else (), pacer=pacer)
            loop_time = _time.perf_counter() - t_loop0
    except (FmiCallError, RunAborted) as exc:
        out.status, out.message, out.failed_in = Status.FAILED, str(exc), phase
        if phase != Phase.STEP:
            out.message = f"{phase.value} failed: {out.message}"
        if isinstance(exc, RunAborted):
            # the master's own failure (an iteration that diverges, a step below h_min, a
            # real-time overrun): the run ran and failed, wherever it was (exit 1, not 2)
            out.failed_in = Phase.STEP
        out.steps = sim.steps_done
    except OSError as exc:    # the recorder could not write, even to a fallback file
        out.status, out.failed_in = Status.FAILED, Phase.OUTPUT
        out.message = f"cannot write the results: {exc}"
        out.steps = sim.steps_done
    except Interrupted:
        out.status, out.failed_in = Status.INTERRUPTED, phase
        out.steps = sim.steps_done
        out.message = f"interrupted at t={_t(sim.t)} after {out.steps} steps"
    except BaseException:
        recorder.abort()
        raise
    finally:
        if signals is not None:
            for c in (sim.remove_files, recorder.abort):
                if c in signals.cleanups:
                    signals.cleanups.remove(c)
        if own:
            signals.__exit__(None, None, None)
    return loop_time


def simulate(spec: SystemSpec, *, start: Optional[float] = None, stop: Optional[float] = None,
             step: Optional[float] = None, algorithm: Union[str, Algorithm, None] = None,
             algorithm_options: Optional[Mapping[str, object]] = None,
             output_interval: Optional[float] = None, overrides: Optional[Mapping[str, object]] = None,
             allow_unconnected: bool = False, order: Optional[Sequence[str]] = None,
             progress: Optional[Callable[[float, float], None]] = None,
             profile: bool = False, recorder: Optional[Recorder] = None,
             max_values: Optional[float] = -1, handle_signals: Union[bool, Signals] = False,
             on_abort: Optional[Callable[[], None]] = None,
             record: Optional[Sequence[str]] = None, realtime: Optional[float] = None,
             overrun: str = "warn", overrun_tolerance: Optional[float] = None,
             isolate: bool = False, step_timeout: Optional[float] = None,
             output_times: Optional[Sequence[float]] = None, tolerance: Optional[float] = None,
             event_mode: str = "auto", startup: Optional[Callable[[str, int, int], None]] = None,
             clock: Optional[str] = None) -> Result:
    """Check and run ``spec``.

    Misuse raises ConfigError (nothing is run). An FMU failing mid-run returns a Result with
    ``status='failed'``, a message naming the FMU and time, and the rows so far; one that
    fails at instantiation or initialization returns ``status='failed'`` with
    ``failed_in`` set and no rows.

    ``algorithm``: a registered name (``cosim.algorithms.ALGORITHMS``) or an
    :class:`cosim.algorithms.Algorithm`; ``algorithm_options``: its options (with a name).
    ``recorder``: where rows go (default: in memory; ``cosim.results.CsvRecorder`` streams
    to a CSV). ``max_values``: refuse runs that would record more values (rows x columns);
    -1 = the recorder's budget, None = no limit. ``progress(t, stop)`` is called about every
    0.25 s. ``profile``: ``Result.step_cost`` holds each FMU's own time per step (timers
    around its FMI calls; the loop is the same). ``handle_signals``: SIGINT, SIGTERM, SIGHUP,
    SIGQUIT and SIGUSR1/2 stop the run between steps and return ``status='interrupted'``
    with the rows so far; a second signal deletes the unzipped FMUs and the recorder's
    temporary file and calls ``on_abort`` (default: raise KeyboardInterrupt). A ``Signals``
    object may be passed instead, which the caller has entered (and can keep entered while
    it writes the results). ``record``: glob patterns (``plant.*``, ``controller.U_eq``):
    only the output columns matching one are recorded (``time`` always); a pattern that
    matches nothing is a ConfigError. ``realtime``: a factor (1 = real time, 0.5 = half
    speed) to hold each step to the wall clock; ``overrun`` ('warn' or 'stop') and
    ``overrun_tolerance`` [s]: see :class:`RealTime`; the achieved timing is in
    ``Result.realtime``. ``isolate``: every FMU in a worker process of its own
    (:mod:`cosim.isolation`): a crashing FMU fails the run with the rows so far instead of
    killing the process. ``step_timeout`` [s]: a call into an FMU that takes longer fails the
    run (implies ``isolate``). ``output_times``: record rows only at these times (each at
    the grid point it falls on, e.g. a peer's recording times; fixed-step algorithms), instead
    of every ``output_interval``. ``tolerance``: the relative tolerance of the Model Exchange
    integrator (default: the ME FMUs' DefaultExperiment, else 1e-6) and the one handed to every
    FMU's own solver (setupExperiment / enterInitializationMode; default: not defined).
    ``event_mode``: ``"auto"`` runs every FMI 3 CS FMU that declares ``hasEventMode`` in Event
    Mode (its events handled by the master, its next time event landed on by variable-step
    algorithms; :mod:`cosim.events`), ``"off"`` none. ``clock`` (fixed-step algorithms):
    ``"grid"`` (default) steps from t_k = start + k*h, ``"sum"`` from a running sum
    t_k+1 = t_k + h, each step handed on as t_k+1 - t_k, as OMSimulator does.
    ``tolerance``, ``clock`` and the algorithm's options default to the system file's
    annotation (docs/ssp.md); the options only when the run's algorithm is the file's.
    ``startup(what, done, total)``: start-up progress (``what``: 'check', 'instantiate' or
    'initialize'; ``done`` of ``total`` components), first called when the start-up has taken
    a second, then about every 0.25 s and at the end of each phase it was called in.
    """
    ticker = StartupProgress(startup)
    tolerance = tolerance if tolerance is not None else getattr(spec, "tolerance", None)
    clock = clock if clock is not None else (getattr(spec, "clock", None) or "grid")
    _check_numbers(tolerance, step_timeout)
    if event_mode not in EVENT_MODES:
        raise ConfigError([f"`event_mode` must be one of {', '.join(EVENT_MODES)}, got {event_mode!r}"])
    if clock not in CLOCKS:
        raise ConfigError([f"`clock` must be one of {', '.join(CLOCKS)}, got {clock!r}"])
    pacer = RealTime(realtime, overrun, overrun_tolerance) if realtime is not None else None
    start, stop, step, name, every, n_steps = _resolve_settings(
        spec, start, stop, step, algorithm, output_interval)
    if getattr(spec, "algorithm_options", None) and name == spec.algorithm and not isinstance(algorithm, Algorithm):
        algorithm_options = {**spec.algorithm_options, **(algorithm_options or {})}
    alg = algorithm if isinstance(algorithm, Algorithm) else make(name, algorithm_options)
    if clock != "grid" and not alg.fixed_step:
        raise ConfigError([f"`clock` {clock} needs a fixed-step algorithm; {name!r} chooses its own steps"])
    cs = check_system(spec, overrides, allow_unconnected, algorithm=alg, tick=ticker.tick)
    order_names = stepping_order(cs, order or spec.order)
    recorder = recorder if recorder is not None else MemoryRecorder()
    settings = dict(system=os.path.abspath(spec.path), start=start, stop=stop, step=step,
                    algorithm=name, output_interval=step * every, order=order_names,
                    overrides={k: v for k, v in (overrides or {}).items()},
                    allow_unconnected=allow_unconnected)
    _more_settings(settings, alg, isolate, step_timeout, tolerance, pacer, overrun_tolerance, record)
    if event_mode != "auto":
        settings["event_mode"] = event_mode
    if clock != "grid":
        settings["clock"] = clock
    if output_times is not None:
        _check_output_times(output_times, start, stop, step, alg, name)
        settings["output_times"] = len(set(output_times))
    variable_rows = not alg.fixed_step and output_interval is None
    if variable_rows:
        settings["output_interval"] = None          # a row at every accepted step

    own = handle_signals is True
    signals = Signals(on_abort) if own else (handle_signals or None)
    sim = CoSimulation(cs, order_names, alg, start, stop, step, profile=profile,
                       output_interval=None if variable_rows else step * every, isolate=isolate,
                       step_timeout=step_timeout, stop_flag=signals.flag if signals is not None else (),
                       record=record, output_times=output_times, me_rtol=tolerance, tolerance=tolerance,
                       event_mode=event_mode, startup=ticker.tick, clock=clock)
    columns, pick = _record_filter(sim.columns, record)
    cs.warnings.extend(sim.notes)
    _check_budget(recorder, max_values, (len(set(output_times)) + 1) if output_times is not None
                  else n_steps // every + 1, len(columns))
    cs.warnings.extend(_stale_folders_note())

    t_wall0 = _time.perf_counter()
    out = _Outcome()
    if signals is not None:
        signals.cleanups += [sim.remove_files, recorder.abort]
    recorder.open(columns)
    rec = recorder.record
    if pick is not None:
        def rec(row, _r=rec, _pick=pick):
            _r(_pick(row))
    loop_time = _drive(sim, signals, own, recorder, rec, progress, pacer, out)
    try:
        recorder.close()
    except OSError as exc:   # a streaming recorder could not write (and had no fallback)
        out.status, out.failed_in = Status.FAILED, Phase.OUTPUT
        out.message = f"cannot write the results: {exc}"
    wall = _time.perf_counter() - t_wall0
    result = Result(columns, recorder.rows, out.status, out.message, settings, _component_records(spec, cs),
                    cs.warnings, wall, out.steps, failed_in=out.failed_in, loop_time=loop_time,
                    algorithm=alg.stats() if getattr(alg, "system", None) is not None else {})
    _finish(result, sim, pacer, out, profile, start, step, [c.name for c in spec.components])
    return result


def _stale_folders_note() -> List[str]:
    from .cosimulation import clean_stale_folders
    stale = clean_stale_folders()
    if not stale:
        return []
    return [f"removed {len(stale)} unzipped-FMU folder{'s' if len(stale) > 1 else ''} that "
            f"crashed runs left in the temp folder ({', '.join(os.path.basename(p) for p in stale[:3])}"
            f"{', ...' if len(stale) > 3 else ''})"]


def _finish(result: Result, sim, pacer, out: _Outcome, profile: bool, start: float, step: float,
            names: List[str]) -> None:
    """What a result says after the run: a termination request, real-time pacing, outputs that
    ended not finite, the profile."""
    request = sim.termination_request
    if request is not None and out.status == Status.OK:
        result.ended_by = {"component": request.component, "time": request.t_end}
        result.message = str(request)
    if pacer is not None:
        result.realtime = pacer.summary()
        if pacer.overruns and pacer.policy == "warn":
            k, x = pacer.first_overrun
            result.warnings.append(
                f"real time: {pacer.overruns} of {len(pacer.late)} steps overran (started more than "
                f"{pacer.tol * 1e3:.3g} ms late); the first at step {k} (t={_t(start + k * step)}), "
                f"{x * 1e3:.3f} ms late; max lateness {max(pacer.late) * 1e3:.3f} ms")
    nonfinite = sim.nonfinite_outputs() if out.status == Status.OK else []   # a failure says why itself
    if nonfinite:
        result.warnings.append(f"{len(nonfinite)} output{'s' if len(nonfinite) > 1 else ''} ended not finite: "
                               + ", ".join(nonfinite[:5]) + (", ..." if len(nonfinite) > 5 else "")
                               + " (NaN or infinite values are recorded as they are)")
    if profile and out.steps:
        result.step_cost = {n: sim.costs.get(n, 0.0) / out.steps for n in names}
