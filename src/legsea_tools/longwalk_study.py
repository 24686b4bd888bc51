"""Long-walk study: the paper's adaptive laws vs each robust modification vs the PID (docs/robust.md).

    python -m legsea_tools.longwalk_study [--stop 600] [--jobs 2] [--out results/longwalk]
    (or: make longwalk)

Every law walks ``--stop`` seconds at Gauss-Seidel and at Jacobi, with the
nominal plant and with the plant's damping D and mass m 20 % above Table I
(the controllers keep Table I as their nominal model). The runs use the
in-process loop (legsea_core.closed_loop.simulate, which equals the FMU
co-simulation to 1e-12, tests/test_fmus.py and tests/test_longwalk.py), so
the whole study runs in minutes on two cores; samples are recorded every
2 ms (Nyquist 250 Hz, well above the bursts' ~28 Hz). The walks run on the
sweep engine (legsea_tools.sweep.run_sweep, a local Dask cluster of ``--jobs``
worker processes or ``--scheduler``): each walk is one case, its metrics a
row and its per-cycle arrays kept with it in ``OUT/runs/done.jsonl``, so the
same command again resumes an interrupted study. Writes ``longwalk.csv`` (one
row per run: the walking metrics of legsea_tools.analysis.metrics, for the
PID those that need no adaptive gain), ``longwalk.md`` (the table of
docs/robust.md), per-cycle plots ``cycles_<plant>_<algorithm>.png`` and the
engine's ``runs/runs.parquet``, ``runs/runs.csv``, ``runs/sweep.json``.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from . import ROOT

# the recommended robust setting (shipped as scenarios/walking_robust.ssd), as ControllerParams fields
RECOMMENDED = {"sigma_mod": 1e-3}
# the tracking mode as shipped in scenarios/walking_tracking.ssd (docs/robust.md says why these):
# the command r_c has ~5 x the amplitude of r, so gamma_r is 1/40 of the paper's, phi'' from the model
TRACKING = dict(RECOMMENDED, tracking="prefilter", derivative_mode="model", gamma_r=50.0, xm0=(0.2, 0.0))


def fmu_parameters(kw: Dict[str, object]) -> Dict[str, object]:
    """ControllerParams fields -> the MRAC FMU's parameter names (vectors as name_1, name_2)."""
    out: Dict[str, object] = {}
    for k, v in kw.items():
        if isinstance(v, tuple):
            for i, x in enumerate(v):
                out[f"{k}_{i + 1}"] = float(x)
        else:
            out[k] = v
    return out


def _ideal_prior() -> Dict[str, float]:
    """prior_<gain> = theta* of the nominal model (legsea_core.controller.ideal_gains)."""
    from legsea_core.controller import ideal_gains
    from legsea_core.params import ControllerParams
    p = ControllerParams()
    return dict(zip(("prior_Kx1", "prior_Kx2", "prior_Kr", "prior_Theta1", "prior_Theta2"),
                    ideal_gains(p.nominal.derived(), p.Am, p.Bm)))


PRIOR_IDEAL = _ideal_prior()
IDEAL_GAINS = dict(Kx0=(PRIOR_IDEAL["prior_Kx1"], PRIOR_IDEAL["prior_Kx2"]), Kr0=PRIOR_IDEAL["prior_Kr"],
                   Theta0=(PRIOR_IDEAL["prior_Theta1"], PRIOR_IDEAL["prior_Theta2"]))

