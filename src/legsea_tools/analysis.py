"""Metrics and plots of a walking result (the paper's Figs. 2-5), on pandas/matplotlib.

Columns used: ``reference.r``, ``plant.phi``, ``plant.phi_dot``, ``plant.tau_sea``,
``controller.xm1``, ``controller.xm2`` and the five adaptive gains.
"""
from __future__ import annotations

import math
import os
from typing import Dict, List, Optional

import numpy as np

REQUIRED = ("time", "reference.r", "plant.phi", "plant.phi_dot", "plant.tau_sea",
            "controller.xm1", "controller.xm2", "controller.U_eq")
GAINS = ("controller.Kx1", "controller.Kx2", "controller.Kr", "controller.Theta1", "controller.Theta2")


def unit(column: str) -> str:
    """The unit of a ``role.signal`` column, from the component declarations (legsea_core.components)."""
    from legsea_core.components import ROLES
    role, _, name = column.partition(".")
    try:
        return ROLES[role].signal(name).unit
    except KeyError:
        return ""


def label(column: str, text=None) -> str:
    """An axis label ``text [unit]``; ``text`` None: the signal's name, "": the unit alone."""
    text = column.partition(".")[2] if text is None else text
    return f"{text} [{unit(column)}]" if text else f"[{unit(column)}]"


def missing_columns(df) -> List[str]:
    return [c for c in REQUIRED + GAINS if c not in df.columns]


def metrics(df, transient: float = 2.0, period: Optional[float] = None) -> Dict[str, float]:
    """Headline metrics; 'after' means t >= start + transient.

    e1 = x1 - xm1 is the paper's model-following error (Eq. 39); x1 - r is the
    tracking error of the walking reference itself (docs/model.md, "Which error").
    The long-walk summary (per gait cycle, burst detector, gain drift;
    :mod:`legsea_tools.longwalk`) is included under the keys of
    ``longwalk.summary_keys()``; ``period`` is the gait period [s] (None:
    estimated from reference.r).
    """
    t = df["time"].to_numpy()
    after = t >= t[0] + transient
    x1 = df["plant.phi"].to_numpy()
    e1 = x1 - df["controller.xm1"].to_numpy()
    e2 = df["plant.phi_dot"].to_numpy() - df["controller.xm2"].to_numpy()
    er = x1 - df["reference.r"].to_numpy()
    tau = df["plant.tau_sea"].to_numpy()
    u = df["controller.U_eq"].to_numpy()
    finite = bool(np.all(np.isfinite(df.drop(columns=["time"]).to_numpy())))

    def mx(a):
        return float(np.max(np.abs(a))) if a.size else math.nan

    def rms(a):
        return float(np.sqrt(np.mean(a * a))) if a.size else math.nan

    out = {
        "t_end": float(t[-1]),
        "transient_s": transient,
        "max_abs_e1_after": mx(e1[after]),
        "rms_e1_after": rms(e1[after]),
        "max_abs_e2_after": mx(e2[after]),
        "max_abs_x1_minus_r_after": mx(er[after]),
        "rms_x1_minus_r_after": rms(er[after]),
        "peak_abs_tau_sea": mx(tau),
        "max_abs_tau_sea_after": mx(tau[after]),
        "rms_U_eq_after": rms(u[after]),
        "all_finite": float(finite),
    }
    for g in GAINS:
        if g in df.columns:
            out[f"max_abs_{g.split('.')[1]}"] = mx(df[g].to_numpy())
    from . import longwalk
    out.update(longwalk.per_cycle(df, transient, period)["summary"])
    return out


def burst_warning(m: Dict[str, float]) -> Optional[str]:
    """One line naming the first burst, or None (no burst, or the detector could not run)."""
    if m.get("burst") == 1.0:
        return (f"warning: adaptive burst detected at t = {m['burst_time_s']:.2f} s: high-frequency "
                f"(> {m['hf_cutoff_hz']:g} Hz) chatter of tau_SEA/U_eq in {int(m['burst_cycles'])} of "
                f"{int(m['n_cycles'])} gait cycles (docs/robust.md)")
    return None


