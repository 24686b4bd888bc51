"""The studies the paper could not do, and its Section 4 claims one by one (``make studies``).

    python -m legsea_tools.claims [--mc 500] [--workers N] [--scheduler ADDR] [--out results/studies]
    python -m legsea_tools.claims --claims-only --mc 40 --workers 1    # docs/paper_claims.md alone

The claims' rows and verdicts are computed by legsea_tools.claim_table with the rules of
legsea_tools.verdicts (each row states its rule and thresholds).

Every figure in the two documents it writes comes from runs made here, on the sweep
engine (legsea_tools.sweep), resumed from ``--out``:

- docs/studies.md, between its GENERATED markers: Monte Carlo over the plant (m, D, k,
  zeta) with the controllers' nominal model, MRAC and PID; one-at-a-time scans and a grid
  of the adaptation gains;
- docs/paper_claims.md (whole file): each claim of Section 4, our figure, the conditions,
  a verdict; the search for conditions that give the paper's 9 N.m torque peak.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence


from . import ROOT
from .claim_table import E1, E2, GAINS, TREND_WINDOWS, window_metric  # noqa: F401 - re-exported
from .claims_common import (BEGIN, END, EXTRA, FACTORS, MC_RANGES, METRICS, NOMINAL,  # noqa: F401 - re-exported
                            _oat_mask, _q, _spearman, gain_points, settle_time)
from .claims_docs import search_lines, write_claims, write_studies  # noqa: F401 - re-exported
from .claims_figures import figures  # noqa: F401 - re-exported

class Studies:
    def __init__(self, cluster, out: Path, log=print):
        from cosim import load_system
        from .ssd import walking_ssd
        self.cl, self.out, self.log = cluster, out, log
        (out / "ssd").mkdir(parents=True, exist_ok=True)
        self.specs = {}
        for name, kw in {"mrac": dict(controller="mrac"), "pid": dict(controller="pid"),
                         "mrac_step": dict(controller="mrac", disturbance={"step_height": 0.3, "step_time": 5.0}),
                         "mrac_periodic": dict(controller="mrac", disturbance={"amplitude": 0.2, "frequency": 2.0})
                         }.items():
            p = out / "ssd" / f"{name}.ssd"
            p.write_text(walking_ssd(fmu_dir=str(ROOT / "fmus"), name=name, **kw))
            self.specs[name] = load_system(str(p))

    def sweep(self, name: str, system: str, points: Sequence[Dict], settings: Optional[Dict] = None,
              metrics: Sequence[str] = METRICS, series: bool = False, transient: float = 2.0):
        from .sweep import FmuRunner, build_cases, run_sweep
        spec = self.specs[system]
        st = {"stop": 10.0, "step": 1e-3, **(settings or {})}
        cases = build_cases(spec, points, {}, st, list(metrics), transient, series, system=system)
        t0 = time.perf_counter()
        r = run_sweep(cases, FmuRunner({system: spec}), metrics=list(metrics), transient=transient,
                      out=self.out / name, cluster=self.cl, series=series, progress=True,
                      info={"study": name, "system": system, "settings": st})
        self.log(f"{name}: {len(cases)} runs ({r.ran} now, {r.skipped} resumed), {r.failed} failed, "
                 f"{time.perf_counter() - t0:.1f} s")
        return r

    def series(self, name: str, r, i: int = 0):
        import pandas as pd
        return pd.read_parquet(self.out / name / "series" / f"{r.table.loc[i, 'key']}.parquet")


# ----------------------------------------------------------------------------- the studies

def run_all(st: Studies, mc: int, seed: int = 1, claims_only: bool = False) -> Dict[str, object]:
    from .sweep import Distribution, design
    R: Dict[str, object] = {}
    R["nominal"] = st.sweep("nominal", "mrac", [{}], series=True)
    pts = design((), [(k, Distribution("uniform", v)) for k, v in MC_RANGES.items()], n=mc, seed=seed,
                 method="lhs")
    R["mc_points"] = pts
    R["mc_mrac"] = st.sweep("mc_mrac", "mrac", pts)
    if not claims_only:
        R["nominal_pid"] = st.sweep("nominal_pid", "pid", [{}], series=True)
        R["mc_pid"] = st.sweep("mc_pid", "pid", pts)
    # the gains one at a time around the paper's values (walking, and a 0.3 N.m step at 5 s)
    oat = []
    for g, v0 in GAINS.items():
        for f in FACTORS:
            if f != 1.0 or g == "controller.gamma_x11":
                oat.append({**{k: GAINS[k] for k in ("controller.gamma_x11",)}, **gain_points(g, v0 * f)})
    R["oat"] = st.sweep("gains_oat", "mrac_step", oat)
    t = R["oat"].table                                  # a gain not set in a run is at the paper's value
    for g, v0 in GAINS.items():
        for col in (("controller.gamma_theta11", "controller.gamma_theta22") if g == "gamma_theta" else (g,)):
            t[col] = t[col].fillna(v0)
    if not claims_only:
        grid = [{"controller.gamma_x11": a, "controller.gamma_r": b, **gain_points("gamma_theta", c)}
                for a in (1000.0, 4000.0, 16000.0) for b in (500.0, 2000.0, 8000.0) for c in (10.0, 50.0, 250.0)]
        R["grid"] = st.sweep("gains_grid", "mrac_step", grid)
    # Theta1 under a bounded (periodic) disturbance, 30 s; and without one (claim 9b)
    R["periodic"] = st.sweep("periodic", "mrac_periodic", [{}], {"stop": 30.0}, series=True)
    R["quiet"] = st.sweep("quiet", "mrac", [{}], {"stop": 30.0}, series=True)
    # the Conclusion's "stable": the nominal walk for 600 s (burst detector of legsea_tools.longwalk)
    R["long"] = st.sweep("long", "mrac", [{}], {"stop": 600.0}, metrics=["walking"])
    # the 10 ms sampling: the default derivative mode and the analytic one, both algorithms
    R["ten_ms"] = st.sweep("ten_ms", "mrac", [{"controller.derivative_mode": m, "algorithm": a}
                                               for m in ("difference", "model") for a in ("gauss-seidel", "jacobi")],
                           {"step": 0.01})
    # the search for the paper's 9 N.m peak: initial state and gains, gait, plant (4 s runs)
    ranges = {"plant.phi0": (-0.4, 1.2), "controller.Kx0_1": (-1.0, 1.0), "controller.Kx0_2": (-1.0, 1.0),
              "controller.Kr0": (-1.0, 1.0), "controller.Theta0_1": (-2.0, 2.0), "controller.Theta0_2": (-2.0, 2.0),
              "reference.period": (0.5, 2.0), "reference.scale": (0.5, 2.0), "plant.m": (1.0, 4.0),
              "plant.D": (0.25, 2.0)}
    R["search_ranges"] = ranges
    R["search"] = st.sweep("search_9Nm", "mrac", design((), [(k, Distribution("uniform", v))
                                                            for k, v in ranges.items()], n=200,
                                                           seed=seed + 1, method="lhs"), {"stop": 4.0})
    one = {"plant.phi0": [0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.1, 1.2], "reference.scale": [0.5, 1.0, 1.5, 2.0, 3.0],
           "reference.period": [0.25, 0.5, 1.0, 2.0], "controller.Theta0_1": [0.0, 1.03, 5.0],
           "controller.xm0_1": [0.0, 0.594]}
    R["search_one"] = st.sweep("search_one", "mrac", [{k: v} for k, vs in one.items() for v in vs], {"stop": 4.0})
    return R


def write_docs(st: Studies, R, docs: Path, paths: Dict[str, str], elapsed: float, mc: int, load,
               claims_only: bool = False) -> None:
    claims = claim_rows(st, R)
    if not claims_only:
        write_studies(R, docs, paths, mc, claims)
    write_claims(R, docs, paths, mc, claims)


def claim_rows(st: Studies, R) -> List[Dict[str, str]]:
    """The claims table (legsea_tools.claim_table) from the studies' runs."""
    from .claim_table import Context, rows
    cx = Context(nominal=R["nominal"].table.iloc[0], d=st.series("nominal", R["nominal"]), oat=R["oat"].table,
                 periodic=(R["periodic"].table.iloc[0], st.series("periodic", R["periodic"])),
                 quiet=(R["quiet"].table.iloc[0], st.series("quiet", R["quiet"])), long=R["long"].table.iloc[0],
                 ten_ms=R["ten_ms"].table, mc=R["mc_mrac"].table, search_one=R["search_one"].table)
    return rows(cx)


