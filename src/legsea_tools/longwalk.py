"""Per gait cycle metrics, the burst detector and gain drift (docs/robust.md).

A walking result is cut into gait cycles of period T starting at the end of
the start-up transient (t0 + transient, t0 + transient + T, ...; only whole
cycles). T is the given ``period`` or is estimated from ``reference.r``
(:func:`estimate_period`). Per cycle: peak |tau_SEA|, peak |U_eq|,
max |x1 - x_m1|, max |x1 - r|, the mean of each adaptive gain and the
high-frequency fraction of tau_SEA and of U_eq.

Burst detector. A burst of these loops is a chatter of tau_SEA and U_eq at
tens of Hz (about 28 Hz for the paper's laws) on top of a smooth gait whose
content lies in its first few harmonics (4 for the Fourier reference). The
detector takes, per cycle and for each of the two signals, the fraction of
the cycle's variance (mean removed) above ``cutoff_hz`` (10 Hz by default,
above the 4th harmonic of a 1 s gait and below the bursts), from the FFT of
the cycle's samples (a whole period, so the gait's harmonics fall on bins).
A cycle bursts when either fraction exceeds ``threshold`` (0.01: the
high-frequency RMS is more than 10 % of the cycle's RMS). Measured on the
in-process loop (docs/robust.md): settled cycles of the paper's laws have
fractions of 1e-7..3e-5, their burst cycles 0.3..0.9. The fraction is
scale-free and needs no reference cycle: the first settled cycle (2-3 s) of
the paper's loop still has 100 times the high-frequency energy of the later
ones, so a ratio to it would be 100 times less sensitive, and a loop that
chatters from the start would have no clean reference at all. The cycles of
the transient are never tested (they are not cycles of the walk).
The reported time is the first sample of the first burst cycle where the
high-frequency part of the flagged signal exceeds half its maximum in that cycle.

Drift rate of a gain: the least-squares slope of its per-cycle mean against
the cycle's mid time (1/s), over the settled cycles.
"""
from __future__ import annotations

import math
from typing import Dict, List, Optional

import numpy as np

GAINS = ("Kx1", "Kx2", "Kr", "Theta1", "Theta2")
CUTOFF_HZ = 10.0
THRESHOLD = 0.01

# per-cycle arrays, in this order (the "per_cycle" block of the JSON sidecar)
PER_CYCLE_KEYS = ("t_start", "peak_abs_tau_sea", "peak_abs_U_eq", "max_abs_e1", "max_abs_x1_minus_r",
                  "hf_fraction_tau_sea", "hf_fraction_U_eq", "burst") + tuple(f"mean_{g}" for g in GAINS)


