"""Do the adaptive gains converge to theta* under a persistently exciting reference? (docs/studies.md,
"Parameter convergence").

    python -m legsea_tools.excitation [--stop 600] [--modes difference,model] [--figure docs/img/excitation.png]

The paper's laws (Eq. 45), in process (legsea_core.closed_loop, 1 ms, Gauss-Seidel), from zero
gains (``--from-ideal``: from theta*), with three references through the same GaitReference parameters (ReferenceParams):

- ``gait``: the default hip gait (T = 1 s, harmonics 1-4 Hz, mostly above the reference model's
  2.45 rad/s bandwidth);
- ``sines``: a sum of four sines at 0.1, 0.2, 0.3, 0.4 Hz (period 10 s; c0 = 20 deg,
  a = (15, 10, 8, 6) deg, b = (10, 8, 6, 4) deg), inside that bandwidth, r in [-0.03, 1.16] rad;
- ``sines_wide``: the same sines scaled by 1.8, r in about [-0.05, 2.09] rad, where sin x1 departs
  from x1 (the SEA's working range is (-0.549, 2.59) rad).

theta* = (Kx1*, Kx2*, Kr*, Theta1*, Theta2*) are the matching gains (legsea_core.controller.ideal_gains).
Printed: the distance |theta_hat - theta*| (Euclidean) at a few times, each gain at the end, and the
excitation level, the smallest eigenvalue of the regressor's Gram matrix (1/T) int psi psi^T dt over
the last 100 s (psi = (x1, x2, r, sin x1, 1), Eq. 45's regressor; 0 = not persistently exciting in
some direction). ``--figure`` plots the distance over time.
"""
from __future__ import annotations

import argparse
import math
import sys
from typing import Dict, List, Optional

GAINS = ("Kx1", "Kx2", "Kr", "Theta1", "Theta2")
TIMES = (10.0, 60.0, 300.0, 600.0)
MODES = ("difference", "model")


def references():
    from legsea_core.params import ReferenceParams
    return {"gait": ReferenceParams(),
            "sines": ReferenceParams(period=10.0, c0=20.0, a=(15.0, 10.0, 8.0, 6.0), b=(10.0, 8.0, 6.0, 4.0)),
            "sines_wide": ReferenceParams(period=10.0, c0=20.0, a=(15.0, 10.0, 8.0, 6.0), b=(10.0, 8.0, 6.0, 4.0),
                                          scale=1.8)}


def theta_star():
    from legsea_core.controller import ideal_gains
    from legsea_core.params import ControllerParams
    p = ControllerParams()
    return ideal_gains(p.nominal.derived(), p.Am, p.Bm)


def walk(ref: str, mode: str, stop: float, from_ideal: bool = False) -> Dict[str, object]:
    import numpy as np
    from legsea_core.closed_loop import simulate
    from legsea_core.params import ControllerParams
    from legsea_core.reference import fourier_jerk
    rp = references()[ref]
    th0 = theta_star()
    start = dict(Kx0=th0[:2], Kr0=th0[2], Theta0=th0[3:]) if from_ideal else {}
    d = simulate(control=ControllerParams(derivative_mode=mode, **start), reference=lambda t: fourier_jerk(rp, t),
                 stop=stop, record_every=10)
    status = d.pop("status")
    t = np.asarray(d["time"])
    th = np.array([d[f"controller.{g}"] for g in GAINS]).T
    dist = np.linalg.norm(th - np.asarray(theta_star()), axis=1)
    x1, x2, r = (np.asarray(d[k]) for k in ("plant.phi", "plant.phi_dot", "reference.r"))
    last = t >= t[-1] - 100.0
    psi = np.vstack([x1, x2, r, np.sin(x1), np.ones_like(x1)])[:, last]
    gram = psi @ psi.T / psi.shape[1]
    e1 = np.abs(x1 - np.asarray(d["controller.xm1"]))
    return {"ref": ref + (" (from θ*)" if from_ideal else ""), "mode": mode, "status": status, "t": t, "dist": dist, "theta_end": th[-1],
            "lambda_min": float(np.linalg.eigvalsh(gram)[0]), "r_range": (float(r.min()), float(r.max())),
            "e1_last": float(np.max(e1[t >= t[-1] - 10.0]))}


def _at(row, time: float) -> float:
    import numpy as np
    t = row["t"]
    if time > t[-1] + 1e-9:
        return math.nan
    return float(row["dist"][int(np.argmin(np.abs(t - time)))])


def table(rows: List[Dict[str, object]], times) -> str:
    ts = [tt for tt in times if any(tt <= r["t"][-1] + 1e-9 for r in rows)]
    star = theta_star()
    head = ("| reference | φ̈ | r range [rad] | " + " | ".join(f"\\|θ̂ − θ*\\| at {tt:g} s" for tt in ts)
            + " | " + " | ".join(f"{g} at the end" for g in GAINS) + " | λ_min of the Gram matrix | max \\|e1\\| in the last 10 s [rad] |")
    out = [head, "|" + "---|" * (5 + len(ts) + len(GAINS)),
           "| θ* | | | " + " | ".join("0" for _ in ts) + " | " + " | ".join(f"{v:.4g}" for v in star) + " | | |"]
    for r in rows:
        note = "" if r["status"] == "ok" else f" ({r['status']})"
        lo, hi = r["r_range"]
        out.append(f"| {r['ref']}{note} | {r['mode']} | [{lo:.2f}, {hi:.2f}] | "
                   + " | ".join(f"{_at(r, tt):.4g}" for tt in ts) + " | "
                   + " | ".join(f"{v:.4g}" for v in r["theta_end"]) + f" | {r['lambda_min']:.3g} | {r['e1_last']:.3g} |")
    return "\n".join(out)


def figure(rows, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for r in rows:
        ax.semilogy(r["t"], r["dist"], label=f"{r['ref']}, φ̈ {r['mode']}", lw=1.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|θ̂ − θ*|")
    ax.set_title("Distance of the adaptive gains to θ* (Eq. 45, zero initial gains)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m legsea_tools.excitation", description=__doc__.split("\n\n")[0])
    ap.add_argument("--stop", type=float, default=600.0)
    ap.add_argument("--modes", default=",".join(MODES), help="phi'' modes (default difference,model)")
    ap.add_argument("--refs", default="gait,sines,sines_wide", help="gait,sines,sines_wide")
    ap.add_argument("--figure", help="PNG of the distance over time")
    ap.add_argument("--from-ideal", action="store_true", help="start the gains at theta* instead of 0")
    a = ap.parse_args(argv)
    modes, refs = a.modes.split(","), a.refs.split(",")
    bad_m = [m for m in modes if m not in ("difference", "filtered", "model")]
    bad_r = [r for r in refs if r not in references()]
    if bad_m or bad_r or not a.stop > 100.0:
        print(f"excitation: error: --modes from difference,filtered,model (got {a.modes!r}), --refs from "
              f"{','.join(references())} (got {a.refs!r}), --stop above 100 s (got {a.stop!r})", file=sys.stderr)
        return 2
    rows = [walk(r, m, a.stop, a.from_ideal) for r in refs for m in modes]
    print(table(rows, TIMES + ((a.stop,) if a.stop not in TIMES else ())))
    if a.figure:
        figure(rows, a.figure)
        print(f"wrote {a.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
