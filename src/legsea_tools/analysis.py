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
    """Columns a walking result must have for the metrics and Figs. 2-4; the adaptive gains
    (Fig. 5) are the MRAC's only, and are used where present (a PID run has none)."""
    return [c for c in REQUIRED if c not in df.columns]


def has_gains(df) -> bool:
    return all(g in df.columns for g in GAINS)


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
        "  adaptive gains, max |.|      " + (", ".join(
            f"{k[8:]}={m[k]:.3g}" for k in m if k.startswith("max_abs_") and k[8:] in
            ("Kx1", "Kx2", "Kr", "Theta1", "Theta2")) or "none (the controller is not adaptive)"),
        f"  all signals finite           {'yes' if m['all_finite'] else 'NO'}",
    ]
    if m.get("n_cycles", 0.0) >= 1.0:
        burst = {1.0: "YES", 0.0: "no"}.get(m["burst"], "not checked (samples too coarse)")
        lines += [
            f"  {'gait cycles after %g s' % tr:29s}{int(m['n_cycles'])} of {m['period_s']:.3f} s; per cycle: peak "
            f"|tau_SEA| {m['cycle_peak_tau_sea_min_ratio']:.3f}..{m['cycle_peak_tau_sea_max_ratio']:.3f} x the "
            f"first, worst max |x1 - xm1| {m['cycle_max_e1_worst']:.4f} rad",
            f"  {'burst (HF > %g Hz)' % m['hf_cutoff_hz']:29s}{burst}",
        ]
        if "max_abs_Kx1" in m:
            lines.append("  gain drift [unit/s]          " + ", ".join(
                f"{g}={m[f'drift_{g}_per_s']:.2g}" for g in ("Kx1", "Kx2", "Kr", "Theta1", "Theta2")))
    return "\n".join(lines)


# quantity names of the plotted columns (axis labels: quantity, symbol, unit)
QUANTITY = {"plant.phi": "link angle $\\varphi$", "plant.tau_sea": "SEA torque $\\tau_{SEA}$",
            "controller.U_eq": "control input $U_{eq}$", "controller.e1": "angle error",
            "controller.e2": "rate error $e_2$", "controller.Kx1": "gain $\\hat K_{x1}$",
            "controller.Kx2": "gain $\\hat K_{x2}$", "controller.Kr": "gain $\\hat K_r$",
            "controller.Theta1": "gain $\\hat\\Theta_1$", "controller.Theta2": "gain $\\hat\\Theta_2$",
            "plant.tau_D": "disturbance $\\tau_D$"}
ENVELOPE_SPAN = 30.0     # [s] plotted spans longer than this are drawn as envelopes (min..max per bin)
ENVELOPE_BINS = 600


def qlabel(column: str) -> str:
    """``quantity [unit]`` for an axis: the quantity's name, not only its unit."""
    return label(column, QUANTITY.get(column, column.partition(".")[2]))


def parse_window(text: Optional[str]):
    """``"0:10"`` -> (0.0, 10.0); either end may be empty (``":5"``, ``"590:"``); None -> (None, None)."""
    if text is None or text == "":
        return (None, None)
    a, sep, b = text.partition(":")
    if not sep:
        raise ValueError(f"plot window must be START:STOP in seconds (either may be empty), got {text!r}")
    try:
        lo = float(a) if a.strip() else None
        hi = float(b) if b.strip() else None
    except ValueError:
        raise ValueError(f"plot window must be START:STOP in seconds, got {text!r}") from None
    for v in (lo, hi):
        if v is not None and not math.isfinite(v):
            raise ValueError(f"plot window ends must be finite, got {text!r}")
    if lo is not None and hi is not None and hi <= lo:
        raise ValueError(f"plot window {text!r}: STOP must be after START")
    return (lo, hi)


def _windowed(df, window):
    lo, hi = window if window else (None, None)
    t = df["time"].to_numpy()
    keep = np.ones(t.size, bool)
    if lo is not None:
        keep &= t >= lo - 1e-12
    if hi is not None:
        keep &= t <= hi + 1e-12
    if not keep.any():
        raise ValueError(f"plot window {lo}:{hi} holds no sample of the run ({t[0]:g} .. {t[-1]:g} s)")
    return df[keep]


