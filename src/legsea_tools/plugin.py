"""This project's plugin for the generic ``cosim`` command line (entry point ``cosim.plugins``).

The master (``cosim``) imports nothing of the project; through this plugin (contract in
:mod:`cosim.plugins`) the command line gets:

- the commands ``build``, ``stability``, ``study``, ``bench``, ``sweep``, ``longwalk`` and
  ``rig`` (the plant served over the NetworkBridge protocol, docs/hil.md);
- for ``cosim run``: the default system (scenarios/walking.ssd), rebuilding the project's
  FMUs that a system uses before it runs, and after a run the walking metrics and plots
  (``--transient``, ``--no-plots``).

Arguments are checked here, before any work, so that a wrong value is exit 2 with one
line naming it (``bench --repeats 0``, ``stability --stop 0``, ``run --transient 20`` on a
10 s run).
"""
from __future__ import annotations

import math
import os
from typing import Optional

name = "legsea"


class PluginUsageError(ValueError):
    """A command-line value of the project's commands is wrong (exit 2)."""


def _user_errors() -> tuple:
    from legsea_core.errors import ParameterError
    from .build import BuildError
    return (PluginUsageError, ParameterError, BuildError)


user_errors = _user_errors()


def _finite(label: str, v: float, low: float = 0.0, strict: bool = True) -> float:
    if v is None or not math.isfinite(v) or (v <= low if strict else v < low):
        raise PluginUsageError(f"{label} must be a finite number {'>' if strict else '>='} {low:g}, got {v!r}")
    return v


# ----------------------------------------------------------------------------- commands

def add_commands(sub) -> None:
    b = sub.add_parser("build", help="build the project's FMUs into fmus/ (only what changed)")
    b.add_argument("--force", action="store_true", help="rebuild even if up to date")
    b.set_defaults(handler=_build)

    s = sub.add_parser("stability", help="find the largest stable communication step of the walking loop")
    s.add_argument("--stop", type=float, default=10.0, help="simulated time per run [s] (> 2, the transient)")
    s.add_argument("--fmu", action="store_true",
                   help="confirm the boundary by co-simulating the FMUs just inside and outside it")
    s.add_argument("--bound", type=float, default=0.1,
                   help="a run is stable if finite and max |x1 - xm1| after 2 s stays below this [rad]")
    s.set_defaults(handler=_stability)

    stu = sub.add_parser("study", help="MRAC vs PID in named scenarios: CSV and Markdown tables, plots")
    stu.add_argument("--out", default="results/study", help="output folder")
    stu.add_argument("--stop", type=float, default=10.0, help="simulated time per run [s] (> 2, the transient)")
    stu.set_defaults(handler=_study)

    for p in (s, stu):   # both run their cases on the sweep engine (Dask)
        p.add_argument("--workers", type=int, help="local Dask worker processes (default: one per core)")
        p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                       help="run on an existing Dask cluster instead of a local one")
    from .sweep_cli import add_parser as add_sweep
    add_sweep(sub)

    lw = sub.add_parser("longwalk", help="long walks: the paper's laws vs the robust ones vs the PID "
                        "(docs/robust.md)")
    lw.add_argument("--stop", type=float, default=600.0, help="walk duration [s] (default 600)")
    lw.add_argument("--jobs", type=int, default=2, help="worker processes of the local Dask cluster (default 2)")
    lw.add_argument("--scheduler", metavar="tcp://HOST:8786",
                    help="run on an existing Dask cluster instead of a local one")
    lw.add_argument("--out", help="output folder (default results/longwalk); the same again resumes")
    lw.add_argument("--laws", help="comma-separated subset of the laws (default all)")
    lw.set_defaults(handler=_longwalk)

    be = sub.add_parser("bench", help="time the walking co-simulation (against the same loop "
                        "in-process) and the CSV comparison")
    be.add_argument("--repeats", type=int, default=5)
    be.add_argument("--stop", type=float, default=10.0)
    be.add_argument("--step", type=float, default=1e-3)
    be.add_argument("--only", choices=("walking", "compare", "recording", "startup", "master", "isolation"),
                    help="run one benchmark (default walking and compare; recording: the CSV and Parquet "
                         "writers alone; startup: cosim run --stop 0.001; master: this master against "
                         "the one-module master of before the algorithm interface; isolation: FMUs in worker "
                         "processes against in process; all also part of walking)")
    be.add_argument("--sweep", action="store_true",
                    help="instead: 64 walks on 1 and on 2 local Dask workers (parallel efficiency)")
    be.set_defaults(handler=_bench)

    rg = sub.add_parser("rig", help="serve the plant FMU over the NetworkBridge protocol (UDP), in real "
                        "time, for walking_hil.ssd (docs/hil.md)")
    rg.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    rg.add_argument("--port", type=int, default=50510, help="UDP port (default 50510; 0 = any free one)")
    rg.add_argument("--fmu", default=None, help="the plant FMU served (default fmus/LegSeaPlant.fmu, rebuilt "
                    "if its sources changed)")
    rg.add_argument("--set", dest="values", action="append", default=[], metavar="NAME=VALUE",
                    help="a plant parameter, on top of those of walking.ssd (phi0=0.2)")
    rg.add_argument("--drop-every", type=int, default=0, metavar="N",
                    help="TEST/DIAGNOSTIC: do not answer every Nth step (a lost reply)")
    rg.add_argument("--no-pacing", action="store_true",
                    help="DIAGNOSTIC: step as fast as steps arrive, not in real time")
    rg.set_defaults(handler=_rig)


