"""The figures of docs/studies.md and docs/paper_claims.md (legsea_tools.claims), drawn from
the studies' runs."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Dict

import numpy as np

from .claim_table import E1, E2, GAINS
from .claims_common import MC_RANGES, _oat_mask

if TYPE_CHECKING:
    from .claims import Studies



def _save(fig, path: Path) -> str:
    """Lay out, write (100 dpi) and close ``fig``; its path as a str."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(str(path), dpi=100)
    plt.close(fig)
    return str(path)

def figures(st: Studies, R, img: Path, claims_only: bool = False) -> Dict[str, str]:
    import matplotlib
    matplotlib.use("Agg")
    img.mkdir(parents=True, exist_ok=True)
    paths = {} if claims_only else _study_figures(R, img)
    paths.update(_claim_figures(st, R, img))
    return paths


def _study_figures(R, img: Path) -> Dict[str, str]:
    import matplotlib.pyplot as plt
    paths = {}
    mr, pd_ = R["mc_mrac"].table, R["mc_pid"].table
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, (m, lab) in zip(axes, (("max_abs_e1_after", "max |x1 − xm1| after 2 s [rad]"),
                                   ("peak_abs_tau_sea", "peak |τ_SEA| [N·m]"),
                                   ("max_abs_tau_sea_after", "max |τ_SEA| after 2 s [N·m]"))):
        for t, name, c in ((mr, "MRAC", "C0"), (pd_, "PID", "C3")):
            v = t.loc[t["status"] == "ok", m].to_numpy(float)
            ax.hist(v, bins=30, alpha=0.6, color=c, label=f"{name} ({len(v)} ok)")
        ax.set(xlabel=lab, ylabel="runs")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Monte Carlo, {len(mr)} plants (m, D, k, ζ) against the nominal controller model")
    paths["mc_hist"] = _save(fig, img / "studies_mc_hist.png")

    fig, axes = plt.subplots(1, 4, figsize=(14, 3.4), sharey=True)
    ok = mr[mr["status"] == "ok"]
    for ax, p in zip(axes, MC_RANGES):
        ax.scatter(ok[p], ok["max_abs_e1_after"], s=5, alpha=0.5)
        ax.set(xlabel=p)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("MRAC max |x1 − xm1| after 2 s [rad]")
    paths["mc_scatter"] = _save(fig, img / "studies_mc_scatter.png")

    oat = R["oat"].table
    mets = (("max_abs_e1_after", "max |e1| after 2 s"), (f"max_abs:{E1}@1:2", "max |e1| in [1, 2] s"),
            (f"min:{E1}@0:2", "min e1 in [0, 2] s (overshoot)"), (f"rms:{E2}@2:", "RMS e2 after 2 s"),
            ("peak_abs_tau_sea", "peak |τ_SEA|"), (f"max_abs:{E1}@5:", "max |e1| after the step"))
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
    for ax, (m, lab) in zip(axes.ravel(), mets):
        for g, c in zip(GAINS, ("C0", "C1", "C2", "C3")):
            col = "controller.gamma_theta11" if g == "gamma_theta" else g
            sel = oat[_oat_mask(oat, g)].sort_values(col)
            f = sel[col] / GAINS[g]
            y = np.where(sel["status"] == "ok", sel[m], np.nan)
            ax.plot(f, y, "o-", color=c, ms=3, label=g.replace("controller.", ""))
            bad = sel["status"] != "ok"
            if bad.any():
                ax.plot(f[bad], np.full(bad.sum(), np.nanmax(oat[m]) if oat[m].notna().any() else 0.0), "x",
                        color=c, ms=8)
        ax.set_xscale("log", base=2)
        ax.set(xlabel="gain / paper's value", title=lab)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("adaptation gains one at a time (x: run failed), walking + 0.3 N·m step at 5 s")
    paths["oat"] = _save(fig, img / "studies_gains_oat.png")
    return paths


def _claim_figures(st: Studies, R, img: Path) -> Dict[str, str]:
    import matplotlib.pyplot as plt
    paths = {}

    d = st.series("periodic", R["periodic"])
    fig, axes = plt.subplots(3, 1, figsize=(10, 6.5), sharex=True)
    axes[0].plot(d["time"], d["plant.phi"] - d["controller.xm1"], lw=0.8)
    axes[0].set_ylabel("e1 [rad]")
    axes[0].set_ylim(-0.1, 0.1)
    axes[1].plot(d["time"], d["controller.Theta1"], lw=0.8, label="Θ1")
    axes[1].plot(d["time"], d["controller.Theta2"], lw=0.8, label="Θ2")
    axes[1].legend(fontsize=8)
    axes[2].plot(d["time"], d["plant.tau_sea"], lw=0.8, color="C3")
    axes[2].set(ylabel="τ_SEA [N·m]", xlabel="time [s]")
    for a in axes:
        a.grid(alpha=0.3)
    axes[0].set_title("periodic disturbance 0.2 sin(2π·2t) N·m, 30 s")
    paths["periodic"] = _save(fig, img / "studies_periodic_theta.png")

    s = R["search"].table
    ok = s[s["status"] == "ok"]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), sharey=True)
    for ax, p in zip(axes, ("plant.phi0", "reference.scale", "controller.Theta0_1")):
        ax.scatter(ok[p], ok["peak_abs_tau_sea"], s=6, alpha=0.6)
        ax.axhline(9.0, color="r", ls="--", lw=1, label="paper: 9 N·m")
        ax.set(xlabel=p)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("peak |τ_SEA| [N·m] (4 s runs)")
    axes[0].legend(fontsize=8)
    paths["search"] = _save(fig, img / "claims_search_9Nm.png")
    return paths