def estimate_period(t: np.ndarray, r: np.ndarray, t_from: float = 0.0) -> Optional[float]:
    """Period of a periodic reference from its autocorrelation; None if it has none.

    The first maximum of the (unbiased) autocorrelation above 0.9 after it
    fell below 0.5, refined by a parabola; at least two periods of data.
    """
    m = t >= t_from
    t, r = t[m], r[m]
    if t.size < 8:
        return None
    dt = float(np.median(np.diff(t)))
    y = r - r.mean()
    if not np.std(y) > 1e-12 * max(1.0, float(np.max(np.abs(r)))):
        return None
    n = y.size
    f = np.fft.rfft(y, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    ac = ac / (n - np.arange(n))   # unbiased
    ac = ac / ac[0]
    half = n // 2                   # lags up to half the record: at least two periods
    below = np.nonzero(ac[:half] < 0.5)[0]
    if below.size == 0:
        return None
    for k in range(int(below[0]) + 1, half - 1):
        if ac[k] > 0.9 and ac[k] >= ac[k - 1] and ac[k] >= ac[k + 1]:
            a, b, c = ac[k - 1], ac[k], ac[k + 1]
            den = a - 2 * b + c
            shift = 0.5 * (a - c) / den if den != 0 else 0.0
            return float((k + shift) * dt)
    return None


def _hf_fraction(seg: np.ndarray, dt: float, cutoff: float):
    """(fraction of the variance above cutoff, high-frequency part of the segment)."""
    y = seg - seg.mean()
    X = np.fft.rfft(y)
    f = np.fft.rfftfreq(y.size, dt)
    p = np.abs(X) ** 2
    tot = float(p[1:].sum())
    hi = f >= cutoff
    frac = float(p[hi].sum()) / tot if tot > 0.0 else 0.0
    Xh = np.where(hi, X, 0.0)
    return frac, np.fft.irfft(Xh, y.size)


def per_cycle(df, transient: float = 2.0, period: Optional[float] = None,
              cutoff_hz: float = CUTOFF_HZ, threshold: float = THRESHOLD) -> Dict[str, object]:
    """The per-cycle arrays (lists of floats) and the summary (floats); see the module docstring."""
    t = df["time"].to_numpy(dtype=float)
    t_begin = t[0] + transient
    T = period if period is not None else estimate_period(t, df["reference.r"].to_numpy(dtype=float), t_begin)
    period_given = period is not None
    cyc: Dict[str, List[float]] = {k: [] for k in PER_CYCLE_KEYS}
    summary: Dict[str, float] = dict.fromkeys(summary_keys(), math.nan)
    summary.update({
        "period_s": float(T) if T else math.nan, "period_estimated": float(not period_given),
        "n_cycles": 0.0, "hf_cutoff_hz": float(cutoff_hz), "burst_threshold": float(threshold),
        "burst": math.nan, "burst_time_s": math.nan, "burst_cycles": math.nan,
    })
    if not T or t.size < 4:
        return {"cycles": cyc, "summary": summary}
    dt = float(np.median(np.diff(t)))
    detect = 1.0 / (2.0 * dt) > cutoff_hz * 1.5   # the samples must resolve the band above the cutoff
    x1 = df["plant.phi"].to_numpy(dtype=float)
    e1 = np.abs(x1 - df["controller.xm1"].to_numpy(dtype=float))
    er = np.abs(x1 - df["reference.r"].to_numpy(dtype=float))
    tau = df["plant.tau_sea"].to_numpy(dtype=float)
    u = df["controller.U_eq"].to_numpy(dtype=float)
    gains = {g: df[f"controller.{g}"].to_numpy(dtype=float) for g in GAINS if f"controller.{g}" in df.columns}
    eps = 1e-9 * dt
    k = 0
    burst_time = math.nan
    while t_begin + (k + 1) * T <= t[-1] + eps:
        a, b = t_begin + k * T, t_begin + (k + 1) * T
        m = (t >= a - eps) & (t < b - eps)
        if np.count_nonzero(m) < 4:
            break
        cyc["t_start"].append(float(a))
        cyc["peak_abs_tau_sea"].append(float(np.max(np.abs(tau[m]))))
        cyc["peak_abs_U_eq"].append(float(np.max(np.abs(u[m]))))
        cyc["max_abs_e1"].append(float(np.max(e1[m])))
        cyc["max_abs_x1_minus_r"].append(float(np.max(er[m])))
        for g in GAINS:
            cyc[f"mean_{g}"].append(float(np.mean(gains[g][m])) if g in gains else math.nan)
        if detect:
            ft, ht = _hf_fraction(tau[m], dt, cutoff_hz)
            fu, hu = _hf_fraction(u[m], dt, cutoff_hz)
        else:
            ft = fu = math.nan
        cyc["hf_fraction_tau_sea"].append(ft)
        cyc["hf_fraction_U_eq"].append(fu)
        bursting = detect and (ft > threshold or fu > threshold)
        cyc["burst"].append(float(bursting))
        if bursting and math.isnan(burst_time):
            h = ht if ft / threshold >= fu / threshold else hu
            mag = np.abs(h)
            first = int(np.nonzero(mag >= 0.5 * mag.max())[0][0])
            burst_time = float(t[m][first])
        k += 1
    n = len(cyc["t_start"])
    summary["n_cycles"] = float(n)
    if n == 0:
        return {"cycles": cyc, "summary": summary}
    if detect:
        summary["burst"] = float(any(cyc["burst"]))
        summary["burst_time_s"] = burst_time
        summary["burst_cycles"] = float(sum(cyc["burst"]))
        summary["max_hf_fraction_tau_sea"] = float(max(cyc["hf_fraction_tau_sea"]))
        summary["max_hf_fraction_U_eq"] = float(max(cyc["hf_fraction_U_eq"]))
    else:
        summary["max_hf_fraction_tau_sea"] = summary["max_hf_fraction_U_eq"] = math.nan
    first_tau = cyc["peak_abs_tau_sea"][0]
    first_u = cyc["peak_abs_U_eq"][0]
    summary["cycle_peak_tau_sea_first"] = first_tau
    summary["cycle_peak_tau_sea_max_ratio"] = max(cyc["peak_abs_tau_sea"]) / first_tau if first_tau else math.nan
    summary["cycle_peak_tau_sea_min_ratio"] = min(cyc["peak_abs_tau_sea"]) / first_tau if first_tau else math.nan
    summary["cycle_peak_U_eq_first"] = first_u
    summary["cycle_peak_U_eq_max_ratio"] = max(cyc["peak_abs_U_eq"]) / first_u if first_u else math.nan
    summary["cycle_max_e1_worst"] = max(cyc["max_abs_e1"])
    summary["cycle_max_e1_last"] = cyc["max_abs_e1"][-1]
    summary["cycle_max_x1_minus_r_worst"] = max(cyc["max_abs_x1_minus_r"])
    summary["cycle_max_x1_minus_r_last"] = cyc["max_abs_x1_minus_r"][-1]
    mid = np.asarray(cyc["t_start"]) + 0.5 * T
    for g in GAINS:
        v = np.asarray(cyc[f"mean_{g}"])
        if n >= 2 and np.all(np.isfinite(v)):
            summary[f"drift_{g}_per_s"] = float(np.polyfit(mid, v, 1)[0])
        else:
            summary[f"drift_{g}_per_s"] = math.nan
    return {"cycles": cyc, "summary": summary}


def summary_keys() -> List[str]:
    """The summary keys :func:`per_cycle` always returns (stable for sweeps)."""
    return (["period_s", "period_estimated", "n_cycles", "hf_cutoff_hz", "burst_threshold", "burst",
             "burst_time_s", "burst_cycles", "max_hf_fraction_tau_sea", "max_hf_fraction_U_eq",
             "cycle_peak_tau_sea_first", "cycle_peak_tau_sea_max_ratio", "cycle_peak_tau_sea_min_ratio",
             "cycle_peak_U_eq_first", "cycle_peak_U_eq_max_ratio", "cycle_max_e1_worst", "cycle_max_e1_last",
             "cycle_max_x1_minus_r_worst", "cycle_max_x1_minus_r_last"]
            + [f"drift_{g}_per_s" for g in GAINS])


def plot_cycles(cycles_by_label: Dict[str, Dict[str, List[float]]], path: str, title: str = "") -> str:
    """Per-cycle peak |tau_SEA|, peak |U_eq|, max |x1 - x_m1| and the HF fraction, one line per run."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = (("peak_abs_tau_sea", "peak SEA torque $|\\tau_{SEA}|$ [N.m]", False),
            ("peak_abs_U_eq", "peak control input $|U_{eq}|$ [m/s2]", True),
            ("max_abs_e1", "max angle error $|x_1 - x_{m1}|$ [rad]", True),
            ("hf_fraction_tau_sea", f"HF fraction of $\\tau_{{SEA}}$ (> {CUTOFF_HZ:g} Hz) [1]", True))
    fig, axes = plt.subplots(len(rows), 1, figsize=(10.5, 9), sharex=True)
    for ax, (key, label, logy) in zip(axes, rows):
        for name, c in cycles_by_label.items():
            if c["t_start"]:
                ax.plot(c["t_start"], c[key], lw=1, label=name)
        ax.set_ylabel(label, fontsize="small")
        if logy:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[-1].axhline(THRESHOLD, color="k", ls="--", lw=0.8, label="burst threshold")
    axes[-1].set_xlabel("gait cycle start $t$ [s]")
    axes[0].set_title(title)
    axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.align_ylabels(axes)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
