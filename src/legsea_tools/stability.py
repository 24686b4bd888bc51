"""Largest stable communication step of the walking loop (``cosim stability``).

For each derivative mode of the controller and each master algorithm, the
closed loop is run in-process (same equations and call order as the FMU
co-simulation, see legsea_core.closed_loop) on a grid of step sizes; a run
is *stable* when every signal stays finite and max |x1 - xm1| after 2 s is
below ``bound``. The boundary is the largest grid step below which every
grid step is stable. ``--fmu`` confirms the default configuration's boundary by
co-simulating the real FMUs at the boundary step and the next grid step.
"""
from __future__ import annotations

import math
from typing import List, Optional, Tuple

GRID_MS = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 20.0)
MODES = ("model", "difference", "filtered")
SCHEMES = ("gauss-seidel", "jacobi")


def verdict(time, x1, xm1, bound: float, transient: float = 2.0) -> Tuple[bool, float]:
    vals = [abs(a - b) for t, a, b in zip(time, x1, xm1) if t >= transient]
    if not vals or not all(math.isfinite(v) for v in vals):
        return False, math.inf
    worst = max(vals)
    return worst < bound, worst


def run_in_process(step: float, mode: str, scheme: str, stop: float, bound: float):
    from legsea_core.closed_loop import simulate
    from legsea_core.params import ControllerParams
    n = int(round(stop / step))
    d = simulate(control=ControllerParams(derivative_mode=mode), step=step, stop=n * step, scheme=scheme)
    if d["status"] != "ok":
        return False, math.inf
    return verdict(d["time"], d["plant.phi"], d["controller.xm1"], bound)


METRIC = "max_abs:plant.phi-controller.xm1@2:"    # the verdict's max |x1 - xm1| after 2 s
PARAMS = ("controller.derivative_mode", "algorithm", "step")


def in_process_case(case):
    """Engine runner (in a worker): one grid cell, the in-process loop of legsea_core.closed_loop."""
    import time
    import pandas as pd
    from legsea_core.closed_loop import simulate
    from legsea_core.params import ControllerParams
    from .sweep import RunOutput
    p = case.params
    step = p["step"]
    n = int(round(case.settings["stop"] / step))
    t0 = time.perf_counter()
    d = simulate(control=ControllerParams(derivative_mode=p["controller.derivative_mode"]), step=step,
                 stop=n * step, scheme=p["algorithm"])
    wall = time.perf_counter() - t0
    status = d.pop("status")
    df = pd.DataFrame(d)
    return RunOutput("ok" if status == "ok" else "failed", "" if status == "ok" else status, df,
                     max(0, len(df) - 1), wall)


def core_fingerprint() -> str:
    """sha256 of the core's sources: the in-process loop's results change only with them."""
    import hashlib
    from . import ROOT
    h = hashlib.sha256()
    for f in sorted((ROOT / "src" / "legsea_core").rglob("*.py")):
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def grid_cases(stop: float):
    from .sweep import Case, case_key
    fp = "in-process:" + core_fingerprint()
    cases = []
    for mode in MODES:
        for scheme in SCHEMES:
            for h in GRID_MS:
                params = {"controller.derivative_mode": mode, "algorithm": scheme, "step": h * 1e-3}
                settings = {"stop": float(stop), "step": h * 1e-3, "algorithm": scheme}
                key = case_key(fp, settings, {"controller.derivative_mode": mode}, [METRIC], 2.0, False,
                               runner="legsea-closed-loop")
                cases.append(Case(len(cases), key, "in-process", params, settings,
                                  {"controller.derivative_mode": mode}))
    return cases


def stable(row, bound: float) -> bool:
    v = row[METRIC]
    return row["status"] == "ok" and math.isfinite(v) and v < bound


