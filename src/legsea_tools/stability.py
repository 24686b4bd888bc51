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


def boundary(results: List[Tuple[float, bool]]) -> Optional[float]:
    last = None
    for h, ok in results:
        if not ok:
            break
        last = h
    return last


def main(stop: float = 10.0, fmu: bool = False, bound: float = 0.1) -> int:
    print(f"stable: finite and max |x1 - xm1| after 2 s < {bound:g} rad over {stop:g} s; "
          "in-process loop, same equations and call order as the FMUs")
    print("mode        algorithm     " + " ".join(f"{h:>5g}" for h in GRID_MS) + "   boundary"
          + "\n" + " " * 26 + "(communication step in ms)")
    found = {}
    for mode in MODES:
        for scheme in SCHEMES:
            res = []
            cells = []
            for h in GRID_MS:
                ok, worst = run_in_process(h * 1e-3, mode, scheme, stop, bound)
                res.append((h, ok))
                cells.append(f"{worst:5.3f}" if ok else "  div")
            b = boundary(res)
            found[(mode, scheme)] = b
            print(f"{mode:<11} {scheme:<13} " + " ".join(cells) + f"   {b if b else '<1'} ms")
    print("(cells: max |x1 - xm1| after 2 s in rad; 'div' = diverged or over the bound)")
    if fmu:
        from legsea_core.params import ControllerParams
        default_mode = ControllerParams().derivative_mode   # what the FMU runs by default
        b = found[(default_mode, "gauss-seidel")]
        if b is None:
            print("no stable grid step for the default configuration; nothing to confirm")
            return 1
        nxt = next((h for h in GRID_MS if h > b), None)
        from cosim import load_system, simulate
        from .scenario import WALKING_SSD, ensure_fmus
        ensure_fmus()
        spec = load_system(str(WALKING_SSD))
        for h in (b, nxt):
            if h is None:
                continue
            step = h * 1e-3
            n = int(round(stop / step))
            r = simulate(spec, step=step, stop=n * step)
            df = r.df
            ok, worst = verdict(df["time"], df["plant.phi"], df["controller.xm1"], bound) if r.ok \
                else (False, math.inf)
            print(f"FMU co-simulation, {default_mode} (default) / gauss-seidel, step {h:g} ms: "
                  f"{'stable' if ok else 'NOT stable'} (max |x1 - xm1| after 2 s = {worst:.4f} rad"
                  + ("" if r.ok else f"; {r.message}") + ")")
    return 0
