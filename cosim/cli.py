"""Command line: ``cosim {run,check,validate,compare,doctor}`` plus the commands of plugins.

``run``, ``check``, ``validate``, ``compare`` and ``doctor`` are generic (any FMI 2.0
co-simulation FMUs). A project adds its own commands (this project: ``build``,
``stability``, ``study``, ``bench``), a default system for ``run`` and hooks around a
run (build the FMUs before, metrics and plots after) through the ``cosim.plugins``
entry point group (:mod:`cosim.plugins`); this module imports nothing of any project.
Flags are the keyword arguments of :func:`cosim.simulate`. Two optional plugin hooks of
``cosim run`` beyond :mod:`cosim.plugins`' list (issue 19, docs/reliability.md):
``outputs(out, args) -> [paths]`` names the files the plugin writes after the run (checked
before it like the output: not an input, not someone else's file), and
``verdict(result, out, args, log) -> Optional[str]``, called after every successful run (also
with --quiet), whose returned message fails the run (exit 1, sidecar status "failed").

Exit codes, for every command:
  0    success
  1    the work ran and failed: the simulation failed mid-run (the rows so far are
       written), the comparison found differences, validate/doctor found problems in an
       FMU, or the results could not be written where asked (they went to a fallback
       file, whose path is printed)
  2    the user's input is wrong: arguments, the system file, its FMUs, parameter values
       an FMU rejects when instantiated or initialized, the output path; nothing is
       written and no earlier result is touched
  3    an internal error (a bug): one line, please report it (COSIM_DEBUG=1 shows the
       traceback)
  130  interrupted (SIGINT/SIGTERM): a run stops between steps and writes the rows so far
       with "status": "interrupted" in the sidecar; a second interrupt aborts at once
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import Any, List, Optional

EXIT_CODES = __doc__[__doc__.index("Exit codes"):]
REPORT_HINT = "this is a bug in cosim or a plugin; please report it with the command line"


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


class _Usage(Exception):
    pass


def _add_run_options(p: argparse.ArgumentParser) -> None:
    from .driver import ALGORITHMS      # the registry, with every scheme registered
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="INST.VAR=VALUE",
                   help="set a parameter or input start value, e.g. --set plant.D=0.8 (repeatable)")
    p.add_argument("--allow-unconnected", action="store_true",
                   help="let inputs that are neither connected nor set keep their start values")
    p.add_argument("--algorithm", choices=tuple(ALGORITHMS),
                   help="master algorithm (default: the system's, else gauss-seidel; docs/cosim.md)")
    p.add_argument("--algorithm-option", dest="algorithm_options", action="append", default=[],
                   metavar="KEY=VALUE", help="an option of the algorithm, e.g. order=1, method=newton, "
                   "tol=1e-9, refresh=true (repeatable; each algorithm's options in docs/cosim.md)")
    p.add_argument("--implementation", dest="implementations", action="append", default=[],
                   metavar="COMPONENT=KIND", help="run a component as ModelExchange (integrated by the "
                   "master) or CoSimulation, whatever the system file says (repeatable)")


def parse_algorithm_options(items) -> dict:
    """['order=1', 'method=newton', 'refresh=true'] -> {'order': 1, 'method': 'newton', 'refresh': True}."""
    from .errors import ConfigError
    out, bad = {}, []
    for it in items:
        key, sep, value = it.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            bad.append(f"--algorithm-option {it!r}: expected KEY=VALUE")
            continue
        low = value.lower()
        if low in ("true", "false"):
            out[key] = low == "true"
        elif low in ("none", "null"):
            out[key] = None
        else:
            try:
                out[key] = int(value)
            except ValueError:
                try:
                    out[key] = float(value)
                except ValueError:
                    out[key] = value
    if bad:
        raise ConfigError(bad)
    return out


def _apply_implementations(spec, items) -> None:
    """``--implementation plant=ModelExchange``: override the components' implementation."""
    from .errors import ConfigError
    names = {c.name: c for c in spec.components}
    bad = []
    for it in items:
        comp, sep, kind = it.partition("=")
        comp, kind = comp.strip(), kind.strip()
        if not sep or comp not in names or kind not in ("ModelExchange", "CoSimulation"):
            bad.append(f"--implementation {it!r}: expected COMPONENT=ModelExchange or COMPONENT=CoSimulation"
                       + (f" (components: {', '.join(names)})" if sep and comp not in names else ""))
            continue
        names[comp].implementation = kind
    if bad:
        raise ConfigError(bad)


