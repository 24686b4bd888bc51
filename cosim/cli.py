"""Command line: ``cosim {run,check,validate,build,stability,bench}``.

``run``, ``check`` and ``validate`` are generic (any FMI 2.0 co-simulation
FMUs). ``build``, ``stability``, ``bench``, the default system of ``run`` and
the walking metrics/plots come from this project's tooling (legsea_tools),
imported only here. Flags are the keyword arguments of :func:`cosim.simulate`.

Exit codes: 0 success; 1 the simulation ran but failed (the rows computed so
far are written); 2 bad input (one line on stderr, no traceback); 3 internal error.
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import List, Optional


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="INST.VAR=VALUE",
                   help="set a parameter or input start value, e.g. --set plant.D=0.8 (repeatable)")
    p.add_argument("--allow-unconnected", action="store_true",
                   help="let inputs that are neither connected nor set keep their start values")


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="cosim", description="FMI 2.0 co-simulation master (fmpy) and the legsea "
                 "project's tools. Run `cosim COMMAND --help` for each command.")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    r = sub.add_parser("run", help="run a system (.ssd/.ssp); default: the walking scenario")
    r.add_argument("system", nargs="?", help="SSP system file; default scenarios/walking.ssd")
    r.add_argument("--start", type=float, help="start time [s] (default: the .ssd's, else 0)")
    r.add_argument("--stop", type=float, help="stop time [s] (default: the .ssd's DefaultExperiment)")
    r.add_argument("--step", type=float, help="communication step size [s] (default: the .ssd's)")
    r.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), help="master algorithm")
    r.add_argument("--output-interval", type=float, help="recording interval [s], a multiple of --step")
    r.add_argument("--order", help="Gauss-Seidel stepping order, comma separated component names")
    r.add_argument("--out", help="CSV to write (default results/<system name>.csv); a .json sidecar "
                   "is written next to it")
    r.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    r.add_argument("--transient", type=float, default=2.0, help="seconds excluded from the metrics")
    r.add_argument("--quiet", action="store_true", help="no progress and no metrics")
    _add_run_options(r)

    c = sub.add_parser("check", help="check a system without running it; report every problem")
    c.add_argument("system")
    _add_run_options(c)

    v = sub.add_parser("validate", help="validate FMUs (fmpy's checks of the modelDescription)")
    v.add_argument("fmus", nargs="+")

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

    dr = sub.add_parser("doctor", help="check an FMU and print what a host process needs to load it")
    dr.add_argument("fmu", help=".fmu file or unzipped FMU folder")
    dr.add_argument("--env", action="store_true", help="print only the KEY=VALUE lines a non-Python host needs")

    b = sub.add_parser("build", help="build the project's FMUs into fmus/ (only what changed)")
    b.add_argument("--force", action="store_true", help="rebuild even if up to date")

    s = sub.add_parser("stability", help="find the largest stable communication step of the walking loop")
    s.add_argument("--stop", type=float, default=10.0, help="simulated time per run [s]")
    s.add_argument("--fmu", action="store_true",
                   help="confirm the boundary by co-simulating the FMUs just inside and outside it")
    s.add_argument("--bound", type=float, default=0.1,
                   help="a run is stable if finite and max |x1 - xm1| after 2 s stays below this [rad]")

    stu = sub.add_parser("study", help="MRAC vs PID in named scenarios: CSV and Markdown tables, plots")
    stu.add_argument("--out", default="results/study", help="output folder")
    stu.add_argument("--stop", type=float, default=10.0, help="simulated time per run [s]")

    be = sub.add_parser("bench", help="time the walking co-simulation (against the same loop "
                        "in-process) and the CSV comparison")
    be.add_argument("--repeats", type=int, default=5)
    be.add_argument("--stop", type=float, default=10.0)
    be.add_argument("--step", type=float, default=1e-3)
    be.add_argument("--only", choices=("walking", "compare"), help="run one benchmark (default both)")
    be.add_argument("--sweep", action="store_true", help="time 64 walks on 1 and 2 Dask workers")  # sweep-branch hook
    from legsea_tools.sweep import add_parser as _sweep_parser  # sweep-branch hook: moves to the plugin
    _sweep_parser(sub)  # sweep-branch hook
    return ap


def _progress(quiet: bool):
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


def _cmd_run(a) -> int:
    from . import load_system, simulate
    from .master import parse_overrides
    from .results import write_csv, write_sidecar

    project = None
    try:
        import legsea_tools.scenario as project
    except ImportError:
        pass
    system = a.system
    if system is None:
        if project is None:
            raise _Usage("no system given (and the project's default scenario is not installed)")
        system = str(project.WALKING_SSD)
    spec = load_system(system)
    if project is not None and any(_inside(c.source, project.ROOT / "fmus") for c in spec.components):
        project.ensure_fmus(log=lambda m: print(m, file=sys.stderr))
    overrides = parse_overrides(a.overrides)
    out = a.out or os.path.join("results", f"{spec.name or 'result'}.csv")
    result = simulate(spec, start=a.start, stop=a.stop, step=a.step, algorithm=a.algorithm,
                      output_interval=a.output_interval, overrides=overrides,
                      allow_unconnected=a.allow_unconnected,
                      order=[n.strip() for n in a.order.split(",")] if a.order else None,
                      progress=_progress(a.quiet))
    for w in result.warnings:
        print(f"cosim: warning: {w}", file=sys.stderr)
    if not result.rows:
        print(f"cosim: error: {result.message}", file=sys.stderr)
        return 1
    write_csv(result, out)
    side = write_sidecar(result, out)
    st = result.settings
    print(f"{'ran' if result.ok else 'FAILED after'} {result.steps} steps of {st['step']:g} s "
          f"({st['algorithm']}) in {result.wall_time:.2f} s wall; wrote {out} and {side}")
    if not result.ok:
        print(f"cosim: error: {result.message}", file=sys.stderr)
        return 1
    if project is not None and not a.quiet:
        project.report(result.df, out, plots=not a.no_plots, transient=a.transient)
    return 0


def _inside(path: str, folder) -> bool:
    try:
        return os.path.commonpath([os.path.abspath(path), os.path.abspath(folder)]) == os.path.abspath(folder)
    except ValueError:
        return False


def _cmd_check(a) -> int:
    from . import load_system
    from .master import check_system, parse_overrides, stepping_order
    spec = load_system(a.system)
    cs = check_system(spec, parse_overrides(a.overrides), a.allow_unconnected)
    for w in cs.warnings:
        print(f"cosim: warning: {w}", file=sys.stderr)
    print(f"{a.system}: OK: {len(spec.components)} components, {len(spec.connections)} connections; "
          f"Gauss-Seidel order {', '.join(stepping_order(cs, spec.order))}")
    return 0


def _cmd_validate(a) -> int:
    from fmpy.validation import validate_fmu
    bad = 0
    for f in a.fmus:
        if not os.path.isfile(f):
            print(f"{f}: error: no such file", file=sys.stderr)
            bad += 1
            continue
        problems = validate_fmu(f)
        if problems:
            bad += 1
            print(f"{f}: {len(problems)} problem(s)")
            for p in problems:
                print(f"  - {p}")
        else:
            print(f"{f}: no problems found")
    return 1 if bad else 0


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


def _cmd_compare(a) -> int:
    from .compare import CompareError, Tolerance, compare_files, format_table, nominals_from_fmus, write_report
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
    nominals = nominals_from_fmus(a.nominals_from) if a.nominals_from else None
    c = compare_files(a.test, a.reference, mapping=mapping, tolerance=base,
                      per_signal=_parse_tol(a.signal_tols, base), signals=a.signals or None,
                      window=window, nominals=nominals, keep_arrays=bool(a.report))
    print(format_table(c))
    if a.report:
        index = write_report(c, a.report, failed_only=a.failed_only, plots=not a.no_plots)
        print(f"report: {index}")
    return 0 if c.passed else 1


class _Usage(Exception):
    pass


def main(argv: Optional[List[str]] = None) -> int:
    ap = _parser()
    a = ap.parse_args(argv)
    if a.command is None:
        ap.print_help()
        return 2
    from .errors import CosimError
    known: tuple = (CosimError, _Usage)
    try:
        from legsea_core.errors import ParameterError
        from legsea_tools.build import BuildError
        known += (ParameterError, BuildError)
    except ImportError:
        pass
    try:
        if a.command == "run":
            return _cmd_run(a)
        if a.command == "check":
            return _cmd_check(a)
        if a.command == "validate":
            return _cmd_validate(a)
        if a.command == "doctor":
            from .doctor import main as doctor_main
            return doctor_main(a.fmu, env_only=a.env)
        if a.command == "compare":
            return _cmd_compare(a)
        if a.command == "build":
            from legsea_tools.build import build
            for name, path, rebuilt in build(force=a.force, log=lambda m: None):
                print(f"{'built' if rebuilt else 'up to date'}: {path}")
            return 0
        if a.command == "stability":
            from legsea_tools.stability import main as stability_main
            return stability_main(stop=a.stop, fmu=a.fmu, bound=a.bound)
        if a.command == "study":
            from legsea_tools.study import main as study_main
            return study_main(out=a.out, stop=a.stop)
        if getattr(a, "handler", None) is not None:  # sweep-branch hook: plugin commands
            return a.handler(a)  # sweep-branch hook
        if a.command == "bench" and a.sweep:  # sweep-branch hook
            from legsea_tools.bench import sweep_main  # sweep-branch hook
            return sweep_main(stop=a.stop, step=a.step)  # sweep-branch hook
        if a.command == "bench":
            rc = 0
            if a.only in (None, "walking"):
                from legsea_tools.bench import main as bench_main
                rc = bench_main(repeats=a.repeats, stop=a.stop, step=a.step)
            if a.only in (None, "compare"):
                from .compare import benchmark
                rc = rc or benchmark(repeats=a.repeats)
            return rc
    except known as exc:
        print(f"cosim {a.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: still one line, the traceback on request
        if os.environ.get("COSIM_DEBUG"):
            raise
        print(f"cosim {a.command}: internal error: {type(exc).__name__}: {exc} "
              "(set COSIM_DEBUG=1 for the traceback)", file=sys.stderr)
        return 3
    return 2
