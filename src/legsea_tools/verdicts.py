"""Verdict rules of docs/paper_claims.md: each verdict computed from measurements.

Plain functions of numbers and arrays, no runs: legsea_tools.claims measures, these judge. Each
returns a :class:`Verdict`, the verdict word(s) and the rule that gave it, with its thresholds, so
that the table states how every verdict was reached.

Vocabulary (docs/paper_claims.md, header):

- **reproduced**: a quantitative claim whose figure ours matches *at the paper's printed
  precision*: ours rounds to the paper's number (a printed "0.03" covers [0.025, 0.035), a printed
  "9" covers [8.5, 9.5)); :func:`printed_interval`;
- **differs**: the behaviour is there, the figure is not (with the factor);
- **refuted**: our runs contradict the claim, or the behaviour claimed is absent;
- **holds**: a qualitative claim whose test (stated in the rule) passes.
"""
from __future__ import annotations

import math
from typing import Dict, List, NamedTuple, Sequence, Tuple

import numpy as np


class Verdict(NamedTuple):
    verdict: str
    rule: str


def printed_interval(printed: str) -> Tuple[float, float]:
    """The values that round to a number as printed: half a unit of its last digit either side."""
    text = printed.strip()
    value = float(text)
    decimals = len(text.split(".")[1]) if "." in text else 0
    half = 0.5 * 10.0 ** (-decimals)
    return value - half, value + half


def _factor(value: float, target: float) -> str:
    if not (value > 0.0 and target > 0.0):
        return ""
    f = target / value if value < target else value / target
    return f"{f:.1f}× " + ("smaller" if value < target else "larger")


def approx(value: float, printed: str) -> Verdict:
    """A claim "≈ printed": reproduced if ``value`` rounds to it, else differs by a factor."""
    lo, hi = printed_interval(printed)
    rule = f"reproduced if it rounds to {printed} ({lo:g} ≤ v < {hi:g}), else differs"
    if not math.isfinite(value):
        return Verdict("no data", rule)
    if lo <= value < hi:
        return Verdict("reproduced", rule)
    return Verdict(f"differs ({_factor(value, float(printed))})", rule)


def over_cutoffs(values: Dict[float, float], printed: str) -> Verdict:
    """A claim "after the transient, ≈ printed" when the paper gives no transient cut-off: the
    verdict at each cut-off, and the one that follows (the same at every cut-off, or 'depends')."""
    each = {c: approx(v, printed).verdict for c, v in values.items()}
    lo, hi = printed_interval(printed)
    rule = (f"at each cut-off: reproduced if max \\|e1\\| after it rounds to {printed} ({lo:g} ≤ v < {hi:g}); "
            "the verdict is the common one, else 'depends on the cut-off'")
    words = {v.split(" (")[0] for v in each.values()}
    if len(words) == 1:
        return Verdict(next(iter(words)), rule)
    return Verdict("depends on the cut-off the paper does not give: " + "; ".join(
        f"{v.split(' (')[0]} for {', '.join(f'{c:g} s' for c in each if each[c].split(' (')[0] == v.split(' (')[0])}"
        for v in sorted(words)), rule)


def small_error(max_err: float, scale: float, small: float = 0.03, large_frac: float = 0.1) -> Verdict:
    """"Tracks with relatively small error": holds if max_err ≤ small (the paper's own figure for
    e1), refuted if it exceeds large_frac of the signal's range ``scale``, else differs."""
    rule = (f"holds if max error ≤ {small:g} rad (the paper's own e1 figure); refuted if > {100 * large_frac:g} % "
            f"of the reference's range; differs between")
    if not math.isfinite(max_err):
        return Verdict("no data", rule)
    if max_err <= small:
        return Verdict("holds", rule)
    if max_err > large_frac * scale:
        return Verdict(f"refuted ({max_err / scale:.0%} of the range)", rule)
    return Verdict("differs", rule)


def stable(burst: float, burst_time: float, duration: float) -> Verdict:
    """"Stable": holds if the long run neither fails nor bursts (longwalk burst detector)."""
    rule = f"holds if a {duration:g} s run finishes without a burst (longwalk detector: > 1 % of a cycle's variance above 10 Hz)"
    if burst == 0.0:
        return Verdict("holds", rule)
    if burst == 1.0:
        return Verdict(f"refuted (bursts from t = {burst_time:.1f} s)", rule)
    return Verdict("no data", rule)


def relies_on(with_: float, without: float, frac: float = 0.5) -> Verdict:
    """"X relies on the disturbance": holds if X's range without it is ≤ frac of its range with it."""
    rule = f"holds if the range without the disturbance is ≤ {frac:g} × the range with it"
    if not (math.isfinite(with_) and math.isfinite(without)) or with_ <= 0.0:
        return Verdict("no data", rule)
    if without <= frac * with_:
        return Verdict("holds", rule)
    return Verdict(f"refuted (without: {without / with_:.0%} of with)", rule)