def _parser(plugins: List[Any]) -> argparse.ArgumentParser:
    names = ", ".join(getattr(p, "name", "?") for p in plugins)
    ap = _Parser(prog="cosim", formatter_class=argparse.RawDescriptionHelpFormatter,
                 description="FMI 2.0 co-simulation master (fmpy)"
                 + (f", with the commands of: {names}" if names else "")
                 + ". Run `cosim COMMAND --help` for each command.",
                 epilog=EXIT_CODES.rstrip() + "\n")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    r = sub.add_parser("run", help="run a system (.ssd/.ssp)"
                       + ("; default: the plugin's system" if plugins else ""))
    r.add_argument("system", nargs="?", help="SSP system file (default: the one a plugin names)")
    r.add_argument("--start", type=float, help="start time [s] (default: the .ssd's, else 0)")
    r.add_argument("--stop", type=float, help="stop time [s] (default: the .ssd's DefaultExperiment)")
    r.add_argument("--step", type=float, help="communication step size [s] (default: the .ssd's)")
    r.add_argument("--isolate", action="store_true",
                   help="run every FMU in a worker process of its own: a crashing FMU fails the run "
                        "(exit 1, the rows so far written) instead of killing it")
    r.add_argument("--tolerance", type=float, default=None, metavar="RTOL",
                   help="relative tolerance of the Model Exchange integrator (default: the ME FMUs' "
                        "DefaultExperiment, else 1e-6), also handed to every FMU's own solver")
    r.add_argument("--step-timeout", type=float, default=None, metavar="SECONDS",
                   help="a call into an FMU that takes longer fails the run (exit 1, rows kept); "
                        "implies --isolate")
    r.add_argument("--output-interval", type=float, help="recording interval [s], a multiple of --step")
    r.add_argument("--order", help="Gauss-Seidel stepping order, comma separated component names")
    r.add_argument("--out", help="CSV to write (default results/<system name>.csv); a .json sidecar "
                   "is written next to it; a name ending in .parquet writes Parquet")
    r.add_argument("--format", dest="out_format", choices=("csv", "parquet"),
                   help="output format (default: from the --out suffix, else csv)")
    r.add_argument("--record", metavar="GLOBS",
                   help="record only the outputs matching these comma-separated glob patterns, "
                   "e.g. 'plant.*,controller.U_eq' (time is always recorded)")
    r.add_argument("--max-values", type=float, default=-1, metavar="N",
                   help="refuse runs recording more than N values (rows x columns; default 2e8 "
                   "for the CSV; 0 = no limit)")
    r.add_argument("--realtime", type=float, nargs="?", const=1.0, default=None, metavar="FACTOR",
                   help="hold each step to the wall clock: FACTOR 1 (the default) = real time, "
                        "0.5 = half speed; achieved timing in the sidecar's 'realtime' (docs/hil.md)")
    r.add_argument("--overrun", choices=("warn", "stop"), default="warn",
                   help="with --realtime: a step that starts late counts and the run ends with a "
                        "warning (warn), or the run stops there, exit 1, rows kept (stop)")
    r.add_argument("--overrun-tolerance", type=float, default=None, metavar="SECONDS",
                   help="with --realtime: lateness that counts as an overrun (default 10%% of a period)")
    r.add_argument("--quiet", action="store_true", help="no progress and no metrics")
    _add_run_options(r)
    r.set_defaults(cosim_command=_cmd_run)

    c = sub.add_parser("check", help="check a system without running it; report every problem")
    c.add_argument("system")
    c.add_argument("--no-instantiate", action="store_true",
                   help="skip instantiating and initializing the FMUs once (in a child process)")
    _add_run_options(c)
    c.set_defaults(cosim_command=_cmd_check)

    v = sub.add_parser("validate", help="validate FMUs (fmpy's checks of the modelDescription)")
    v.add_argument("fmus", nargs="+")
    v.set_defaults(cosim_command=_cmd_validate)

    cp = sub.add_parser("compare", help="compare a result CSV with a reference inside a tube; "
                        "exit 0 all pass, 1 some fail, 2 error")
    cp.add_argument("test", help="test result: FMPy CSV, csv-compare ';' CSV, libcosim CSV or folder")
    cp.add_argument("reference", help="reference result, same formats")
    cp.add_argument("--rtol-t", type=float, default=0.002, help="relative time tolerance (of the time span)")
    cp.add_argument("--atol-t", type=float, default=0.0, help="absolute time tolerance [s]")
    cp.add_argument("--rtol-y", type=float, default=0.002, help="relative value tolerance")
    cp.add_argument("--atol-y", type=float, default=0.0, help="absolute value tolerance")
    cp.add_argument("--nominal", type=float, default=0.001, help="floor of the value scale")
    cp.add_argument("--tol", dest="signal_tols", action="append", default=[], metavar="GLOB:KEY=V,...",
                    help="tolerances for matching signals, e.g. 'controller.K*:rtol_y=0.01,atol_y=1e-6'")
    cp.add_argument("--signals", action="append", default=[], metavar="GLOB",
                    help="compare only reference signals matching GLOB (repeatable)")
    cp.add_argument("--window", metavar="T0:T1", help="compare only t in [T0, T1] (either may be empty)")
    cp.add_argument("--map", dest="maps", action="append", default=[], metavar="TEST=REF",
                    help="rename a test signal to the reference's name (repeatable)")
    cp.add_argument("--nominals-from", metavar="SIDECAR.json",
                    help="use the FMUs' nominal attributes (FMUs named in a run's sidecar) as floors")
    cp.add_argument("--report", metavar="DIR", help="write summary.json, a CSV and PNG per signal, index.html")
    cp.add_argument("--failed-only", action="store_true", help="report files for failed signals only")
    cp.add_argument("--no-plots", action="store_true", help="no PNG files in the report")
    cp.set_defaults(cosim_command=_cmd_compare)

    dr = sub.add_parser("doctor", help="check an FMU and print what a host process needs to load it")
    dr.add_argument("fmu", help=".fmu file or unzipped FMU folder")
    dr.add_argument("--env", action="store_true", help="print only the KEY=VALUE lines a non-Python host needs")
    dr.set_defaults(cosim_command=_cmd_doctor)

    from .pack import add_command as _add_pack   # cosim pack (cosim/pack.py)
    _add_pack(sub)

    for p in plugins:
        _hook(p, "add_run_arguments", r)
        _hook(p, "add_commands", sub)
    return ap