def trace(ax, t, y, *args, envelope: bool = False, **kw):
    """A line, or for long spans its envelope (min..max per bin, filled) with the bin mean,
    so that a long run does not become a solid band."""
    if not envelope or t.size <= 2 * ENVELOPE_BINS:
        return ax.plot(t, y, *args, **kw)
    y = np.asarray(y, float)
    edges = np.linspace(t[0], t[-1], ENVELOPE_BINS + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, ENVELOPE_BINS - 1)
    lo = np.full(ENVELOPE_BINS, np.inf)
    hi = np.full(ENVELOPE_BINS, -np.inf)
    np.minimum.at(lo, idx, y)
    np.maximum.at(hi, idx, y)
    mid = 0.5 * (edges[:-1] + edges[1:])
    ok = np.isfinite(lo) & np.isfinite(hi)
    color = kw.pop("color", None)
    label_ = kw.pop("label", None)
    kw.pop("lw", None)
    line = ax.plot(mid[ok], 0.5 * (lo + hi)[ok], "-", lw=0.8, color=color,
                   label=None if label_ is None else f"{label_} (min..max per {edges[1] - edges[0]:.2g} s)")
    ax.fill_between(mid[ok], lo[ok], hi[ok], color=line[0].get_color(), alpha=0.3, lw=0)
    return line


def _legend(ax):
    """Outside the axes, right of the curves."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")


def plot(df, outdir: str, prefix: str = "walking", window=None) -> List[str]:
    """PNG figures like the paper's Figs. 2-5; returns the paths written.

    ``window``: (start, stop) [s] of the plotted span (None ends: the run's). Spans longer
    than ENVELOPE_SPAN are drawn as envelopes."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(outdir, exist_ok=True)
    df = _windowed(df, window)
    t = df["time"].to_numpy()
    env = bool(t.size) and (t[-1] - t[0]) > ENVELOPE_SPAN
    span = f" ({t[0]:g}..{t[-1]:g} s)" if window and any(w is not None for w in window) else ""
    paths = []

    def save(fig, name):
        p = os.path.join(outdir, f"{prefix}_{name}.png")
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    fig, ax = plt.subplots(figsize=(9.5, 4))
    trace(ax, t, df["reference.r"].to_numpy(), "--", label="desired $r$", envelope=env)
    trace(ax, t, df["controller.xm1"].to_numpy(), "-", label="reference model $x_{m1}$", envelope=env)
    trace(ax, t, df["plant.phi"].to_numpy(), ":", lw=2, label="system $x_1=\\varphi$", envelope=env)
    ax.set(xlabel="time $t$ [s]", ylabel=label("plant.phi", "hip angle"),
           title="Fig. 2: desired, reference model and system angle" + span)
    _legend(ax)
    ax.grid(alpha=0.3)
    save(fig, "fig2_angle")

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9.5, 5), sharex=True)
    trace(a1, t, (df["plant.phi"] - df["controller.xm1"]).to_numpy(), label="$e_1 = x_1 - x_{m1}$", envelope=env)
    trace(a1, t, (df["plant.phi"] - df["reference.r"]).to_numpy(), alpha=0.6, label="$x_1 - r$", envelope=env)
    a1.set(ylabel=label("controller.e1", "angle error"), title="Fig. 3: angle and rate errors" + span)
    _legend(a1)
    trace(a2, t, (df["plant.phi_dot"] - df["controller.xm2"]).to_numpy(), color="C2",
          label="$e_2 = x_2 - x_{m2}$", envelope=env)
    a2.set(xlabel="time $t$ [s]", ylabel=label("controller.e2", "rate error"))
    _legend(a2)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    save(fig, "fig3_errors")

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9.5, 5), sharex=True)
    trace(a1, t, df["plant.tau_sea"].to_numpy(), color="C3", label="$\\tau_{SEA}$", envelope=env)
    a1.set(ylabel=qlabel("plant.tau_sea"), title="Fig. 4: SEA torque and control effort" + span)
    trace(a2, t, df["controller.U_eq"].to_numpy(), color="C4", label="$U_{eq}$", envelope=env)
    a2.set(xlabel="time $t$ [s]", ylabel=qlabel("controller.U_eq"))
    for a in (a1, a2):
        a.grid(alpha=0.3)
    save(fig, "fig4_torque")

    if not has_gains(df):      # not an MRAC controller: no Fig. 5
        return paths
    fig, axes = plt.subplots(len(GAINS), 1, figsize=(9.5, 8.5), sharex=True)
    for a, g in zip(axes, GAINS):
        trace(a, t, df[g].to_numpy(), envelope=env)
        a.set_ylabel(qlabel(g), fontsize="small")
        a.grid(alpha=0.3)
    axes[0].set_title("Fig. 5: adaptive gains (Eq. 45)" + span)
    axes[-1].set_xlabel("time $t$ [s]")
    fig.align_ylabels(axes)
    save(fig, "fig5_gains")
    return paths
