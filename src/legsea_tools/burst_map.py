"""The bursting map (docs/robust.md, "The bursting map"): ``make burstmap``.

    python -m legsea_tools.burst_map [--steps 0.25,0.5,1,2] [--modes difference,filtered,model]
        [--algorithms gauss-seidel,jacobi] [--adaptation on,off] [--stop 600] [--jobs 1] [--out DIR]

One 600 s walk of the nominal loop per cell of communication step (ms) × phi'' mode × master
algorithm × adaptation ('on': the paper's laws of Eq. 45; 'off': adaptation_scale = 0 with the
gains fixed at theta*, legsea_core.controller.ideal_gains). In-process loop
(legsea_core.closed_loop, the FMU run's computation: docs/model.md, "The torque, explained"),
recorded every 2 ms (every step above 2 ms), on the sweep engine (a FunctionRunner: resumable
from ``--out``, one Dask worker by default). Per cell: the burst detector's verdict and first
burst time (legsea_tools.longwalk), the last cycle's max |x1 - x_m1| and max |x1 - x_m1| after 2 s.
Writes ``burst_map.csv`` and ``burst_map.md`` in ``--out``.
"""
from __future__ import annotations

import argparse
import hashlib
import math
import sys
import time
from pathlib import Path
from typing import List, Optional

from . import ROOT

STEPS_MS = (0.25, 0.5, 1.0, 2.0)
MODES = ("difference", "filtered", "model")
ALGORITHMS = ("gauss-seidel", "jacobi")
ADAPTATION = ("on", "off")
COLUMNS = ("step_ms", "mode", "algorithm", "adaptation", "status", "burst", "burst_time_s", "burst_cycles",
           "cycle_max_e1_last", "max_abs_e1_after", "wall_s")


def control(mode: str, adaptation: str):
    from legsea_core.controller import ideal_gains
    from legsea_core.params import ControllerParams
    if adaptation == "on":
        return ControllerParams(derivative_mode=mode)
    p = ControllerParams()
    th = ideal_gains(p.nominal.derived(), p.Am, p.Bm)
    return ControllerParams(derivative_mode=mode, adaptation_scale=0.0, Kx0=th[:2], Kr0=th[2], Theta0=th[3:])


def walk(case):
    """The sweep task: one walk -> the burst detector's summary."""
    import pandas as pd
    from legsea_core.closed_loop import simulate
    from . import longwalk
    from .sweep import RunOutput
    p = case.params
    h = p["step_ms"] * 1e-3
    every = max(1, int(round(2e-3 / h)))
    t0 = time.perf_counter()
    d = simulate(control=control(p["mode"], p["adaptation"]), step=h, stop=case.settings["stop"],
                 scheme=p["algorithm"], record_every=every)
    wall = time.perf_counter() - t0
    status = d.pop("status")
    df = pd.DataFrame(d)
    s = longwalk.per_cycle(df, 2.0, 1.0)["summary"] if len(df) > 4 else {}
    import numpy as np
    t = df["time"].to_numpy()
    e1 = np.abs(df["plant.phi"].to_numpy() - df["controller.xm1"].to_numpy())
    m = {"burst": s.get("burst", math.nan), "burst_time_s": s.get("burst_time_s", math.nan),
         "burst_cycles": s.get("burst_cycles", math.nan), "cycle_max_e1_last": s.get("cycle_max_e1_last", math.nan),
         "max_abs_e1_after": float(np.max(e1[t >= 2.0])) if np.any(t >= 2.0) else math.nan, "wall_s": wall}
    ok = status == "ok"
    return RunOutput("ok" if ok else "failed", "" if ok else str(status), df, len(df) - 1, wall, metrics=m)


def cases(steps, modes, algorithms, adaptation, stop: float):
    import legsea_core
    from . import longwalk
    from .sweep import Case, case_key
    h = hashlib.sha256(b"burst_map")
    for f in sorted(Path(legsea_core.__file__).parent.glob("*.py")) + [Path(longwalk.__file__), Path(__file__)]:
        h.update(f.read_bytes())
    out = []
    for s in steps:
        for mode in modes:
            for alg in algorithms:
                for ad in adaptation:
                    params = {"step_ms": float(s), "mode": mode, "algorithm": alg, "adaptation": ad}
                    settings = {"stop": float(stop), "step": float(s) * 1e-3, "algorithm": alg}
                    key = case_key(h.hexdigest(), settings, params, (), 2.0, False, runner="burst_map")
                    out.append(Case(len(out), key, "burst_map", params, settings, {}))
    return out


