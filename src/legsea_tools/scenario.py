"""The default walking scenario: build what changed, run walking.ssd, write CSV, JSON, plots.

``WALKING_SSD`` is ``scenarios/walking.ssd`` of the project folder: the
checkout's, or for a regular install the per-user copy next to the FMUs that
``cosim build`` makes there (:mod:`legsea_tools.resources`).
"""
from __future__ import annotations

from pathlib import Path


def __getattr__(name):
    # resolved on use, not on import: installed, this writes the per-user scenarios/
    from . import resources
    if name == "WALKING_SSD":
        return resources.scenarios_dir() / "walking.ssd"
    if name == "RESULTS":
        return resources.project_dir() / "results"
    if name == "ROOT":
        resources.scenarios_dir()
        return resources.project_dir()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def ensure_fmus(log=print, names=None) -> None:
    """Rebuild every FMU (or those of ``names``) whose sources changed since its last build."""
    from .build import build
    build(log=log, names=names)


def report(df, csv_path: str, plots: bool = True, transient: float = 2.0, log=print,
           window=None) -> dict:
    """Metrics (printed) and plots next to the CSV, if the result is a walking loop.
    ``window``: (start, stop) [s] of the plots (the metrics are of the whole run)."""
    from . import analysis
    missing = analysis.missing_columns(df)
    if missing:
        if set(missing) >= set(analysis.REQUIRED) - {"time"}:   # not a walking loop at all: nothing to say
            return {}
        # part of a walking loop (after --record): name every missing column, the user can add them
        log(f"(no walking metrics, plots or burst check: they need the columns "
            f"{', '.join(analysis.REQUIRED)}; this result has no {', '.join(missing)})")
        return {}
    m = analysis.metrics(df, transient)
    log("metrics:")
    log(analysis.format_metrics(m))
    warning = analysis.burst_warning(m)
    if warning:
        log(warning)
    if plots:
        out = Path(csv_path).parent
        stem = Path(csv_path).stem
        for p in analysis.plot(df, str(out), prefix=stem, window=window):
            log(f"wrote {p}")
        if not analysis.has_gains(df):
            log("(no Fig. 5: the controller has no adaptive gains)")
    # JSON-friendly (NaN -> None): the flat metrics plus the per-cycle arrays under "per_cycle"
    from .longwalk import per_cycle
    period = m.get("period_s")
    cycles = per_cycle(df, transient, period if period == period else None)   # NaN: no period found
    out_m = {k: _json_float(v) for k, v in m.items()}
    out_m["per_cycle"] = {k: [_json_float(v) for v in vs] for k, vs in cycles["cycles"].items()}
    return out_m


def _json_float(v):
    v = float(v)
    return v if v == v and v not in (float("inf"), float("-inf")) else None
