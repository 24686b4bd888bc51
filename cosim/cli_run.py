"""``cosim run``: load the system, check the output path and every file the run and its
plugins will write before the run, simulate with the first interrupt stopping between steps
(a second aborts at once, except while the results are put in place), put the CSV/Parquet
and its sidecar in place, report (progress, summary, warnings, fallback files, real-time
timing) and the exit code (:func:`_finish_run`), then the plugins' metrics and verdicts."""
from __future__ import annotations

import os
import sys

from .cli_options import _Usage, _apply_implementations, _hook, _load_spec, _log, parse_algorithm_options


def _progress(quiet: bool):
    """Progress on stderr: on a terminal a line updated in place; otherwise the first report
    (the master calls after 0.25 s) and one line per 25 %."""
    if quiet:
        return None
    tty = sys.stderr.isatty()
    last = [-1]

    def show(t, stop):
        pct = int(100 * t / stop) if stop else 100
        if tty:
            sys.stderr.write(f"\r  t = {t:8.3f} s  {pct:3d} %")
            if pct >= 100:
                sys.stderr.write("\n")
        elif pct // 25 != last[0]:
            last[0] = pct // 25
            sys.stderr.write(f"  t = {t:.3f} s ({pct} %)\n")
        sys.stderr.flush()
    return show


def _startup_progress(quiet: bool):
    """Start-up progress on stderr, in the style of :func:`_progress`: the master reports only a
    start-up that takes more than a second (thousands of instances); on a terminal a line updated
    in place, otherwise the first report of each phase and one line per 25 %."""
    if quiet:
        return None
    tty = sys.stderr.isatty()
    last = {}
    verbs = {"check": "checked", "instantiate": "instantiated", "initialize": "initialized"}

    def show(what, done, total):
        pct = int(100 * done / total) if total else 100
        text = f"  start-up: {verbs.get(what, what)} {done} of {total} components ({pct} %)"
        if tty:
            sys.stderr.write(f"\r{text}" + ("\n" if done >= total else ""))
        elif pct // 25 != last.get(what, -1):
            last[what] = pct // 25
            sys.stderr.write(text + "\n")
        sys.stderr.flush()
    return show


def _hard_abort():
    sys.stderr.write("\ncosim: aborted by a second interrupt; nothing written, earlier results untouched\n")
    sys.stderr.flush()
    os._exit(130)


def _cmd_run(a, plugins) -> int:
    from . import simulate
    from .master import Signals, parse_overrides
    from .results import recorder_for

    system = a.system
    if system is None:
        system = next((s for s in (_hook(p, "default_system") for p in plugins) if s), None)
        if system is None:
            raise _Usage("no system given (and no installed plugin names a default one)")
    spec = _load_spec(str(system), plugins)
    _apply_implementations(spec, a.implementations)
    for p in plugins:
        _hook(p, "check_run", a, spec)
    overrides = parse_overrides(a.overrides)
    ext = ".parquet" if a.out_format == "parquet" else ".csv"
    out = a.out if a.out is not None else os.path.join("results", f"{spec.name or 'result'}{ext}")
    inputs = run_inputs(spec, overrides, system)
    rec = recorder_for(out, a.out_format, inputs=inputs)
    _check_plugin_outputs(plugins, out, a, inputs)
    record = [g.strip() for g in a.record.split(",")] if a.record is not None else None
    max_values = None if a.max_values == 0 else a.max_values
    # SIGINT/SIGTERM: the first stops the run between steps, a second aborts at once --
    # except while the results are put in place (critical), where it waits for the end
    with Signals(_hard_abort) as signals:
        signals.cleanups.append(rec.abort)
        result = simulate(spec, start=a.start, stop=a.stop, step=a.step, algorithm=a.algorithm,
                          algorithm_options=parse_algorithm_options(a.algorithm_options) or None,
                          isolate=a.isolate, step_timeout=a.step_timeout, tolerance=a.tolerance,
                          event_mode=a.event_mode, clock=a.clock,
                          output_interval=a.output_interval, overrides=overrides,
                          allow_unconnected=a.allow_unconnected,
                          order=[n.strip() for n in a.order.split(",")] if a.order else None,
                          progress=_progress(a.quiet), startup=_startup_progress(a.quiet), recorder=rec, max_values=max_values,
                          handle_signals=signals, record=record, realtime=a.realtime, overrun=a.overrun,
                          overrun_tolerance=a.overrun_tolerance)
        signals.critical = True
        rc, side = _finish_run(a, plugins, result, rec, out)
        late = bool(signals.flag) and result.status != "interrupted"
    if late and rc == 0:
        print("cosim: interrupted while writing; the results above are complete", file=sys.stderr)
        return 130
    if rc == 0 and not a.quiet:      # metrics and plots: a Ctrl-C here is a plain interrupt
        metrics = {}
        for p in plugins:
            m = _hook(p, "report", result, out, a, _log)
            if m:
                metrics.update(m)
        if metrics:
            _add_metrics(side, metrics)
    if rc == 0:                      # also with --quiet: a plugin's verdict on the result
        for p in plugins:
            bad = _hook(p, "verdict", result, out, a, _log)
            if bad:
                print(f"cosim run: error: {bad}", file=sys.stderr)
                _mark_failed(side, bad)
                rc = 1
                break
    return rc