def stability_map(df, bound: float, path) -> None:
    """Heat map per algorithm: derivative mode x step, colour max |x1 - xm1| after 2 s, X = unstable."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    fig, axes = plt.subplots(len(SCHEMES), 1, figsize=(10, 2.2 + 1.3 * len(SCHEMES)), sharex=True)
    good = [r[METRIC] for _, r in df.iterrows() if stable(r, bound)]
    vmax = max(good) if good else bound
    for ax, scheme in zip(np.atleast_1d(axes), SCHEMES):
        z = np.full((len(MODES), len(GRID_MS)), np.nan)
        for i, mode in enumerate(MODES):
            for j, h in enumerate(GRID_MS):
                r = df[(df["controller.derivative_mode"] == mode) & (df["algorithm"] == scheme)
                       & (np.isclose(df["step"], h * 1e-3))]
                if len(r) and stable(r.iloc[0], bound):
                    z[i, j] = r.iloc[0][METRIC]
                else:
                    ax.text(j, i, "X", ha="center", va="center", color="red", fontsize=9)
        im = ax.imshow(z, aspect="auto", cmap="viridis", vmin=0.0, vmax=vmax, origin="lower")
        ax.set_yticks(range(len(MODES)), MODES)
        ax.set_title(f"{scheme}: max |x1 - xm1| after 2 s [rad] (X: diverged or >= {bound:g} rad)", fontsize=9)
    ax.set_xticks(range(len(GRID_MS)), [f"{h:g}" for h in GRID_MS])
    ax.set_xlabel("communication step [ms]")
    fig.colorbar(im, ax=list(np.atleast_1d(axes)))
    fig.savefig(path, dpi=100)
    plt.close(fig)


def boundary(results: List[Tuple[float, bool]]) -> Optional[float]:
    last = None
    for h, ok in results:
        if not ok:
            break
        last = h
    return last


def main(stop: float = 10.0, fmu: bool = False, bound: float = 0.1, workers: Optional[int] = None,
         scheduler: Optional[str] = None, out: str = "results/stability", cluster=None) -> int:
    """The grid on the sweep engine (Dask; resumed from ``out``), then the table."""
    from pathlib import Path
    import numpy as np
    from .sweep import FunctionRunner, run_sweep
    print(f"stable: finite and max |x1 - xm1| after 2 s < {bound:g} rad over {stop:g} s; "
          "in-process loop, same equations and call order as the FMUs")
    cases = grid_cases(stop)
    res = run_sweep(cases, FunctionRunner(in_process_case, "legsea closed loop"), metrics=[METRIC],
                    out=out, workers=workers, scheduler=scheduler, cluster=cluster,
                    info={"study": "cosim stability", "bound": bound, "stop": stop})
    df = res.table
    print("mode        algorithm     " + " ".join(f"{h:>5g}" for h in GRID_MS) + "   boundary"
          + "\n" + " " * 26 + "(communication step in ms)")
    found = {}
    for mode in MODES:
        for scheme in SCHEMES:
            res_ = []
            cells = []
            for h in GRID_MS:
                r = df[(df["controller.derivative_mode"] == mode) & (df["algorithm"] == scheme)
                       & (np.isclose(df["step"], h * 1e-3))].iloc[0]
                ok = stable(r, bound)
                res_.append((h, ok))
                cells.append(f"{r[METRIC]:5.3f}" if ok else "  div")
            b = boundary(res_)
            found[(mode, scheme)] = b
            print(f"{mode:<11} {scheme:<13} " + " ".join(cells) + f"   {b if b else '<1'} ms")
    print("(cells: max |x1 - xm1| after 2 s in rad; 'div' = diverged or over the bound)")
    png = Path(out) / "stability_map.png"
    stability_map(df, bound, png)
    print(f"wrote {Path(out) / 'runs.parquet'}, {Path(out) / 'runs.csv'} and {png} "
          f"({res.ran} runs now, {res.skipped} resumed, {res.wall_time:.1f} s)")
    if fmu:
        from legsea_core.params import ControllerParams
        default_mode = ControllerParams().derivative_mode   # what the FMU runs by default
        b = found[(default_mode, "gauss-seidel")]
        if b is None:
            print("no stable grid step for the default configuration; nothing to confirm")
            return 1
        nxt = next((h for h in GRID_MS if h > b), None)
        from cosim import load_system
        from .scenario import WALKING_SSD, ensure_fmus
        from .sweep import FmuRunner, build_cases
        ensure_fmus()
        spec = load_system(str(WALKING_SSD))
        steps = [h for h in (b, nxt) if h is not None]
        fcases = build_cases(spec, [{"step": h * 1e-3} for h in steps], {}, {"stop": stop}, [METRIC], 2.0)
        ft = run_sweep(fcases, FmuRunner({"system": spec}), metrics=[METRIC], out=Path(out) / "fmu",
                       workers=workers, scheduler=scheduler, cluster=cluster, progress=False).table
        for h, (_, r) in zip(steps, ft.iterrows()):
            ok = stable(r, bound)
            worst = r[METRIC] if r["status"] == "ok" else math.inf
            print(f"FMU co-simulation, {default_mode} (default) / gauss-seidel, step {h:g} ms: "
                  f"{'stable' if ok else 'NOT stable'} (max |x1 - xm1| after 2 s = {worst:.4f} rad"
                  + ("" if r["status"] == "ok" else f"; {r['message']}") + ")")
    return 0