def _longwalk(a) -> int:
    from .longwalk_study import main
    argv = ["--stop", repr(a.stop), "--jobs", str(a.jobs)]
    argv += ["--out", a.out] if a.out else []
    argv += ["--laws", a.laws] if a.laws else []
    argv += ["--scheduler", a.scheduler] if a.scheduler else []
    return main(argv)


def _build(a) -> int:
    from .build import build
    for _name, path, rebuilt in build(force=a.force, log=lambda m: None):
        print(f"{'built' if rebuilt else 'up to date'}: {path}")
    return 0


def _rig(a) -> int:
    if not 0 <= a.port <= 65535:
        raise PluginUsageError(f"--port must be in 0..65535, got {a.port!r}")
    if a.drop_every < 0:
        raise PluginUsageError(f"--drop-every must be >= 0, got {a.drop_every!r}")
    values = None
    if a.values:
        values = {}
        for item in a.values:
            k, sep, v = item.partition("=")
            try:
                values[k.strip()] = float(v)
            except ValueError:
                sep = ""
            if not sep or not k.strip():
                raise PluginUsageError(f"--set expects NAME=NUMBER, got {item!r}")
    fmu = a.fmu
    if fmu is None:
        from .build import build
        from . import resources
        build(names=["LegSeaPlant"], log=lambda m: None)
        fmu = str(resources.fmu_dir() / "LegSeaPlant.fmu")
    elif not os.path.isfile(fmu):
        raise PluginUsageError(f"--fmu {fmu!r}: no such file")
    from .rig import serve
    try:
        return serve(fmu, a.host, a.port, values, a.drop_every, not a.no_pacing,
                     log=lambda m: print(m, flush=True))
    except ValueError as exc:
        raise PluginUsageError(str(exc)) from None
    except OSError as exc:
        raise PluginUsageError(f"cannot listen on udp {a.host}:{a.port}: {exc}") from None


TRANSIENT = 2.0     # the metrics' transient in stability and study


def _stability(a) -> int:
    _finite("--stop", a.stop, TRANSIENT)
    _finite("--bound", a.bound)
    from .stability import main
    return main(stop=a.stop, fmu=a.fmu, bound=a.bound, **_cluster(a))


def _study(a) -> int:
    _finite("--stop", a.stop, TRANSIENT)
    if not a.out.strip():
        raise PluginUsageError("--out must name a folder")
    if os.path.exists(a.out) and not os.path.isdir(a.out):
        raise PluginUsageError(f"--out {a.out!r} exists and is not a folder")
    from .study import main
    return main(out=a.out, stop=a.stop, **_cluster(a))