def _hook(plugin, name: str, *args):
    fn = getattr(plugin, name, None)
    return fn(*args) if fn is not None else None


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


def _log(m: str) -> None:
    print(m, file=sys.stderr)


def _load_spec(system: str, plugins):
    from . import load_system
    spec = load_system(system)
    for p in plugins:
        _hook(p, "prepare", spec, _log)
    return spec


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
                          output_interval=a.output_interval, overrides=overrides,
                          allow_unconnected=a.allow_unconnected,
                          order=[n.strip() for n in a.order.split(",")] if a.order else None,
                          progress=_progress(a.quiet), recorder=rec, max_values=max_values,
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
    may be one of them (issue 19 item 1)."""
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
    if result.ok and getattr(result, "terminated", None):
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


def _cmd_check(a, plugins) -> int:
    from .errors import ConfigError
    from .master import check_system, parse_overrides, probe, stepping_order
    from .algorithms import make
    spec = _load_spec(a.system, plugins)
    _apply_implementations(spec, a.implementations)
    overrides = parse_overrides(a.overrides)
    name = a.algorithm or spec.algorithm or "gauss-seidel"
    alg = make(name, parse_algorithm_options(a.algorithm_options))
    cs = check_system(spec, overrides, a.allow_unconnected, algorithm=alg)
    order = stepping_order(cs, spec.order)
    if not a.no_instantiate:
        problems = probe(spec, overrides, a.allow_unconnected)
        if problems:
            raise ConfigError(problems, a.system)
    for w in cs.warnings:
        print(f"cosim: warning: {w}", file=sys.stderr)
    loops = f"; {len(cs.loops)} algebraic loop{'s' if len(cs.loops) != 1 else ''}" if cs.loops else ""
    print(f"{a.system}: OK for {name}: {len(spec.components)} components, {len(spec.connections)} connections"
          f"{loops}; Gauss-Seidel order {', '.join(order)}")
    return 0


def _cmd_validate(a, plugins) -> int:
    from fmpy.validation import validate_fmu
    from .master import zip_problems
    missing = [f for f in a.fmus if not os.path.isfile(f)]
    if missing:
        raise _Usage(f"no such file: {', '.join(missing)}")
    bad = 0
    for f in a.fmus:
        zp = zip_problems(f)
        if zp:
            bad += 1
            print(f"{f}: {len(zp)} problem(s)")
            for p in zp:
                print(f"  - {p}")
            continue
        try:
            problems = validate_fmu(f)
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain exceptions on unreadable FMUs
            problems = [f"cannot be read: {exc}"]
        if problems:
            bad += 1
            print(f"{f}: {len(problems)} problem(s)")
            for p in problems:
                print(f"  - {p}")
        else:
            print(f"{f}: no problems found")
    return 1 if bad else 0


def _cmd_doctor(a, plugins) -> int:
    from .doctor import main as doctor_main
    return doctor_main(a.fmu, env_only=a.env)


def _parse_tol(items, base):
    from .compare import CompareError, Tolerance
    out = []
    for it in items:
        pattern, sep, spec = it.rpartition(":")
        if not sep or not pattern:
            raise CompareError(f"--tol {it!r}: expected GLOB:KEY=VALUE[,KEY=VALUE]")
        values = base.__dict__.copy()
        for kv in spec.split(","):
            k, eq, v = kv.partition("=")
            k = k.strip().replace("-", "_")
            if not eq or k not in values:
                raise CompareError(f"--tol {it!r}: unknown or malformed {kv!r}; keys: {', '.join(values)}")
            try:
                values[k] = float(v)
            except ValueError:
                raise CompareError(f"--tol {it!r}: {v!r} is not a number") from None
        out.append((pattern, Tolerance(**values)))
    return out


def _cmd_compare(a, plugins) -> int:
    import math
    from .compare import CompareError, Tolerance, compare_files, format_table, nominals_from_fmus, write_report
    for name in ("rtol_t", "atol_t", "rtol_y", "atol_y", "nominal"):
        v = getattr(a, name)
        if not math.isfinite(v) or v < 0:
            raise CompareError(f"--{name.replace('_', '-')} must be a finite number >= 0, got {v!r}")
    base = Tolerance(a.rtol_t, a.atol_t, a.rtol_y, a.atol_y, a.nominal)
    window = (None, None)
    if a.window:
        lo, sep, hi = a.window.partition(":")
        try:
            window = (float(lo) if lo.strip() else None, float(hi) if hi.strip() else None)
        except ValueError:
            raise CompareError(f"--window {a.window!r}: expected T0:T1 with numbers") from None
        if not sep:
            raise CompareError(f"--window {a.window!r}: expected T0:T1")
    mapping = {}
    for m in a.maps:
        k, eq, v = m.partition("=")
        if not eq or not k or not v:
            raise CompareError(f"--map {m!r}: expected TEST_NAME=REFERENCE_NAME")
        mapping[k.strip()] = v.strip()
    if a.report:
        from .compare import check_report_dir
        check_report_dir(a.report, [a.test, a.reference, a.nominals_from])   # before the comparison's work
    nominals = nominals_from_fmus(a.nominals_from) if a.nominals_from else None
    c = compare_files(a.test, a.reference, mapping=mapping, tolerance=base,
                      per_signal=_parse_tol(a.signal_tols, base), signals=a.signals or None,
                      window=window, nominals=nominals, keep_arrays=bool(a.report))
    print(format_table(c))
    if a.report:
        index = write_report(c, a.report, failed_only=a.failed_only, plots=not a.no_plots)
        print(f"report: {index}")
    return 0 if c.passed else 1


def main(argv: Optional[List[str]] = None) -> int:
    """The command line. Called without ``argv`` (as the ``cosim`` program) it owns the
    process: after a pythonfmu FMU was loaded it leaves through :func:`_leave` instead
    of returning, which skips the C-level exit handlers where pythonfmu 0.7.0's binary
    reads freed memory (docs/reliability.md)."""
    if argv is None:
        _guard_streams()
    rc = _main(argv)
    if argv is None:
        from . import master
        if master.PYTHONFMU_LOADED:
            _leave(rc)
    return rc


class _SafeStream:
    """stdout/stderr of the ``cosim`` program: a write or flush that fails (a closed pipe, as
    ``cosim run ... | head -1`` leaves it; EIO) sends the rest of the stream to /dev/null
    instead of raising. A closed output stream is not the run's failure: the results and
    figures are still written and the exit code is the run's (docs/reliability.md)."""

    def __init__(self, stream, fd: int):
        self._s, self._fd, self.broken = stream, fd, False

    def _lost(self) -> None:
        self.broken = True
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, self._fd)      # later flushes of the buffer (also at exit) succeed
            os.close(null)
        except OSError:
            pass

    def write(self, text):
        if self.broken:
            return len(text)
        try:
            return self._s.write(text)
        except (OSError, ValueError):
            self._lost()
            return len(text)

    def flush(self):
        if self.broken:
            return
        try:
            self._s.flush()
        except (OSError, ValueError):
            self._lost()

    def isatty(self):
        try:
            return (not self.broken) and self._s.isatty()
        except (OSError, ValueError):
            return False

    def __getattr__(self, name):
        return getattr(self._s, name)


