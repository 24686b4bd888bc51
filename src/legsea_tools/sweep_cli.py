"""The ``cosim sweep`` command line: its parser, and the glue from the options to a design,
a checked folder, the engine and the report.

Every ``cosim`` command line builds every plugin subcommand's parser, so this module imports
nothing heavy at its top: the sweep modules (and through them Dask, pandas, matplotlib) are
imported by :func:`handle` when a sweep runs. The engine never imports this module.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path


def add_cluster_arguments(p) -> None:
    """--workers, --scheduler, --upload (shared by sweep, stability, study)."""
    p.add_argument("--workers", type=int, help="local Dask worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="run on an existing Dask cluster instead of a local one")
    p.add_argument("--upload", action="store_true",
                   help="send the FMU files to the workers (default: workers read the same paths)")


def add_parser(subparsers):
    """The ``sweep`` subcommand (for a plugin's ``add_commands``); sets ``handler``."""
    p = subparsers.add_parser("sweep", help="parameter grids and Monte Carlo runs of a system on Dask",
                              description="Parameter sweeps and Monte Carlo studies of any SSP system on Dask (docs/studies.md).")
    p.add_argument("system", help="SSP system file (.ssd or .ssp)")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=A:B:N|V1,V2,...",
                   help="a grid (start:stop:count[:log] inclusive, or a comma list); several form their product")
    p.add_argument("--sample", action="append", default=[], metavar="NAME=DIST(...)",
                   help="sampled parameter: normal(mu,sd), uniform(a,b), loguniform(a,b), "
                        "lognormal(mu,sigma), triangular(a,mode,b)")
    p.add_argument("--samples", type=int, default=0, help="number of draws (with --sample)")
    p.add_argument("--max-runs", type=int, default=None, metavar="N",
                   help="refuse a design of more runs than this (default 100000; 0 = no limit)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws (numpy PCG64)")
    p.add_argument("--design", choices=("random", "lhs"), default="random", help="plain or Latin hypercube draws")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="INST.VAR=VALUE",
                   help="a value fixed in every run (repeatable)")
    p.add_argument("--allow-unconnected", action="store_true")
    p.add_argument("--start", type=float)
    p.add_argument("--stop", type=float)
    p.add_argument("--step", type=float)
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"))
    p.add_argument("--output-interval", type=float)
    p.add_argument("--metrics", action="append", default=[], metavar="SPEC",
                   help="'walking' or FUNC:SIGNAL[-SIGNAL][@T0:T1], e.g. rms:controller.e1@2: (repeatable; "
                        "default: walking metrics if the result has them, else max_abs of every output)")
    p.add_argument("--transient", type=float, default=2.0, help="seconds excluded from the walking metrics")
    add_cluster_arguments(p)
    p.add_argument("--out", help="output folder (default results/sweep/<system>[-<grid names>][-mc-<sampled names>]); "
                                 "one holding another study is refused")
    p.add_argument("--series", action="store_true", help="also write every run's time series to DIR/series/")
    p.add_argument("--retry-failed", action="store_true", help="when resuming, run failed cases again")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--verbose", action="store_true", help="one line per finished run")
    p.set_defaults(handler=_handle)
    return p



def _handle(a) -> int:
    return handle(a)


def _check_numbers(a) -> None:
    """--transient finite and >= 0, --max-runs >= 0 (0 = no limit): before the system is read."""
    import math
    from .sweep_design import SweepError
    if not (math.isfinite(a.transient) and a.transient >= 0):
        raise SweepError(f"--transient must be a finite number of seconds >= 0, got {a.transient!r}")
    if a.max_runs is not None and a.max_runs < 0:
        raise SweepError(f"--max-runs must be >= 0 (0 = no limit), got {a.max_runs}")


def _options_design(a, spec):
    """The grids, samples and fixed values of the command line, checked and sized before any
    draw is made: (grids, samples, fixed, points)."""
    from .sweep_design import MAX_RUNS, SweepError, _name_value, _value, check_size, design, parse_grid, parse_sample
    grids = [parse_grid(g) for g in a.grid]
    samples = [parse_sample(s) for s in a.sample]
    fixed = {}
    for it in a.overrides:
        k, v = _name_value(it, "--set")
        if "." not in k:
            raise SweepError(f"--set {it!r}: run settings have their own options (--{k.replace('_', '-')})")
        fixed[k] = _value(v)
    swept = {n for n, _ in grids} | {n for n, _ in samples}
    both = sorted(swept & set(fixed))
    if both:
        raise SweepError(f"{', '.join(both)}: both fixed (--set) and swept (--grid/--sample); give one")
    check_size(grids, samples, a.samples, MAX_RUNS if a.max_runs is None else a.max_runs)
    return grids, samples, fixed, design(grids, samples, a.samples, a.seed, a.design)