def start_peak(start: float, steady: float, printed: str) -> Verdict:
    """"Highest torque ≈ printed at the start": refuted if the start window's peak is not above the
    steady-state peak (no start peak at all), else :func:`approx` of the start peak."""
    lo, hi = printed_interval(printed)
    rule = (f"refuted if the peak of the start window is ≤ the steady-state maximum (no start peak); "
            f"else reproduced if it rounds to {printed} ({lo:g} ≤ v < {hi:g}), differs otherwise")
    if not (math.isfinite(start) and math.isfinite(steady)):
        return Verdict("no data", rule)
    if start <= steady:
        return Verdict("refuted (no start peak: below the steady state)", rule)
    return Verdict(approx(start, printed).verdict, rule)


def band(lo: float, hi: float, half: str, fill: float = 0.75) -> Verdict:
    """"Within ±half": refuted if outside ±half (at its printed precision); reproduced if it also
    fills the band, reaching ≥ fill × half on both sides; differs (within, not filling) otherwise."""
    h = float(half)
    top = printed_interval(half)[1]
    rule = (f"refuted if outside ±{half} (beyond {top:g}); reproduced if it reaches ≥ {fill:g} × {half} on both sides; "
            "differs if within without filling the band")
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return Verdict("no data", rule)
    if max(abs(lo), abs(hi)) >= top:
        return Verdict("refuted (outside the band)", rule)
    if hi >= fill * h and lo <= -fill * h:
        return Verdict("reproduced", rule)
    return Verdict(f"differs (within, but [{lo:.2f}, {hi:.2f}] of ±{half})", rule)


def settled(t: np.ndarray, v: np.ndarray, t_from: float, tol: float = 0.05) -> Tuple[bool, float]:
    """(settled, moved): a gain has settled by ``t_from`` if its range after t_from is ≤ tol × its
    largest magnitude over the run; ``moved`` = that range / that magnitude."""
    t, v = np.asarray(t, float), np.asarray(v, float)
    ref = float(np.max(np.abs(v)))
    late = v[t >= t_from]
    moved = float(np.ptp(late)) / ref if ref > 0.0 and late.size else math.nan
    return bool(moved <= tol), moved


def converged(moves: Dict[str, float], tol: float = 0.05, t_from: float = 5.0) -> Verdict:
    """"Gains converge quickly": holds if every one has settled by t_from (:func:`settled`), refuted
    if none has, partly otherwise."""
    rule = f"a gain has settled if its range after {t_from:g} s is ≤ {100 * tol:g} % of its largest magnitude; holds if all have, refuted if none"
    ok = [g for g, m in moves.items() if m <= tol]
    if not moves or any(not math.isfinite(m) for m in moves.values()):
        return Verdict("no data", rule)
    if len(ok) == len(moves):
        return Verdict("holds", rule)
    if not ok:
        return Verdict("refuted (none has settled)", rule)
    return Verdict("partly (only " + ", ".join(ok) + ")", rule)


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation (average ranks for ties); NaN with fewer than 3 finite pairs."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size < 3:
        return math.nan

    def rank(a):
        order = np.argsort(a, kind="mergesort")
        r = np.empty(a.size)
        r[order] = np.arange(a.size, dtype=float)
        for val in np.unique(a):          # average ranks of ties
            m = a == val
            r[m] = r[m].mean()
        return r
    rx, ry = rank(x), rank(y)
    if np.std(rx) == 0.0 or np.std(ry) == 0.0:
        return math.nan
    return float(np.corrcoef(rx, ry)[0, 1])


def trend(gain: Sequence[float], metric: Sequence[float], sign: int, min_rho: float = 0.5,
          min_span: float = 0.1) -> Verdict:
    """"gain ↑ makes metric ↓" (sign −1) or ↑ (sign +1): holds if the rank correlation times sign
    exceeds min_rho and the metric changes by ≥ min_span (relative to its median) over the scan;
    refuted if the opposite trend is as clear; not seen otherwise."""
    rule = (f"holds if rank corr. × ({sign:+d}) > {min_rho:g} and the metric changes by ≥ {100 * min_span:g} % "
            "of its median; refuted for the opposite; else not seen")
    m = np.asarray(metric, float)
    rho = spearman(gain, m)
    m = m[np.isfinite(m)]
    if not m.size:
        return Verdict("no data", rule)
    span = float((np.max(m) - np.min(m)) / max(np.median(np.abs(m)), 1e-300))
    if span < min_span:                      # a constant metric included (its rank correlation is undefined)
        return Verdict(f"not seen (changes by {100 * span:.0f} %)", rule)
    if not math.isfinite(rho):
        return Verdict("no data", rule)
    if rho * sign > min_rho:
        return Verdict("holds", rule)
    if rho * sign < -min_rho:
        return Verdict("refuted (the opposite trend)", rule)
    return Verdict("not seen (no monotonic trend)", rule)