def main(argv: Optional[Sequence[str]] = None) -> int:
    from .scenario import ensure_fmus
    from .sweep import Cluster
    ap = argparse.ArgumentParser(prog="python -m legsea_tools.claims", description=__doc__.split("\n\n")[0])
    ap.add_argument("--mc", type=int, default=500, help="Monte Carlo runs per controller")
    ap.add_argument("--workers", type=int)
    ap.add_argument("--scheduler")
    ap.add_argument("--out", default=str(ROOT / "results" / "studies"))
    ap.add_argument("--docs", default=str(ROOT / "docs"))
    ap.add_argument("--claims-only", action="store_true",
                    help="only the runs docs/paper_claims.md needs, and only that file (studies.md untouched)")
    a = ap.parse_args(argv)
    ensure_fmus(log=lambda m: print(m, file=sys.stderr))
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    docs = Path(a.docs)
    with Cluster(a.workers, a.scheduler) as cl:
        st = Studies(cl, Path(a.out))
        R = run_all(st, a.mc, claims_only=a.claims_only)
        R["workers"] = cl.n_workers
    elapsed = time.perf_counter() - t0
    paths = figures(st, R, docs / "img", a.claims_only)
    write_docs(st, R, docs, paths, elapsed, a.mc, (load0, os.getloadavg()[0]), a.claims_only)
    print(f"wrote {'' if a.claims_only else str(docs / 'studies.md') + ' and '}{docs / 'paper_claims.md'} "
          f"({elapsed / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