def _options_metrics(a, spec):
    """The metrics asked for, or the default: walking metrics if the system has the walking
    columns, else max_abs of every Real output."""
    from .sweep_cases import system_outputs
    from .sweep_design import SweepError
    from .sweep_metrics import parse_metric, walking_columns_present
    metrics = list(a.metrics)
    for m in metrics:
        if m != "walking":
            parse_metric(m)
    outputs = system_outputs(spec)
    if not metrics:
        return ["walking"] if walking_columns_present(["time"] + outputs) else [f"max_abs:{o}" for o in outputs]
    if "walking" in metrics and not walking_columns_present(["time"] + outputs):
        raise SweepError("--metrics walking: the system has no walking columns (reference.r, plant.phi, ...)")
    return metrics


def handle(a) -> int:
    """``cosim sweep``: exit 0 when the sweep completed (some runs may have failed), 1 if all failed."""
    import cosim
    from cosim.util import require
    from . import ROOT
    for module in ("dask", "distributed", "pandas", "pyarrow"):
        require(module, "cosim sweep")
    from .sweep_cases import build_cases, check_names, check_settings, default_out
    from .sweep_design import check_workers
    from .sweep_engine import FmuRunner, run_sweep
    from .sweep_metrics import parse_metric
    from .sweep_tables import claim_folder
    log = lambda m: print(m, file=sys.stderr)   # noqa: E731
    if not a.scheduler:
        check_workers(a.workers)
    _check_numbers(a)
    spec = cosim.load_system(a.system)
    fmus = os.path.abspath(ROOT / "fmus")
    if any(os.path.abspath(c.source).startswith(fmus + os.sep) for c in spec.components):
        from .scenario import ensure_fmus
        ensure_fmus(log=log)
    grids, samples, fixed, points = _options_design(a, spec)
    metrics = _options_metrics(a, spec)
    signals = [s for m in metrics if m != "walking" for s in parse_metric(m).signals()]
    check_names(spec, list(fixed) + [n for n, _ in grids] + [n for n, _ in samples], signals)
    try:
        from cosim.master import check_system     # the master's own check of the values
        check_system(spec, {**fixed, **{k: v for k, v in (points[0] if points else {}).items() if "." in k}},
                     a.allow_unconnected)
    except (ImportError, TypeError):     # the master's internals may move; simulate checks again
        pass
    settings = dict(start=a.start, stop=a.stop, step=a.step, algorithm=a.algorithm,
                    output_interval=a.output_interval)
    cases = build_cases(spec, points, fixed, settings, metrics, a.transient, a.series)
    check_settings(spec, cases)
    out = Path(a.out) if a.out else default_out(a.system, [n for n, _ in grids], [n for n, _ in samples])
    info = {"system": os.path.abspath(a.system),
            "options": {k: v for k, v in vars(a).items() if k not in ("handler", "command")},
            "grid": {n: v for n, v in grids}, "sample": {n: str(d) for n, d in samples},
            "samples": a.samples, "design": a.design, "fixed": fixed, "settings": settings}
    study = {k: info[k] for k in ("system", "grid", "sample", "samples", "design", "fixed", "settings")}
    study.update(seed=a.seed if samples else None, metrics=metrics, transient=a.transient)
    if a.series:
        study["series"] = True
    claim_folder(out, "cosim sweep", study)
    log(f"sweep: {len(cases)} runs of {a.system} "
        f"({' x '.join(f'{n}[{len(v)}]' for n, v in grids) or 'no grid'}"
        + (f"; {a.samples} {a.design} draws, seed {a.seed}" if samples else "") + f") -> {out}")
    res = run_sweep(cases, FmuRunner({"system": spec}, a.allow_unconnected), metrics=metrics,
                    transient=a.transient, out=out, workers=a.workers, scheduler=a.scheduler,
                    series=a.series, upload=a.upload, seed=a.seed if samples else None,
                    verbose=a.verbose, retry_failed=a.retry_failed, info=info, log=log)
    return _report(a, res, out, grids, samples)


def _report(a, res, out, grids, samples) -> int:
    """Figures, summary.md and the closing line of a finished sweep."""
    from .sweep_report import plots, summary_md
    df = res.table
    pngs = [] if a.no_plots else plots(df, out, [n for n, _ in grids], [n for n, _ in samples])
    show = {"system": a.system, "seed": a.seed if samples else "-", "workers": res.info.get("workers", "-"),
            "ran now / resumed": f"{res.ran} / {res.skipped}", "wall time": f"{res.wall_time:.1f} s"}
    (out / "summary.md").write_text(summary_md(df, f"Sweep of {Path(a.system).name}", show,
                                               [n for n, _ in grids], [n for n, _ in samples], pngs))
    print(f"{len(df)} runs ({res.ran} now, {res.skipped} resumed), {res.failed} failed, "
          f"in {res.wall_time:.1f} s on {res.info.get('workers', 0)} workers; wrote {out / 'runs.parquet'}, "
          f"{out / 'runs.csv'}, {out / 'summary.md'}" + (f" and {len(pngs)} PNGs" if pngs else ""))
    return 1 if len(df) and res.failed == len(df) else 0
