"""The motor voltage limit's effect on tracking (docs/model.md, "Motor voltage limit").

    python -m legsea_tools.voltage_limit [--limits 0,12,24,48] [--stop 60]

Walks the default loop (scenarios/walking.ssd's settings) and the tracking mode
(scenarios/walking_tracking.ssd's: prefilter, phi'' from the model, gamma_r = 50, sigma = 0.001,
x_m(0) = (0.2, 0)) in process (legsea_core.closed_loop, 1 ms, Gauss-Seidel) with the plant's
supply limit U_v_max (legsea_core.supply; 0 = none) and prints per run: the peak |U_v*| the motor
gets, the fraction of samples at the limit, max |x1 - r| and max |x1 - x_m1| after 2 s, and the
burst detector's verdict (legsea_tools.longwalk.per_cycle) over the walk.
"""
from __future__ import annotations

import argparse
import math
import sys
from typing import Dict, List, Optional

from .study_args import nonnegative_numbers


def loops() -> Dict[str, object]:
    from legsea_core.params import ControllerParams
    return {"default": ControllerParams(),
            "tracking": ControllerParams(tracking="prefilter", derivative_mode="model", gamma_r=50.0,
                                         sigma_mod=0.001, xm0=(0.2, 0.0))}


def measure(loop: str, limit: float, stop: float) -> Dict[str, object]:
    """One walk; the row of the table."""
    import numpy as np
    import pandas as pd
    from legsea_core.closed_loop import simulate
    from legsea_core.supply import MotorSupply
    from . import longwalk
    d = simulate(control=loops()[loop], stop=stop, supply=MotorSupply(U_v_max=limit))
    status = d.pop("status")
    df = pd.DataFrame(d)
    t = df["time"].to_numpy()
    after = t >= 2.0
    v = np.abs(df["plant.U_v"].to_numpy())
    x1 = df["plant.phi"].to_numpy()
    row = {"loop": loop, "U_v_max": limit, "status": status, "peak_U_v": float(np.max(v)),
           "at_limit": float(np.mean(v[1:] >= limit * (1 - 1e-12))) if limit > 0 else 0.0,
           "max_x1_r": float(np.max(np.abs(x1 - df["reference.r"].to_numpy())[after])),
           "max_e1": float(np.max(np.abs(x1 - df["controller.xm1"].to_numpy())[after]))}
    # the plant FMU stops where the SEA's lever arm vanishes (components._plant_step); the in-process
    # loop does not, so the walk is cut there, as an FMU run would be
    from legsea_core.geometry import singular_angle
    from legsea_core.params import PlantParams
    lo = singular_angle(PlantParams().derived())
    out = np.sin(x1 - lo) <= 1e-3
    if status == "ok" and out.any():
        status = f"phi leaves the SEA's working range at t = {t[np.argmax(out)]:.3f} s"
    row["status"] = status
    row["peak_U_v_after"] = float(np.max(v[after]))
    s = longwalk.per_cycle(df, 2.0, 1.0)["summary"] if status == "ok" else {}
    row["burst"] = s.get("burst", math.nan)
    row["burst_time_s"] = s.get("burst_time_s", math.nan)
    return row


def table(rows: List[Dict[str, object]], stop: float) -> str:
    out = [f"| loop | U_v_max [V] | peak \\|U_v*\\| [V] (after 2 s) | samples at the limit | max \\|x1 − r\\| after 2 s [rad] "
           f"| max \\|e1\\| after 2 s [rad] | burst in {stop:g} s |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lim = "none" if r["U_v_max"] == 0 else f"{r['U_v_max']:g}"
        if r["status"] != "ok":
            out.append(f"| {r['loop']} | {lim} | FAILED: {r['status']} | | | | |")
            continue
        b = "YES, from %.1f s" % r["burst_time_s"] if r["burst"] == 1.0 else ("no" if r["burst"] == 0.0 else "-")
        out.append(f"| {r['loop']} | {lim} | {r['peak_U_v']:.1f} ({r['peak_U_v_after']:.1f}) | {100 * r['at_limit']:.2f} % | "
                   f"{r['max_x1_r']:.4f} | {r['max_e1']:.4f} | {b} |")
    return "\n".join(out)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m legsea_tools.voltage_limit", description=__doc__.split("\n\n")[0])
    ap.add_argument("--limits", default="0,12,24,48", help="U_v_max values in V, 0 = none (default 0,12,24,48)")
    ap.add_argument("--loops", default="default,tracking", help="default,tracking")
    ap.add_argument("--stop", type=float, default=60.0, help="walk length in s (default 60)")
    a = ap.parse_args(argv)
    limits = nonnegative_numbers("voltage_limit", "limits", a.limits)
    if limits is None:
        return 2
    names = a.loops.split(",")
    bad = [n for n in names if n not in loops()]
    if bad or not a.stop > 4.0:
        print(f"voltage_limit: error: --loops from {', '.join(loops())} (got {a.loops!r}), --stop above 4 s "
              f"(got {a.stop!r})", file=sys.stderr)
        return 2
    rows = [measure(n, v, a.stop) for n in names for v in limits]
    print(table(rows, a.stop))
    return 0


if __name__ == "__main__":
    sys.exit(main())