def _cluster(a) -> dict:
    if a.workers is not None and a.workers < 1:
        raise PluginUsageError(f"--workers must be at least 1, got {a.workers!r}")
    return dict(workers=a.workers, scheduler=a.scheduler)


def _bench(a) -> int:
    if a.repeats < 1:
        raise PluginUsageError(f"--repeats must be at least 1, got {a.repeats!r}")
    _finite("--stop", a.stop)
    _finite("--step", a.step)
    if a.step > a.stop:
        raise PluginUsageError(f"--step ({a.step!r}) must not be longer than --stop ({a.stop!r})")
    if a.sweep:
        from .bench import sweep_main
        return sweep_main(stop=a.stop, step=a.step)
    rc = 0
    if a.only == "recording":
        from .bench import _recording
        _recording(a.repeats)
        return 0
    if a.only == "isolation":
        from .bench import isolation
        return isolation(repeats=a.repeats, stop=a.stop, step=a.step)
    if a.only == "master":
        from .bench import master_against
        return master_against(repeats=a.repeats, stop=a.stop, step=a.step)
    if a.only == "startup":
        from .bench import _startup
        _startup(a.repeats)
        return 0
    if a.only in (None, "walking"):
        from .bench import main
        rc = main(repeats=a.repeats, stop=a.stop, step=a.step)
    if a.only in (None, "compare"):
        from cosim.compare import benchmark
        rc = rc or benchmark(repeats=a.repeats)
    return rc


# ----------------------------------------------------------------------------- cosim run hooks

def add_run_arguments(p) -> None:
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    p.add_argument("--plot-window", metavar="START:STOP", default=None,
                   help="plot only this span [s], e.g. 0:10 or 590: (the metrics are of the whole run)")
    p.add_argument("--transient", type=float, default=None,
                   help=f"seconds excluded from the metrics (default {TRANSIENT:g}; 0 for a run "
                   "that is not longer than that)")
    p.add_argument("--max-lost", type=float, default=MAX_LOST, metavar="PERCENT",
                   help=f"a NetworkBridge run (walking_hil.ssd) that lost more than PERCENT of its replies "
                   f"fails, exit 1 (default {MAX_LOST:g}; any loss is one warning line, also with --quiet)")


#: --max-lost's default [% of the steps]. On the shared 2-core machine the real-time HIL run at
#: walking_hil's 0.8 ms timeout lost 0.71 % and 0.11 % (docs/hil.md) with phi inside the tube;
#: a rig that dies or a second client loses most replies (61 % and 92 % were measured). 2 % passes
#: every working loop measured and fails a broken one at once.
MAX_LOST = 2.0

#: the figures ``analysis.plot`` writes next to the result, ``<stem>_<name>.png``
FIGURES = ("fig2_angle", "fig3_errors", "fig4_torque", "fig5_gains")


def default_system() -> Optional[str]:
    from .scenario import WALKING_SSD
    return str(WALKING_SSD)


def _project_fmus(spec) -> list:
    """The names (as `cosim build` knows them) of the project's FMUs the system uses, with
    the FMUs a C FMU's build reads (its pythonfmu twin), in build order."""
    from . import ROOT
    from .build import NATIVE3, NATIVE_BASE, all_names
    folder = os.path.abspath(ROOT / "fmus")
    used = set()
    for c in spec.components:
        try:
            src = os.path.abspath(c.source)
            if os.path.commonpath([src, folder]) == folder and src.endswith(".fmu"):
                used.add(os.path.relpath(src, folder)[:-len(".fmu")].replace(os.sep, "/"))
        except ValueError:
            continue
    for n in list(used):
        base = NATIVE_BASE.get(n) or NATIVE3.get(n)
        if base:
            used.add(base)
    return [n for n in all_names() if n in used]


def prepare(spec, log) -> None:
    """Rebuild the project's FMUs that the system uses whose sources changed (only those:
    checking all of them is a third of a short run's start-up)."""
    names = _project_fmus(spec)
    if names:
        from .scenario import ensure_fmus
        ensure_fmus(log=log, names=names)


