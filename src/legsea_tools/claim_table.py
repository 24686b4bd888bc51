"""The rows of docs/paper_claims.md: one function per claim, measuring from the studies' runs and
judging with :mod:`legsea_tools.verdicts` (no verdict text is written by hand).

Each ``_c_*`` function takes the measured context (:class:`Context`) and returns a row: ``id``
(the table's number), ``claim``, ``ours`` (our figure), ``cond`` (conditions), ``rule`` (how the
verdict is reached, with its thresholds) and ``verdict``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Dict, List, Sequence

import numpy as np

from . import verdicts as V

E1 = "plant.phi-controller.xm1"
E2 = "plant.phi_dot-controller.xm2"
CUTOFFS = (1.0, 1.5, 2.0, 3.0)                       # transient cut-offs for claim 1 [s]
TREND_WINDOWS = ((0, 1), (1, 2), (2, 3), (3, 5), (5, 10))   # windows of claim 10 [s]
GAINS = {"controller.gamma_x11": 4000.0, "controller.gamma_x22": 50.0, "controller.gamma_r": 2000.0,
         "gamma_theta": 50.0}


def window_metric(a: float, b: float) -> str:
    return f"max_abs:{E1}@{a:g}:{b:g}"


# ----------------------------------------------------------------------------- the reference model's lag

def refmodel_lag(ref, Am, Bm, n: int = 2000) -> float:
    """Steady-state max |r − x_m1| of the reference model (Eq. 34) driven by the Fourier gait
    ``ref`` (ReferenceParams): each harmonic through x_m1/r = ((s − a22) b1 + a12 b2) / det(sI − Am)."""
    (a11, a12), (a21, a22) = Am
    b1, b2 = Bm

    def H(s):
        return ((s - a22) * b1 + a12 * b2) / ((s - a11) * (s - a22) - a12 * a21)

    w = 2.0 * math.pi / ref.period
    t = np.linspace(0.0, ref.period, n, endpoint=False)
    k = ref.scale * math.pi / 180.0
    err = np.full(n, (1.0 - H(0.0).real) * (ref.offset + k * ref.c0))
    for i, (a, b) in enumerate(zip(ref.a, ref.b), start=1):
        c = k * complex(a, -b)                         # a cos + b sin = Re[(a - j b) e^{j i w t}]
        g = 1.0 - H(1j * i * w)
        err += np.real(g * c * np.exp(1j * i * w * t))
    return float(np.max(np.abs(err)))


def period_for_lag(limit: float, Am, Bm, lo: float = 0.1, hi: float = 1e4) -> float:
    """The shortest gait period whose reference-model lag (:func:`refmodel_lag`) is ≤ limit (bisection in log T)."""
    from legsea_core.params import ReferenceParams
    f = lambda T: refmodel_lag(ReferenceParams(period=T), Am, Bm) - limit   # noqa: E731
    if f(hi) > 0.0:
        return math.nan
    if f(lo) <= 0.0:
        return lo
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if f(mid) > 0.0 else (lo, mid)
    return hi


# ----------------------------------------------------------------------------- context

@dataclass
class Context:
    nominal: object          # the nominal run's metrics (a pandas row)
    d: object                # the nominal run's series (DataFrame)
    oat: object              # gains one at a time (DataFrame)
    periodic: object         # Theta1 under the periodic disturbance: (row, series)
    quiet: object            # the same 30 s without a disturbance: (row, series)
    long: object             # the 600 s nominal run (a row)
    ten_ms: object           # 10 ms runs (DataFrame)
    mc: object               # Monte Carlo over the plant (DataFrame)
    search_one: object       # the 9 N.m search, one factor at a time (DataFrame)

    def col(self, name):
        return self.d[name].to_numpy(dtype=float)

    @property
    def t(self):
        return self.col("time")

    @property
    def e1(self):
        return self.col("plant.phi") - self.col("controller.xm1")


def _row(id_, claim, ours, cond, v: V.Verdict):
    return dict(id=id_, claim=claim, ours=ours, cond=cond, rule=v.rule, verdict=v.verdict)


def _c_error(cx: Context):
    t, e1 = cx.t, cx.e1
    vals = {c: float(np.max(np.abs(e1[t >= c]))) for c in CUTOFFS}
    k2 = int(np.argmin(np.abs(t - 2.0)))
    v5 = float(np.max(np.abs(e1[t >= 5.0])))
    ours = ("max \\|e1\\| after " + " / ".join(f"{c:g}" for c in CUTOFFS) + " s = "
            + " / ".join(f"{v:.4f}" for v in vals.values()) + f" rad (e1(2 s) = {e1[k2]:.4f}: the decaying tail "
            f"of the initial error); after 5 s {v5:.4f} rad")
    return _row("1", "except for the transient, max \\|e1\\| ≈ 0.03 rad", ours,
                "the paper gives no cut-off: " + ", ".join(f"{c:g}" for c in CUTOFFS) + " s",
                V.over_cutoffs(vals, "0.03"))


def _c_fig2(cx: Context):
    from legsea_core.params import ControllerParams
    p = ControllerParams()
    r = cx.col("reference.r")
    err = float(cx.nominal["max_abs_x1_minus_r_after"])
    rng = float(np.ptp(r))
    lag = refmodel_lag(_ref(), p.Am, p.Bm)
    T = period_for_lag(0.03, p.Am, p.Bm)
    ours = (f"max \\|x1 − r\\| after 2 s {err:.3f} rad, r spans {rng:.3f} rad; the reference model alone lags "
            f"the gait by {lag:.3f} rad (steady state, 4 harmonics through Eq. 34) and follows it to 0.03 rad only "
            f"for gait periods ≥ {T:.0f} s")
    return _row("1b", "(Fig. 2) the link tracks the desired angle trajectory with relatively small error", ours,
                "t ≥ 2 s; T = 1 s", V.small_error(err, rng))


def _ref():
    from legsea_core.params import ReferenceParams
    return ReferenceParams()


def _c_ratio(cx: Context):
    t = cx.t
    after = t >= 2.0
    ratio = float(cx.nominal["max_abs_e1_after"]) / float(np.max(np.abs(cx.col("plant.phi")[after])))
    return _row("2", "the error is less than 10 % of the angle", f"max \\|e1\\| / max \\|x1\\| = {100 * ratio:.1f} %",
                "t ≥ 2 s", V.ratio_below(ratio, 0.1, "max \\|e1\\| / max \\|x1\\|"))


def _c_reversal(cx: Context):
    fr = V.at_reversal(cx.t, cx.e1, cx.col("plant.phi_dot"), 3.0, 1.0)
    n = sum(f < 0.25 for f in fr)
    ours = (f"in {n} of {len(fr)} gait cycles (3–10 s) the largest \\|e1\\| falls where the limb's \\|x2\\| < 25 % of "
            f"its maximum (median \\|x2\\|/max there {np.median(fr):.2f})")
    return _row("3", "the error appears mainly at the peaks, where the limb reverses", ours,
                "t ≥ 3 s, per 1 s cycle; reversal = x2 (the limb's rate) near 0", V.mostly(fr))


def _c_e2(cx: Context):
    t = cx.t
    after = t >= 2.0
    e2 = cx.col("plant.phi_dot") - cx.col("controller.xm2")
    early, late = float(np.max(np.abs(e2[~after]))), float(np.max(np.abs(e2[after])))
    return _row("4", "e2 converges rapidly to zero but keeps oscillating around it",
                f"max \\|e2\\| in 0–2 s {early:.3f}, after 2 s {late:.3f} rad/s, RMS after 2 s "
                f"{np.sqrt(np.mean(e2[after] ** 2)):.3f}", "t ≥ 2 s", V.decays(early, late))


def _c_peak(cx: Context):
    t, tau = cx.t, cx.col("plant.tau_sea")
    kp = int(np.argmax(np.abs(tau)))
    start = float(np.max(np.abs(tau[t <= 0.5])))
    steady = float(cx.nominal["max_abs_tau_sea_after"])
    one = cx.search_one
    phi = one[one["plant.phi0"].notna() & (one["status"] == "ok")] if "plant.phi0" in one else one.iloc[:0]
    need = phi[phi["peak_abs_tau_sea"] >= 9.0]["plant.phi0"].min() if len(phi) else math.nan
    ours = (f"peak \\|τ_SEA\\| {np.max(np.abs(tau)):.3f} N·m at t = {t[kp]:.3f} s; in the start window 0–0.5 s "
            f"{start:.3f} N·m, against {steady:.3f} N·m after 2 s")
    return _row("5", "highest torque ≈ 9 N·m at the start", ours,
                "nominal; the search below: ≥ 9 N·m first at x1(0) = " + (f"{need:g} rad" if math.isfinite(need) else "– (none)"),
                V.start_peak(start, steady, "9"))


def _c_band(cx: Context):
    t, tau = cx.t, cx.col("plant.tau_sea")
    after = t >= 2.0
    lo, hi = float(np.min(tau[after])), float(np.max(tau[after]))
    return _row("6", "steady-state torque within ±1.5 N·m", f"τ_SEA after 2 s in [{lo:.3f}, {hi:.3f}] N·m", "t ≥ 2 s",
                V.band(lo, hi, "1.5"))


def _c_converge(cx: Context):
    t = cx.t
    moves = {g: V.settled(t, cx.col(f"controller.{g}"), 5.0)[1] for g in ("Kr", "Kx2", "Theta2")}
    ours = "range after 5 s / largest \\|value\\|: " + ", ".join(f"{g} {100 * m:.0f} %" for g, m in moves.items())
    return _row("7", "Kr, Kx2 and Θ2 converge quickly to a steady value", ours, "10 s", V.converged(moves))


def _c_kx1(cx: Context):
    after = cx.t >= 2.0
    kx1, e1 = cx.col("controller.Kx1"), cx.e1
    c = float(np.corrcoef(kx1[after] - kx1[after].mean(), e1[after])[0, 1])
    return _row("8", "Kx1 keeps varying in the same shape as e1",
                f"corr(Kx1 − mean, e1) = {c:+.2f} (mirrored: Eq. 45 integrates −γ x1 eᵀPB)", "t ≥ 2 s", V.correlated(c))


def _theta_ranges(pair):
    row, d = pair
    if row["status"] != "ok":
        return [math.nan] * 3
    tp, th = d["time"].to_numpy(), d["controller.Theta1"].to_numpy()
    return [float(np.ptp(th[(tp >= a) & (tp < b)])) for a, b in ((2, 10), (10, 20), (20, 30))]


def _c_theta(cx: Context):
    rng = _theta_ranges(cx.periodic)
    growth = max(rng) / max(rng[0], 1e-12)
    return _row("9", "Θ1 is bounded and oscillates slightly under a bounded disturbance",
                "range of Θ1 in 2–10 / 10–20 / 20–30 s: " + " / ".join(f"{r:.4f}" for r in rng),
                "τ_D = 0.2 sin(2π·2t) N·m, 30 s", V.ratio_below(growth, 5.0, "max range / range in 2–10 s"))


def _c_theta_cause(cx: Context):
    w, wo = _theta_ranges(cx.periodic), _theta_ranges(cx.quiet)
    return _row("9b", "Θ1's oscillation relies on the disturbance",
                f"range of Θ1 in 2–10 s: {wo[0]:.4f} without τ_D, {w[0]:.4f} with it; 20–30 s: {wo[2]:.4f} / {w[2]:.4f}",
                "30 s with and without τ_D = 0.2 sin(2π·2t) N·m", V.relies_on(w[0], wo[0]))


def _oat_mask(t, g):
    m = np.ones(len(t), bool)
    for k in GAINS:
        if k == g:
            continue
        col = "controller.gamma_theta11" if k == "gamma_theta" else k
        if col in t.columns:
            m &= (t[col].fillna(GAINS[k]).to_numpy() == GAINS[k])
    return m


def oat_scan(oat, g, limit: float = 8.0):
    """(all runs of gain g's scan, sorted; the ok runs up to ``limit`` × the paper's value; the gain column)."""
    col = "controller.gamma_theta11" if g == "gamma_theta" else g
    s = oat[_oat_mask(oat, g)].sort_values(col)
    ok = s[(s["status"] == "ok") & (s[col] / GAINS[g] <= limit)]
    return s, ok, col


def _values(ok, col, g, m):
    return ", ".join(f"{r[col] / GAINS[g]:g}×: {r[m]:.3g}" for _, r in ok.iterrows())


def _c_gx11_windows(cx: Context):
    g = "controller.gamma_x11"
    _, ok, col = oat_scan(cx.oat, g)
    per, parts = {}, []
    for a, b in TREND_WINDOWS:
        m = window_metric(a, b)
        per[f"{a:g}–{b:g} s"] = v = V.trend(ok[col], ok[m], -1)
        parts.append(f"{a:g}–{b:g} s: {v.verdict} ({_values(ok, col, g, m)})")
    ours = "; ".join(parts)
    return _row("10", "γx11 ↑ reduces the angle error in the transient", ours,
                "one gain at a time, 1/8–8×, max \\|e1\\| per window", V.trend_by_window(per))


TRENDS = (("11", "γx22 ↓ shortens the transient (max \\|e1\\| in 1–2 s)", "controller.gamma_x22", f"max_abs:{E1}@1:2", +1),
          ("12", "a low γx22 needs a much higher torque (peak \\|τ\\|)", "controller.gamma_x22", "peak_abs_tau_sea", -1),
          ("13", "γr ↑ strongly reduces the steady-state error (max \\|e1\\| in 3–5 s)", "controller.gamma_r",
           f"max_abs:{E1}@3:5", -1),
          ("14", "γr ↑ increases the oscillation of e2 (RMS e2 after 2 s)", "controller.gamma_r", f"rms:{E2}@2:", +1),
          ("15", "γθ ↑ reduces the effect of a disturbance (max \\|e1\\| after a 0.3 N·m step)", "gamma_theta",
           f"max_abs:{E1}@5:", -1))


def _trend_row(cx: Context, spec):
    id_, text, g, m, sign = spec
    _, ok, col = oat_scan(cx.oat, g)
    v = V.trend(ok[col], ok[m], sign)
    return _row(id_, text, f"rank corr. {V.spearman(ok[col], ok[m]):+.2f} over 1/8–8×; {_values(ok, col, g, m)}",
                "one gain at a time, walking + 0.3 N·m step at 5 s", v)


def _c_overshoot(cx: Context):
    g, m = "controller.gamma_x11", f"min:{E1}@0:2"
    s, _, col = oat_scan(cx.oat, g, limit=math.inf)
    ok = s[s["status"] == "ok"]
    top = float(ok[m].iloc[-1]) if len(ok) else math.nan
    rule = "holds if min e1 in 0–2 s of the largest γx11 is < 0 (e1 overshoots past the model)"
    v = V.Verdict("no data" if not math.isfinite(top) else ("holds" if top < 0.0 else "not seen (e1 stays positive)"), rule)
    return _row("16", "a large γx11 may cause overshoot", "min e1 in 0–2 s: " + _values(ok, col, g, m),
                "one gain at a time, up to 32×", v)


def _c_gtheta_unstable(cx: Context):
    s, _, col = oat_scan(cx.oat, "gamma_theta", limit=math.inf)
    nfail = int((s["status"] != "ok").sum())
    big = s[s[col] / GAINS["gamma_theta"] > 8]
    ours = f"{nfail} of {len(s)} γθ runs failed (" + ", ".join(
        f"{r[col] / 50.0:g}×: " + (f"peak \\|τ\\| {r['peak_abs_tau_sea']:.3g}" if r["status"] == "ok" else "failed")
        for _, r in big.iterrows()) + ")"
    v = V.Verdict("holds" if nfail else "not seen up to 128×", "holds if a γθ run of the scan (up to 128×) fails")
    return _row("17", "too large γθ makes the system over-sensitive and quickly unstable", ours, "γθ up to 128× (6400)", v)


def _c_ten_ms(cx: Context):
    ten = cx.ten_ms
    cells = "; ".join(f"{r['controller.derivative_mode']}/{r['algorithm']}: " +
                      (f"max \\|e1\\| {r['max_abs_e1_after']:.4f}, peak \\|τ\\| {r['peak_abs_tau_sea']:.3f}"
                       if r["status"] == "ok" else "diverged") for _, r in ten.iterrows())
    default = ten[(ten["controller.derivative_mode"] == "difference") & (ten["algorithm"] == "gauss-seidel")]
    ok = [f"{r['controller.derivative_mode']}/{r['algorithm']}" for _, r in ten.iterrows() if r["status"] == "ok"]
    rule = "holds if the default (difference/gauss-seidel) runs 10 s at 10 ms; differs if another variant does; else refuted"
    if len(default) and default["status"].eq("ok").all():
        v = V.Verdict("holds", rule)
    elif ok:
        v = V.Verdict("differs (stable only with " + " and ".join(ok) + ")", rule)
    else:
        v = V.Verdict("refuted (diverges at 10 ms)", rule)
    return _row("18", "a 10 ms sampling time", cells, "step 10 ms, 10 s (see `cosim stability`)", v)


def _c_robust(cx: Context):
    mr = cx.mc
    vals = np.where(mr["status"] == "ok", mr["max_abs_e1_after"], np.nan)
    v, out = V.share_within(vals, 0.03)
    ours = (f"{100 * out:.1f} % of {len(mr)} plants (Latin hypercube: m, k, ζ ±20 %, D 0.25–1.0) exceed 0.03 rad "
            f"(the paper's figure) after 2 s; median {np.nanmedian(vals):.4f}, max {np.nanmax(vals):.4f} rad")
    return _row("19", "(abstract) robust performance under uncertain plant parameters", ours,
                "Monte Carlo, nominal controller model", v)


def _c_stable(cx: Context):
    r = cx.long
    dur = float(r.get("t_end", 600.0)) if r["status"] == "ok" else 600.0
    if r["status"] != "ok":
        v = V.Verdict("refuted (the run failed: " + str(r["message"])[:60] + ")", V.stable(0.0, 0.0, 600.0).rule)
        ours = "the 600 s run failed"
    else:
        v = V.stable(float(r["burst"]), float(r["burst_time_s"]), dur)
        ours = (f"600 s nominal walk: burst {'from t = %.1f s' % r['burst_time_s'] if r['burst'] == 1.0 else 'none'}, "
                f"{int(r['burst_cycles']) if math.isfinite(r['burst_cycles']) else '–'} of {int(r['n_cycles'])} cycles; "
                f"worst cycle max \\|e1\\| {r['cycle_max_e1_worst']:.4f} rad")
    return _row("20", "(Conclusion) the closed loop is stable", ours, "600 s, step 1 ms, Gauss-Seidel", v)


ROWS: Sequence[Callable] = (_c_error, _c_fig2, _c_ratio, _c_reversal, _c_e2, _c_peak, _c_band, _c_converge, _c_kx1,
                            _c_theta, _c_theta_cause, _c_gx11_windows) + tuple(
    (lambda spec: (lambda cx: _trend_row(cx, spec)))(s) for s in TRENDS) + (
    _c_overshoot, _c_gtheta_unstable, _c_ten_ms, _c_robust, _c_stable)


def rows(cx: Context) -> List[Dict[str, str]]:
    return [f(cx) for f in ROWS]


def id_of(rows_: Sequence[Dict[str, str]], word: str) -> str:
    """The table number of the first claim whose text contains ``word`` (the header refers to it)."""
    return next(r["id"] for r in rows_ if word in r["claim"])