def run_inputs(spec, overrides=None, system=None) -> dict:
    """{absolute path: what it is} of the files a run reads: the system file (and the .ssp it
    came from), the FMUs of its components, and every String value -- bound in the system or
    given with --set -- that names an existing file (a gait table, a parameter file). No output
    may be one of them."""
    found = {}

    def add(path, what):
        if path and isinstance(path, str):
            try:
                if os.path.isfile(path):
                    found.setdefault(os.path.realpath(path), what)
            except (OSError, ValueError):
                pass
    add(system and str(system), "the system file")
    add(getattr(spec, "path", None), "the system file")
    for f in getattr(spec, "input_files", None) or ():        # e.g. .ssv files an SSD references
        add(str(f), "a file the system references")
    for c in spec.components:
        add(c.source, f"the FMU of component {c.name!r}")
        for k, v in (c.parameters or {}).items():
            if isinstance(v, str):
                add(os.path.join(os.path.dirname(spec.path or ""), v) if not os.path.isabs(v) else v,
                    f"{c.name}.{k}")
                add(v, f"{c.name}.{k}")
    for k, v in (overrides or {}).items():
        add(str(v), f"--set {k}")
    return found


def _check_plugin_outputs(plugins, out, a, inputs) -> None:
    """The other files a plugin writes after the run (figures): not inputs, not files of others."""
    from .errors import OutputError
    from .results import _input_problem
    for p in plugins:
        for path in _hook(p, "outputs", out, a) or ():
            real = os.path.realpath(path)
            problem = _input_problem(real, "figure", inputs)
            if problem:
                raise OutputError(problem)
            if os.path.lexists(real) and not (os.path.isfile(real) and _is_png(real)):
                raise OutputError(f"figure {real!r} exists and is not a PNG this command wrote; refusing "
                                  "to replace it (remove it, choose another --out, or --no-plots)")


def _is_png(path: str) -> bool:
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError:
        return False
    return head in (b"", b"\x89PNG\r\n\x1a\n")


def _mark_failed(side, message: str) -> None:
    """The sidecar of a run a plugin's verdict failed: status "failed" and the reason."""
    import json
    from .results import _atomic_text
    if not side:
        return
    try:
        with open(side) as f:
            doc = json.load(f)
        doc["status"], doc["message"] = "failed", message
        _atomic_text(side, json.dumps(doc, indent=2, default=str) + "\n")
    except (OSError, ValueError) as exc:
        print(f"cosim: warning: could not mark {side} as failed: {exc}", file=sys.stderr)


def _finish_run(a, plugins, result, rec, out):
    """Report the run and put its results in place; (exit code, sidecar path)."""
    for w in result.warnings:
        print(f"cosim: warning: {w}", file=sys.stderr)
    if result.status == "failed" and result.failed_in in ("instantiation", "initialization"):
        rec.abort()
        print(f"cosim run: error: {result.message}", file=sys.stderr)
        return 2, None
    if result.status == "failed" and result.failed_in == "output":
        rec.abort()
        print(f"cosim run: error: {result.message}; the results are lost, earlier results untouched",
              file=sys.stderr)
        return 1, None
    try:
        csv, side, note = rec.commit(result)
    except OSError as exc:
        print(f"cosim run: error: {exc}; the results are lost", file=sys.stderr)
        return 1, None
    st = result.settings
    verb = {"ok": "ran", "failed": "FAILED after", "interrupted": "INTERRUPTED after"}[result.status]
    from .results import sidecar_path
    shown = (out, sidecar_path(out)) if note is None else (csv, side)
    # --quiet: no summary line for a run that went as asked (its errors and notes below stay)
    if not a.quiet or note is not None or result.status != "ok":
        print(f"{verb} {result.steps} steps of {st['step']:g} s ({st['algorithm']}) in "
              f"{result.wall_time:.2f} s wall; wrote {shown[0]} and {shown[1]}")
    replaced = getattr(rec, "replaces", None)
    if note is None and replaced and not a.quiet:
        print(f"replaced {replaced[0]} (from {replaced[1]})")
    for old, new in getattr(rec, "recovered", None) or ():
        print(f"cosim: warning: a run that crashed left its rows in {old}: kept as {new}", file=sys.stderr)
    rt = getattr(result, "realtime", None)
    if rt and rt.get("paced_steps") and not a.quiet:
        print(f"real time x{rt['factor']:g}: lateness mean {rt['mean_lateness_s'] * 1e3:.3f} ms, "
              f"p99 {rt['p99_lateness_s'] * 1e3:.3f} ms, max {rt['max_lateness_s'] * 1e3:.3f} ms; "
              f"{rt['overruns']} overruns ({rt['overruns_per_1000_steps']:.3g} per 1000 steps)")
    if note is not None:
        print(f"cosim run: error: {note}; the results were saved to {csv} instead", file=sys.stderr)
        return 1, None
    if result.ok and getattr(result, "ended_by", None):
        print(f"{result.message}: the run ended there (not a failure)")
    if result.status == "interrupted":
        print(f"cosim run: {result.message}; the rows so far are written", file=sys.stderr)
        return 130, None
    if not result.ok:
        print(f"cosim run: error: {result.message}", file=sys.stderr)
        return 1, None
    return 0, side


def _add_metrics(side: str, metrics: dict) -> None:
    import json
    from .results import _atomic_text
    try:
        with open(side) as f:
            doc = json.load(f)
        doc["metrics"] = {k: (v if isinstance(v, (bool, str)) or v is None
                              else float(v) if hasattr(v, "__float__") else v)
                          for k, v in metrics.items()}
        _atomic_text(side, json.dumps(doc, indent=2, default=str) + "\n")
    except (OSError, ValueError, TypeError) as exc:
        print(f"cosim: warning: could not add the metrics to {side}: {exc}", file=sys.stderr)