# law name -> ControllerParams fields ("pid": the cascade PID of legsea_core.pid)
LAWS = {
    "paper (Eq. 45)": {},
    "sigma-mod 1e-3 (recommended)": RECOMMENDED,
    "e-mod 1.0": {"e_mod": 1.0},
    "dead zone 1e-3": {"dead_zone": 1e-3},
    "projection Kx2<=0.35": {"projection": "box", "proj_Kx2_max": 0.35},
    # laws that leak or project around the ideal gains theta* instead of biasing toward 0
    "sigma-mod 1e-3 to theta*": dict(sigma_mod=1e-3, **PRIOR_IDEAL),
    "switching-sigma 0.1 M0 0.3 to theta*": dict(sigma_switch=0.1, sigma_switch_M0=0.3, **PRIOR_IDEAL),
    "smooth projection 0 <= Kx2 <= 0.6": {"projection": "smooth", "proj_Kx2_min": 0.0, "proj_Kx2_max": 0.6},
    "back-stepping at theta* (no adaptation)": dict(adaptation_scale=0.0, **IDEAL_GAINS),
    "tracking (sigma-mod, prefilter)": TRACKING,
    "PID": "pid",
}
PLANTS = {"nominal": {}, "D,m +20%": {"D": 0.6, "m": 2.4}, "D,m -20%": {"D": 0.4, "m": 1.6}}
SCHEMES = ("gauss-seidel", "jacobi")
RECORD_EVERY = 2
COLUMNS = ("law", "plant", "algorithm", "status", "wall_s", "burst", "burst_time_s", "burst_cycles",
           "n_cycles", "cycle_peak_tau_sea_first", "cycle_peak_tau_sea_max_ratio", "cycle_peak_tau_sea_min_ratio",
           "cycle_peak_U_eq_max_ratio", "cycle_max_e1_last", "max_abs_e1_after", "max_abs_x1_minus_r_after", "max_hf_fraction_tau_sea",
           "max_hf_fraction_U_eq", "drift_Kx1_per_s", "drift_Kx2_per_s", "drift_Kr_per_s", "drift_Theta1_per_s",
           "drift_Theta2_per_s", "max_abs_Kx1", "max_abs_Kx2", "max_abs_Kr", "max_abs_Theta1", "max_abs_Theta2")


def run_one(law: str, plant: str, scheme: str, stop: float, period: float = 1.0, with_frame: bool = False):
    """One walk; returns (row of COLUMNS, per-cycle arrays) [and its DataFrame, with_frame]."""
    import numpy as np
    import pandas as pd
    from legsea_core.closed_loop import simulate
    from legsea_core.params import ControllerParams, PlantParams
    from legsea_core.pid import PidParams
    from . import analysis, longwalk
    spec = LAWS[law]
    control = PidParams() if spec == "pid" else ControllerParams(**spec)
    t0 = time.perf_counter()
    d = simulate(plant=PlantParams(**PLANTS[plant]), control=control, stop=stop, scheme=scheme,
                 record_every=RECORD_EVERY)
    wall = time.perf_counter() - t0
    status = d.pop("status")
    df = pd.DataFrame(d)
    if spec == "pid":
        lw = longwalk.per_cycle(df, 2.0, period)
        m = dict(lw["summary"])
        after = df["time"].to_numpy() >= 2.0
        x1 = df["plant.phi"].to_numpy()
        m["max_abs_e1_after"] = float(np.max(np.abs(x1 - df["controller.xm1"].to_numpy())[after]))
        m["max_abs_x1_minus_r_after"] = float(np.max(np.abs(x1 - df["reference.r"].to_numpy())[after]))
    else:
        m = analysis.metrics(df, 2.0, period)
        lw = longwalk.per_cycle(df, 2.0, period)
    row = {"law": law, "plant": plant, "algorithm": scheme, "status": status, "wall_s": wall}
    for c in COLUMNS[5:]:
        row[c] = m.get(c, math.nan)
    return (row, lw["cycles"], df) if with_frame else (row, lw["cycles"])


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.3g}"


