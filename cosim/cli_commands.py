"""The other generic commands: ``cosim check`` (check a system and instantiate it once in a
child process), ``cosim validate`` (fmpy's checks of FMUs), ``cosim doctor`` (what a host
needs to load an FMU) and ``cosim compare`` (its tolerances, window and mapping options;
the comparison is :mod:`cosim.compare`). ``cosim run`` is :mod:`cosim.cli_run`."""
from __future__ import annotations

import os
import sys

from .cli_options import _Usage, _apply_implementations, _load_spec, parse_algorithm_options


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