def format_metrics(m: Dict[str, float]) -> str:
    tr = m["transient_s"]
    lines = [
        f"  max |x1 - xm1| after {tr:g} s   {m['max_abs_e1_after']:.4f} rad   (paper: ~0.03 rad)",
        f"  rms |x1 - xm1| after {tr:g} s   {m['rms_e1_after']:.4f} rad",
        f"  max |x1 - r|   after {tr:g} s   {m['max_abs_x1_minus_r_after']:.4f} rad   "
        "(reference-model lag included)",
        f"  peak |tau_SEA|               {m['peak_abs_tau_sea']:.3f} N.m",
        f"  max |tau_SEA|  after {tr:g} s   {m['max_abs_tau_sea_after']:.3f} N.m",
        "  adaptive gains, max |.|      " + ", ".join(
            f"{k[8:]}={m[k]:.3g}" for k in m if k.startswith("max_abs_") and k[8:] in
            ("Kx1", "Kx2", "Kr", "Theta1", "Theta2")),
        f"  all signals finite           {'yes' if m['all_finite'] else 'NO'}",
    ]
    if m.get("n_cycles", 0.0) >= 1.0:
        burst = {1.0: "YES", 0.0: "no"}.get(m["burst"], "not checked (samples too coarse)")
        lines += [
            f"  {'gait cycles after %g s' % tr:29s}{int(m['n_cycles'])} of {m['period_s']:.3f} s; per cycle: peak "
            f"|tau_SEA| {m['cycle_peak_tau_sea_min_ratio']:.3f}..{m['cycle_peak_tau_sea_max_ratio']:.3f} x the "
            f"first, worst max |x1 - xm1| {m['cycle_max_e1_worst']:.4f} rad",
            f"  {'burst (HF > %g Hz)' % m['hf_cutoff_hz']:29s}{burst}",
            "  gain drift [1/s]             " + ", ".join(
                f"{g}={m[f'drift_{g}_per_s']:.2g}" for g in ("Kx1", "Kx2", "Kr", "Theta1", "Theta2")),
        ]
    return "\n".join(lines)


def plot(df, outdir: str, prefix: str = "walking") -> List[str]:
    """PNG figures like the paper's Figs. 2-5; returns the paths written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(outdir, exist_ok=True)
    t = df["time"].to_numpy()
    paths = []

    def save(fig, name):
        p = os.path.join(outdir, f"{prefix}_{name}.png")
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, df["reference.r"], "--", label="desired r")
    ax.plot(t, df["controller.xm1"], "-", label="reference model $x_{m1}$")
    ax.plot(t, df["plant.phi"], ":", lw=2, label="system $x_1=\\varphi$")
    ax.set(xlabel="time [s]", ylabel=label("plant.phi", "angle"), title="Fig. 2: desired, reference model and system angle")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    save(fig, "fig2_angle")

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    a1.plot(t, df["plant.phi"] - df["controller.xm1"], label="$e_1 = x_1 - x_{m1}$")
    a1.plot(t, df["plant.phi"] - df["reference.r"], alpha=0.6, label="$x_1 - r$")
    a1.set(ylabel=label("controller.e1", ""), title="Fig. 3: angle and rate errors")
    a1.legend(loc="best")
    a2.plot(t, df["plant.phi_dot"] - df["controller.xm2"], color="C2", label="$e_2 = x_2 - x_{m2}$")
    a2.set(xlabel="time [s]", ylabel=label("controller.e2", ""))
    a2.legend(loc="best")
    for a in (a1, a2):
        a.grid(alpha=0.3)
    save(fig, "fig3_errors")

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, df["plant.tau_sea"], color="C3")
    ax.set(xlabel="time [s]", ylabel=label("plant.tau_sea", "$\\tau_{SEA}$"), title="Fig. 4: SEA torque")
    ax.grid(alpha=0.3)
    save(fig, "fig4_torque")

    fig, axes = plt.subplots(len(GAINS), 1, figsize=(8, 8), sharex=True)
    for a, g in zip(axes, GAINS):
        a.plot(t, df[g])
        a.set_ylabel(label(g))
        a.grid(alpha=0.3)
    axes[0].set_title("Fig. 5: adaptive gains")
    axes[-1].set_xlabel("time [s]")
    save(fig, "fig5_gains")
    return paths
