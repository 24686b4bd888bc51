"""The run's settings: resolved from ``simulate``'s arguments and the system file, and checked
before anything is instantiated (every problem of a kind in one ConfigError); which columns
``record`` keeps; the recorder's budget; what the sidecar records beyond the grid."""
from __future__ import annotations

import math
from typing import List, Optional, Sequence

from .algorithms import ALGORITHMS, Algorithm
from .errors import ConfigError
from .recording import Columns
from .ssp import ANNOTATION_TYPE, SystemSpec


def _resolve_settings(spec: SystemSpec, start, stop, step, algorithm, output_interval):
    """(start, stop, step, algorithm name, every, n_steps): the run's settings from the
    arguments, else the system file; every problem found in one ConfigError."""
    problems = []
    start = start if start is not None else (spec.start_time if spec.start_time is not None else 0.0)
    stop = stop if stop is not None else spec.stop_time
    step = step if step is not None else spec.step_size
    if isinstance(algorithm, Algorithm):
        name = algorithm.name
    else:
        name = algorithm or spec.algorithm or "gauss-seidel"
    if stop is None:
        problems.append("no stop time: give one, or set DefaultExperiment stopTime in the .ssd")
    if step is None:
        problems.append("no communication step size: give one, or set the "
                        f"{ANNOTATION_TYPE} annotation's stepSize in the .ssd")
    for label, v in (("start", start), ("stop", stop), ("step", step), ("output_interval", output_interval)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
            problems.append(f"`{label}` must be a finite number, got {v!r}")
    if problems:
        raise ConfigError(problems)
    if not step > 0:
        problems.append(f"`step` must be positive, got {step!r}")
    if not stop > start:
        problems.append(f"`stop` must be greater than `start`, got stop={stop!r} <= start={start!r}")
    if name not in ALGORITHMS:
        problems.append(f"`algorithm` must be one of {', '.join(ALGORITHMS)}, got {name!r}")
    every = 1
    if output_interval is not None:
        if not output_interval > 0:
            problems.append(f"`output_interval` must be positive, got {output_interval!r}")
        elif step and step > 0:
            every = int(round(output_interval / step))
            if every < 1 or abs(every * step - output_interval) > 1e-9 * max(1.0, output_interval):
                problems.append(f"`output_interval` ({output_interval!r}) must be a whole multiple "
                                f"of `step` ({step!r})")
    if problems:
        raise ConfigError(problems)
    n_steps = int(round((stop - start) / step))
    if n_steps < 1 or abs(n_steps * step - (stop - start)) > 1e-9 * max(1.0, abs(stop - start)):
        raise ConfigError([f"(stop - start) = {stop - start!r} is not a whole number of steps of {step!r}"])
    if every > n_steps:
        raise ConfigError([f"`output_interval` ({output_interval!r}) is longer than the run "
                           f"({stop - start!r} s): only the start would be recorded"])
    return float(start), float(stop), float(step), name, every, n_steps


def _record_filter(columns: List[str], patterns: Optional[Sequence[str]]):
    """(recorded columns, row -> recorded row or None for all) for ``record`` globs."""
    kinds = getattr(columns, "kinds", None) or ["Real"] * len(columns)
    if patterns is None:
        return Columns(columns, kinds), None
    import fnmatch
    import operator
    pats = [p.strip() for p in patterns if p.strip()]
    if not pats:
        raise ConfigError(["`record` names no variable: give glob patterns such as 'plant.*'"])
    def hit(c, p):          # a name as it is (FMU names hold brackets: 'pn[2].h'), else a glob
        return c == p or fnmatch.fnmatchcase(c, p)
    unmatched = [p for p in pats if not any(hit(c, p) for c in columns)]
    if unmatched:
        raise ConfigError([f"`record` pattern {p!r} matches no output or other variable (outputs: "
                           f"{', '.join(columns[1:6])}{', ...' if len(columns) > 6 else ''})" for p in unmatched])
    keep = [0] + [i for i, c in enumerate(columns) if i and any(hit(c, p) for p in pats)]
    if len(keep) == 1:
        return Columns(["time"], kinds[:1]), lambda row: (row[0],)
    return Columns([columns[i] for i in keep], [kinds[i] for i in keep]), operator.itemgetter(*keep)


def _check_budget(recorder, max_values, n_rows: int, n_cols: int) -> None:
    budget = recorder.budget if max_values == -1 else max_values
    if budget is not None and budget > 0 and n_rows * n_cols > budget:
        raise ConfigError([f"the run would record {n_rows} rows x {n_cols} values = "
                           f"{n_rows * n_cols:.3g} values, more than the budget of {budget:.3g} "
                           f"for {type(recorder).__name__}; record less often (output_interval) or "
                           "raise the budget (max_values, --max-values; 0 = no limit)"])


def _check_numbers(tolerance, step_timeout) -> None:
    def bad(v):
        return isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
    if tolerance is not None and (bad(tolerance) or not 0 < tolerance < 1):
        raise ConfigError([f"`tolerance` must be a relative tolerance in (0, 1), got {tolerance!r}"])
    if step_timeout is not None and (bad(step_timeout) or not step_timeout > 0):
        raise ConfigError([f"`step_timeout` must be a positive number of seconds, got {step_timeout!r}"])


def _more_settings(settings, alg, isolate, step_timeout, tolerance, pacer, overrun_tolerance, record) -> None:
    """The settings a run records beyond the grid's, where they are used."""
    if alg.opts:
        settings["algorithm_options"] = dict(alg.opts)
    if isolate or step_timeout:
        settings.update(isolate=True, step_timeout=step_timeout)
    if tolerance is not None:
        settings["tolerance"] = tolerance
    if pacer is not None:
        settings.update(realtime=pacer.factor, overrun=pacer.policy, overrun_tolerance=overrun_tolerance)
    if record is not None:
        settings["record"] = list(record)


def _check_output_times(output_times, start, stop, step, alg, name) -> None:
    bad = [x for x in output_times if isinstance(x, bool) or not isinstance(x, (int, float))
           or not math.isfinite(x) or not start <= x <= stop
           or abs((x - start) / step - round((x - start) / step)) > 1e-6]
    if bad or not alg.fixed_step:
        raise ConfigError([f"`output_times` must lie in [start, stop] on the step grid (and need a fixed-step "
                           f"algorithm); {len(bad)} do not, e.g. {bad[0]!r}" if bad else
                           f"`output_times` need a fixed-step algorithm, not {name!r}"])
