"""The phi'' estimate's sensitivity to measurement noise (docs/robust.md, "Measurement noise").

    python -m legsea_tools.noise_study [--levels 0,1e-4,1e-3,1e-2] [--modes difference,filtered,model]
        [--seed 1] [--stop 10]

Per noise level s and phi'' mode (ControllerParams.derivative_mode) one walk of walking_noisy.ssd
(the FMUs in the master, 1 ms, Gauss-Seidel; the controller reads the plant through the NoisySensor,
legsea_core.sensor) with sigma_phi = 0.1 s [rad], sigma_phi_dot = s [rad/s], sigma_tau = s [N.m],
sigma_tau_dot = 0 and, for s > 0, an encoder of 2^14 counts (s = 0: the exact measurements of
walking.ssd). Printed per run: max |x1 - x_m1| after 2 s, rms U_eq after 2 s, the range of the true
tau_SEA after 2 s, the rms error of the
backward difference of the measured rate (what 'difference' takes as phi'') against that of the
true rate, and the burst detector's verdict (legsea_tools.longwalk.per_cycle) over the walk.
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path
from typing import Dict, List, Optional

from .study_args import nonnegative_numbers

MODES = ("difference", "filtered", "model")
LEVELS = (0.0, 1e-4, 1e-3, 1e-2)
COUNTS = 16384.0


def sensor_parameters(level: float, seed: int) -> Dict[str, float]:
    """The NoisySensor's parameters of noise level s (module docstring)."""
    return {"seed": float(seed), "sigma_phi": 0.1 * level, "sigma_phi_dot": level, "sigma_tau": level,
            "encoder_counts": COUNTS if level > 0 else 0.0}


def run(level: float, mode: str, seed: int, stop: float, folder: Path) -> Dict[str, object]:
    import numpy as np
    from cosim import load_system, simulate
    from . import ROOT, longwalk
    from .ssd import walking_ssd
    path = folder / f"noisy_{level:g}_{mode}.ssd"
    path.write_text(walking_ssd(fmu_dir=str(ROOT / "fmus"), stop=stop, name=path.stem, sensor=True,
                                parameters={"sensor": sensor_parameters(level, seed),
                                            "controller": {"derivative_mode": mode}}))
    r = simulate(load_system(str(path)), stop=stop, step=1e-3)
    row: Dict[str, object] = {"level": level, "mode": mode, "status": "ok" if r.ok else r.message}
    if not r.ok:
        return row
    df = r.df
    t = df["time"].to_numpy()
    after = t >= 2.0
    e1 = np.abs(df["plant.phi"].to_numpy() - df["controller.xm1"].to_numpy())
    u = df["controller.U_eq"].to_numpy()
    h = np.diff(t)
    d_meas = np.diff(df["sensor.phi_dot"].to_numpy()) / h
    d_true = np.diff(df["plant.phi_dot"].to_numpy()) / h
    s = longwalk.per_cycle(df, 2.0, 1.0)["summary"]
    tau = df["plant.tau_sea"].to_numpy()
    row.update(max_e1=float(np.max(e1[after])), rms_U=float(np.sqrt(np.mean(u[after] ** 2))),
               tau_range=(float(np.min(tau[after])), float(np.max(tau[after]))),
               rms_ddot_err=float(np.sqrt(np.mean((d_meas - d_true)[after[1:]] ** 2))),
               burst=s.get("burst", math.nan), burst_time_s=s.get("burst_time_s", math.nan))
    return row


def table(rows: List[Dict[str, object]], stop: float) -> str:
    out = ["| s | σ_φ [rad] | σ_φ̇ [rad/s] | σ_τ [N·m] | φ̈ mode | max \\|e1\\| after 2 s [rad] | rms U_eq after 2 s "
           f"[m/s²] | τ_SEA after 2 s [N·m] | rms error of Δφ̇_m/h [rad/s²] | burst detector, {stop:g} s |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lv = r["level"]
        head = f"| {lv:g} | {0.1 * lv:g} | {lv:g} | {lv:g} | {r['mode']} |"
        if r["status"] != "ok":
            out.append(f"{head} FAILED: {str(r['status'])[:80]} | | | | |")
            continue
        b = f"YES, from {r['burst_time_s']:.1f} s" if r["burst"] == 1.0 else ("no" if r["burst"] == 0.0 else "-")
        lo, hi = r["tau_range"]
        out.append(f"{head} {r['max_e1']:.4f} | {r['rms_U']:.3f} | [{lo:.3f}, {hi:.3f}] | {r['rms_ddot_err']:.3g} | {b} |")
    return "\n".join(out)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m legsea_tools.noise_study", description=__doc__.split("\n\n")[0])
    ap.add_argument("--levels", default=",".join(f"{v:g}" for v in LEVELS), help="noise levels s (default 0,1e-4,1e-3,1e-2)")
    ap.add_argument("--modes", default=",".join(MODES), help="phi'' modes (default difference,filtered,model)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--stop", type=float, default=10.0)
    a = ap.parse_args(argv)
    levels = nonnegative_numbers("noise_study", "levels", a.levels)
    if levels is None:
        return 2
    modes = a.modes.split(",")
    if [m for m in modes if m not in MODES] or not a.stop > 4.0 or a.seed < 0:
        print(f"noise_study: error: --modes from {', '.join(MODES)} (got {a.modes!r}), --stop above 4 s "
              f"(got {a.stop!r}), --seed >= 0 (got {a.seed!r})", file=sys.stderr)
        return 2
    from .scenario import ensure_fmus
    ensure_fmus(log=lambda m: None)
    with tempfile.TemporaryDirectory() as tmp:
        rows = [run(v, m, a.seed, a.stop, Path(tmp)) for v in levels for m in modes]
    print(table(rows, a.stop))
    return 0


def _leave(rc: int) -> None:
    """End the process without finalizing the interpreter: the pythonfmu binaries' exit-time
    destructor reads freed memory (docs/reliability.md, "pythonfmu 0.7.0 at process exit"), as the
    cosim command line does (cosim.cli)."""
    import os
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(rc)


if __name__ == "__main__":
    _leave(main())