def _guard_streams() -> None:
    """Before anything else, when ``cosim`` owns the process: a standard descriptor that is
    closed (``>&-``, ``2>&-``) is opened on /dev/null -- else the first file the run opens
    would get descriptor 1 or 2, and whatever an FMU prints would land in the results -- and
    stdout/stderr become :class:`_SafeStream`."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            try:
                null = os.open(os.devnull, os.O_RDWR)
                if null != fd:
                    os.dup2(null, fd)
                    os.close(null)
            except OSError:
                pass
    for name, fd in (("stdout", 1), ("stderr", 2)):
        stream = getattr(sys, name)
        if stream is None:
            stream = open(fd, "w", closefd=False)
        if not isinstance(stream, _SafeStream):
            setattr(sys, name, _SafeStream(stream, fd))


def _leave(rc: int) -> None:
    """Flush, run the Python-level exit handlers (they remove the unzipped .ssp folders),
    then end the process without finalizing the interpreter or running the C-level exit
    handlers. Every result file is written and closed before this point."""
    import atexit
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    os._exit(rc if isinstance(rc, int) else 1)


def _main(argv: Optional[List[str]] = None) -> int:
    import signal
    from .plugins import load_plugins
    plugins = load_plugins()
    ap = _parser(plugins)
    a = ap.parse_args(argv)
    if a.command is None:
        ap.print_help()
        return 2
    from .errors import CosimError
    known: tuple = (CosimError, _Usage)
    for p in plugins:
        known += tuple(getattr(p, "user_errors", ()) or ())
    if hasattr(signal, "SIGXFSZ"):     # `ulimit -f`: let a write fail with EFBIG, not kill us
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

    def _term(signum, frame):
        raise KeyboardInterrupt
    old_term = signal.signal(signal.SIGTERM, _term)
    try:
        generic = getattr(a, "cosim_command", None)
        if generic is not None:
            return generic(a, plugins)
        return a.handler(a)
    except known as exc:
        print(f"cosim {a.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: still one line, the traceback on request
        if os.environ.get("COSIM_DEBUG"):
            raise
        msg = " ".join(str(exc).split())
        print(f"cosim {a.command}: internal error: {type(exc).__name__}: {msg} ({REPORT_HINT}; "
              "set COSIM_DEBUG=1 for the traceback)", file=sys.stderr)
        return 3
    finally:
        signal.signal(signal.SIGTERM, old_term)