def check_run(args, spec) -> None:
    """Before the run: --transient must leave something to measure."""
    transient = getattr(args, "transient", None)
    start = args.start if args.start is not None else (spec.start_time or 0.0)
    stop = args.stop if args.stop is not None else spec.stop_time
    span = stop - start if stop is not None and math.isfinite(stop) and math.isfinite(start) else None
    window = getattr(args, "plot_window", None)
    if window is not None:
        from .analysis import parse_window
        try:
            lo, hi = parse_window(window)
        except ValueError as exc:
            raise PluginUsageError(f"--plot-window: {exc}") from None
        if stop is not None and lo is not None and math.isfinite(stop) and lo >= stop:
            raise PluginUsageError(f"--plot-window {window!r} starts at or after the run's end ({stop!r} s)")
    max_lost = getattr(args, "max_lost", MAX_LOST)
    if max_lost is None or not math.isfinite(max_lost) or not 0.0 <= max_lost <= 100.0:
        raise PluginUsageError(f"--max-lost must be a percentage in 0..100, got {max_lost!r}")
    if transient is None:
        args.transient = TRANSIENT if span is None or span > TRANSIENT else 0.0
        return
    _finite("--transient", transient, 0.0, strict=False)
    if span is not None and transient >= span and not args.quiet:
        raise PluginUsageError(f"--transient ({transient!r} s) must be shorter than the run "
                               f"({stop - start!r} s): no time would be left for the metrics")


def outputs(out, args) -> list:
    """The figures a run to ``out`` writes after it (none with --no-plots); the master refuses the
    run if one of them is an input or a file that is not a PNG."""
    if getattr(args, "no_plots", False) or getattr(args, "quiet", False):
        return []
    from pathlib import Path
    return [str(Path(out).parent / f"{Path(out).stem}_{n}.png") for n in FIGURES]


def lost_replies(result) -> Optional[tuple]:
    """(lost, steps, [bridge instances]) of a run with NetworkBridge components, else None."""
    cols = [c for c in result.columns if c.endswith(".lost_packets")]
    if not cols or not result.steps:
        return None
    df = result.df
    if not len(df):
        return None
    lost = sum(int(df[c].iloc[-1]) for c in cols)
    return lost, result.steps * len(cols), [c.rsplit(".", 1)[0] for c in cols]


def verdict(result, out, args, log) -> Optional[str]:
    """After every run, also with --quiet: a HIL run's lost replies are one warning line, or,
    beyond --max-lost, the run's failure (exit 1, the sidecar's status "failed"; the rows are kept)."""
    got = lost_replies(result)
    if got is None or got[0] == 0:
        return None
    lost, steps, names = got
    pct = 100.0 * lost / steps
    max_lost = getattr(args, "max_lost", MAX_LOST)
    what = (f"{lost} of {steps} replies of the rig lost ({pct:.3g} %; {', '.join(names)}: "
            "each a step that kept the last sample)")
    if pct > max_lost:
        return f"{what}, more than --max-lost {max_lost:g} %; the rows are written"
    log(f"cosim: warning: {what}")
    return None


def report(result, out, args, log) -> Optional[dict]:
    """Walking metrics (printed) and plots next to the CSV; nothing for other systems."""
    from cosim.errors import ConfigError
    from cosim.util import require
    try:
        require("pandas", "cosim run's report (metrics, figures)")
    except ConfigError as exc:       # the result is written; say what the rest needs, in one line
        log(f"{exc} (the result is written)")
        return None
    from .scenario import report as walking_report
    from .analysis import parse_window
    df = result.df
    m = walking_report(df, out, plots=not getattr(args, "no_plots", False),
                       transient=getattr(args, "transient", None) or 0.0,
                       window=parse_window(getattr(args, "plot_window", None))) or {}
    # a NetworkBridge's counters (walking_hil.ssd): their final values go in the sidecar's metrics
    for col in df.columns:
        if col.endswith((".lost_packets", ".late_packets")) and len(df):
            m[col] = int(df[col].iloc[-1])
            log(f"{col}: {m[col]}")
    return m or None


plugin = __import__(__name__, fromlist=["name"])    # the module itself is the plugin object