def table(rows: Sequence[Dict[str, object]]) -> str:
    """The markdown table of docs/robust.md."""
    cols = [("law", "law"), ("plant", "plant"), ("algorithm", "algorithm"), ("burst", "burst"),
            ("burst_time_s", "first burst [s]"), ("burst_cycles", "burst cycles"),
            ("cycle_peak_tau_sea_max_ratio", "max cycle peak tau / first"),
            ("max_abs_e1_after", "max abs(x1-xm1) [rad]"), ("cycle_max_e1_last", "last-cycle max abs(x1-xm1) [rad]"),
            ("max_abs_x1_minus_r_after", "max abs(x1-r) [rad]"),
            ("drift_Kx1_per_s", "Kx1 drift [1/s]"), ("drift_Kr_per_s", "Kr drift [1/s]"),
            ("max_abs_Kx1", "max abs Kx1"), ("max_abs_Kx2", "max abs Kx2")]
    out = ["| " + " | ".join(h for _, h in cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        cells = []
        for k, _ in cols:
            v = r.get(k)
            if k == "burst":
                v = {1.0: "YES", 0.0: "no"}.get(v, "-") if r.get("status") == "ok" else f"FAILED ({r['status']})"
            cells.append(_fmt(v))
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def fingerprint(law: str, plant: str) -> str:
    """What determines a walk besides its settings: the law's and the plant's definitions, the
    sampling, and the source of the core and of the metrics (a changed model is run again)."""
    import legsea_core
    from . import analysis, longwalk
    h = hashlib.sha256(json.dumps({"law": law, "spec": LAWS[law], "plant": PLANTS[plant],
                                   "record_every": RECORD_EVERY}, sort_keys=True, default=str).encode())
    for f in sorted(Path(legsea_core.__file__).parent.glob("*.py")) + [Path(analysis.__file__),
                                                                       Path(longwalk.__file__), Path(__file__)]:
        h.update(f.read_bytes())
    return h.hexdigest()


def cases(laws: Sequence[str], stop: float, plants: Sequence[str] = tuple(PLANTS), schemes: Sequence[str] = SCHEMES):
    """One sweep case per (plant, algorithm, law), in the table's order."""
    from .sweep import Case, case_key
    out = []
    for plant in plants:
        for scheme in schemes:
            for law in laws:
                params = {"law": law, "plant": plant, "algorithm": scheme}
                settings = {"stop": float(stop), "step": 1e-3, "algorithm": scheme}
                key = case_key(fingerprint(law, plant), settings, params, (), 2.0, False, runner="longwalk")
                out.append(Case(len(out), key, "longwalk", params, settings, {}))
    return out


def walk(case):
    """The sweep task: one walk in the worker -> its metrics and per-cycle arrays."""
    from .sweep import RunOutput
    p = case.params
    row, cyc, df = run_one(p["law"], p["plant"], p["algorithm"], case.settings["stop"], with_frame=True)
    status = "ok" if row["status"] == "ok" else "failed"
    return RunOutput(status, "" if status == "ok" else str(row["status"]), df, len(df) - 1, row["wall_s"],
                     metrics={c: row[c] for c in COLUMNS[5:]}, extra={"cycles": cyc})


def _names(text: str, known) -> List[str]:
    """A comma-separated list of known names, some of which hold commas themselves ("D,m +20%"):
    adjacent pieces are joined while their join starts a known name."""
    out: List[str] = []
    for piece in (x.strip() for x in text.split(",")):
        if out and out[-1] not in known and any(k.startswith(out[-1] + ",") for k in known):
            out[-1] = out[-1] + "," + piece
        else:
            out.append(piece)
    return out


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="cosim longwalk", description=__doc__.split("\n\n")[0])
    ap.add_argument("--stop", type=float, default=600.0, help="walk duration [s] (default 600)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes of the local Dask cluster (default 2)")
    ap.add_argument("--scheduler", help="run on an existing Dask cluster (tcp://HOST:8786) instead; "
                    "its workers need the project installed (docs/studies.md)")
    ap.add_argument("--out", default=str(ROOT / "results" / "longwalk"), help="output folder")
    ap.add_argument("--laws", help="comma-separated subset of: " + ", ".join(LAWS))
    # argparse formats help with %: the plants' names hold one
    ap.add_argument("--plants", help=("comma-separated subset of: " + ", ".join(PLANTS)).replace("%", "%%"))
    ap.add_argument("--algorithms", help="comma-separated subset of: " + ", ".join(SCHEMES))
    a = ap.parse_args(argv)
    plants = _names(a.plants, PLANTS) if a.plants else list(PLANTS)
    schemes = [x.strip() for x in a.algorithms.split(",")] if a.algorithms else list(SCHEMES)
    for what, got, known in (("plant", plants, PLANTS), ("algorithm", schemes, SCHEMES)):
        bad = [x for x in got if x not in known]
        if bad:
            print(f"cosim longwalk: error: unknown {what}(s) {bad!r}; known: {', '.join(known)}", file=sys.stderr)
            return 2
    if not a.stop > 4.0:
        print(f"cosim longwalk: error: --stop must be more than 4 s (the transient and a cycle), got {a.stop!r}",
              file=sys.stderr)
        return 2
    if a.jobs < 1:
        print(f"cosim longwalk: error: --jobs must be at least 1, got {a.jobs!r}", file=sys.stderr)
        return 2
    laws = list(LAWS)
    if a.laws:
        laws = _names(a.laws, LAWS)
        bad = [x for x in laws if x not in LAWS]
        if bad:
            print(f"cosim longwalk: error: unknown law(s) {bad!r}; known: {', '.join(LAWS)}", file=sys.stderr)
            return 2
    import pandas as pd
    from . import longwalk
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    from .sweep import FunctionRunner, SweepError, run_sweep
    todo = cases(laws, a.stop, plants, schemes)
    t0 = time.perf_counter()
    # minutes of work: say what runs, and show progress (a bar on a terminal, else a line every ~10 %)
    print(f"cosim longwalk: {len(todo)} walks of {a.stop:g} s ({len(laws)} laws x {len(plants)} plants x "
          f"{len(schemes)} algorithms) on {a.jobs} worker(s); finished runs in {out / 'runs'} are reused",
          file=sys.stderr)
    try:
        res = run_sweep(todo, FunctionRunner(walk, "longwalk"), metrics=(), transient=2.0, out=out / "runs",
                        workers=a.jobs, scheduler=a.scheduler, progress=True)
    except SweepError as exc:
        print(f"cosim longwalk: error: {exc}", file=sys.stderr)
        return 2
    by_key = {r["key"]: r for r in res.table.to_dict("records")}
    rows, results = [], {}
    for c in todo:
        r = by_key[c.key]
        row = {**c.params, "status": r["status"], "wall_s": r["wall_time"]}
        for col in COLUMNS[5:]:
            row[col] = r.get(col, math.nan)
        rows.append(row)
        results[(row["law"], row["plant"], row["algorithm"])] = (row, res.extras.get(c.key, {}).get("cycles", {}))
        b = row["burst"]
        print(f"{row['law']:32s} {row['plant']:9s} {row['algorithm']:12s} {row['status']:>4s}  burst "
              f"{'YES at %.1f s' % row['burst_time_s'] if b == 1.0 else 'no'}  "
              f"peak tau ratio {row['cycle_peak_tau_sea_max_ratio']:.3f}  "
              f"max|x1-xm1| {row['max_abs_e1_after']:.4f}  ({row['wall_s']:.0f} s)", flush=True)
    pd.DataFrame(rows, columns=list(COLUMNS)).to_csv(out / "longwalk.csv", index=False)
    where = f"on {a.scheduler}" if a.scheduler else f"with {a.jobs} worker processes"
    md = (f"Long walks of {a.stop:g} s, 1 ms step, in-process loop on the sweep engine "
          f"(legsea_tools.longwalk_study); {len(rows)} runs ({res.ran} run now, {res.skipped} resumed) in "
          f"{time.perf_counter() - t0:.0f} s wall {where}.\n\n" + table(rows) + "\n")
    (out / "longwalk.md").write_text(md)
    print(f"wrote {out / 'longwalk.csv'} and {out / 'longwalk.md'}")
    for plant in plants:
        for scheme in schemes:
            cycles = {law: results[(law, plant, scheme)][1] for law in laws}
            name = f"cycles_{'nominal' if plant == 'nominal' else 'off'}_{scheme}.png"
            p = longwalk.plot_cycles(cycles, str(out / name), title=f"per gait cycle: plant {plant}, {scheme}")
            print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