def trend_by_window(per_window: Dict[str, Verdict]) -> Verdict:
    """A trend claim tested in several time windows: holds if it holds in most windows, refuted if
    refuted in most, mixed otherwise (each window's verdict is in the figure)."""
    words = [v.verdict.split(" (")[0] for v in per_window.values()]
    n = len(words)
    rule = "the trend rule in each window; holds if it holds in more than half of them, refuted likewise, else mixed"
    if not n:
        return Verdict("no data", rule)
    held = sum(w == "holds" for w in words)
    if held > n / 2:
        return Verdict(f"holds (in {held} of {n} windows)", rule)
    refuted = sum(w == "refuted" for w in words)
    if refuted > n / 2:
        return Verdict(f"refuted (in {refuted} of {n} windows)", rule)
    return Verdict(f"mixed (holds in {held} of {n} windows)", rule)


def at_reversal(t: np.ndarray, e1: np.ndarray, x2: np.ndarray, t_from: float, period: float,
                limit: float = 0.25) -> List[float]:
    """Per whole cycle after t_from: |x2| / max |x2| at the sample of the cycle's largest |e1|
    (0 = the limb at rest, reversing)."""
    t, e1, x2 = (np.asarray(a, float) for a in (t, e1, x2))
    top = float(np.max(np.abs(x2[t >= t_from]))) if np.any(t >= t_from) else math.nan
    out = []
    c = t_from
    while c + period <= t[-1] + 1e-9:
        sel = np.nonzero((t >= c) & (t < c + period))[0]
        if sel.size:
            k = sel[int(np.argmax(np.abs(e1[sel])))]
            out.append(abs(x2[k]) / top if top > 0.0 else math.nan)
        c += period
    return out


def mostly(fractions: Sequence[float], limit: float = 0.25, share: float = 0.75) -> Verdict:
    """"Mainly where …": holds if in ≥ share of the cycles the fraction is < limit; refuted if in
    fewer than 1 − share; differs between."""
    rule = (f"per cycle: at the largest \\|e1\\|, \\|x2\\| < {100 * limit:g} % of its maximum; holds in ≥ {100 * share:g} % "
            f"of the cycles, refuted in < {100 * (1 - share):g} %, differs between")
    f = [x for x in fractions if math.isfinite(x)]
    if not f:
        return Verdict("no data", rule)
    hit = sum(x < limit for x in f) / len(f)
    if hit >= share:
        return Verdict("holds", rule)
    if hit < 1.0 - share:
        return Verdict("refuted", rule)
    return Verdict("differs", rule)


def share_within(values: Sequence[float], limit: float, share: float = 0.95) -> Tuple[Verdict, float]:
    """Robust performance: holds if ≥ share of the runs stay within limit (failed runs = NaN count
    as outside); differs if at least half do; refuted otherwise. Returns (verdict, fraction outside)."""
    rule = f"holds if ≥ {100 * share:g} % of the plants keep max \\|e1\\| after 2 s ≤ {limit:g} rad (failed runs outside); differs if ≥ 50 %; else refuted"
    v = np.asarray(values, float)
    if not v.size:
        return Verdict("no data", rule), math.nan
    inside = float(np.mean(np.isfinite(v) & (v <= limit)))
    if inside >= share:
        return Verdict("holds", rule), 1.0 - inside
    if inside >= 0.5:
        return Verdict(f"differs ({100 * (1 - inside):.1f} % exceed)", rule), 1.0 - inside
    return Verdict(f"refuted ({100 * (1 - inside):.1f} % exceed)", rule), 1.0 - inside


def ratio_below(value: float, limit: float, what: str) -> Verdict:
    """A qualitative bound: holds if value < limit."""
    rule = f"holds if {what} < {limit:g}"
    if not math.isfinite(value):
        return Verdict("no data", rule)
    return Verdict("holds" if value < limit else "refuted", rule)


def decays(early: float, late: float) -> Verdict:
    """"Converges to zero but keeps oscillating": holds if the late maximum is below the early one and not zero."""
    rule = "holds if max \\|e2\\| after 2 s is below that in 0–2 s and not zero (it still oscillates)"
    if not (math.isfinite(early) and math.isfinite(late)):
        return Verdict("no data", rule)
    return Verdict("holds" if 0.0 < late < early else "refuted", rule)


def correlated(c: float, limit: float = 0.5) -> Verdict:
    """"Varies in the same shape": holds if |corr| > limit (either sign: Eq. 45 integrates −γ x1 eᵀPB)."""
    rule = f"holds if \\|corr\\| > {limit:g}"
    if not math.isfinite(c):
        return Verdict("no data", rule)
    return Verdict("holds" if abs(c) > limit else "refuted", rule)