def table(rows) -> str:
    out = ["| step [ms] | φ̈ | algorithm | adaptation | burst | first burst [s] | burst cycles | last-cycle max \\|e1\\| [rad] "
           "| max \\|e1\\| after 2 s [rad] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"] != "ok":
            out.append(f"| {r['step_ms']:g} | {r['mode']} | {r['algorithm']} | {r['adaptation']} | FAILED "
                       f"({str(r.get('message', ''))[:60]}) | | | | |")
            continue
        b = {1.0: "YES", 0.0: "no"}.get(r["burst"], "-")
        bt = f"{r['burst_time_s']:.1f}" if r["burst"] == 1.0 else "-"
        out.append(f"| {r['step_ms']:g} | {r['mode']} | {r['algorithm']} | {r['adaptation']} | {b} | {bt} | "
                   f"{r['burst_cycles']:.0f} | {r['cycle_max_e1_last']:.3g} | {r['max_abs_e1_after']:.3g} |")
    return "\n".join(out)


def _list(text, known, what, conv=str, default=None):
    try:
        vals = [conv(x.strip()) for x in text.split(",")] if text else list(default or known)
    except ValueError:
        raise ValueError(f"--{what}s must be a comma-separated list of numbers, got {text!r}") from None
    bad = [v for v in vals if known is not None and v not in known]
    if bad:
        raise ValueError(f"unknown {what} {bad!r}; known: {', '.join(map(str, known))}")
    return vals


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m legsea_tools.burst_map", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", help="communication steps in ms (default 0.25,0.5,1,2)")
    ap.add_argument("--modes", help="phi'' modes (default difference,filtered,model)")
    ap.add_argument("--algorithms", help="gauss-seidel,jacobi (default both)")
    ap.add_argument("--adaptation", help="on,off (default both)")
    ap.add_argument("--stop", type=float, default=600.0)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default=str(ROOT / "results" / "burst_map"))
    a = ap.parse_args(argv)
    try:
        steps = _list(a.steps, None, "step", float, STEPS_MS)
        if not all(s > 0.0 for s in steps):
            raise ValueError(f"steps must be positive, got {steps!r}")
        todo = cases(steps, _list(a.modes, MODES, "mode"), _list(a.algorithms, ALGORITHMS, "algorithm"),
                     _list(a.adaptation, ADAPTATION, "adaptation"), a.stop)
    except ValueError as exc:
        print(f"burst_map: error: {exc}", file=sys.stderr)
        return 2
    if not a.stop > 4.0 or a.jobs < 1:
        print(f"burst_map: error: --stop must exceed 4 s and --jobs be at least 1, got {a.stop!r}, {a.jobs!r}",
              file=sys.stderr)
        return 2
    import pandas as pd
    from .sweep import FunctionRunner, run_sweep
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    res = run_sweep(todo, FunctionRunner(walk, "burst_map"), metrics=(), transient=2.0, out=out / "runs",
                    workers=a.jobs, progress=True)
    by_key = {r["key"]: r for r in res.table.to_dict("records")}
    rows = []
    for c in todo:
        r = by_key[c.key]
        rows.append({**c.params, "status": r["status"], "message": r.get("message", ""),
                     **{k: r.get(k, math.nan) for k in COLUMNS[5:]}})
    pd.DataFrame(rows).to_csv(out / "burst_map.csv", index=False)
    md = (f"{len(rows)} walks of {a.stop:g} s ({res.ran} run now, {res.skipped} resumed), "
          f"{time.perf_counter() - t0:.0f} s wall, {a.jobs} worker(s).\n\n" + table(rows) + "\n")
    (out / "burst_map.md").write_text(md)
    print(md)
    print(f"wrote {out / 'burst_map.csv'} and {out / 'burst_map.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
