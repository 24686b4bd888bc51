"""The verdict rules of docs/paper_claims.md (legsea_tools.verdicts, claim_table) on hand-made signals:
each rule at its holds / differs / refuted boundaries, and the measurements the table makes."""
import math

import numpy as np
import pytest

from legsea_tools import claim_table as ct
from legsea_tools import verdicts as V


def test_printed_interval_is_half_a_unit_of_the_last_digit():
    assert V.printed_interval("0.03") == pytest.approx((0.025, 0.035), abs=1e-15)
    assert V.printed_interval("9") == (8.5, 9.5)
    assert V.printed_interval("1.5") == pytest.approx((1.45, 1.55), abs=1e-15)


@pytest.mark.parametrize("value, word", [(0.025, "reproduced"), (0.0349, "reproduced"), (0.035, "differs"),
                                          (0.0249, "differs"), (0.0151, "differs"), (0.05, "differs")])
def test_approx_reproduced_only_when_it_rounds_to_the_printed_figure(value, word):
    assert V.approx(value, "0.03").verdict.startswith(word)


def test_approx_gives_the_factor_and_its_direction():
    assert V.approx(0.015, "0.03").verdict == "differs (2.0× smaller)"
    assert V.approx(0.06, "0.03").verdict == "differs (2.0× larger)"
    assert V.approx(math.nan, "0.03").verdict == "no data"


def test_claim_1_depends_on_the_cut_off():
    # the figures: 0.050 / 0.025 / 0.0151 / 0.0064 rad after 1.0 / 1.5 / 2.0 / 3.0 s
    v = V.over_cutoffs({1.0: 0.050, 1.5: 0.025, 2.0: 0.0151, 3.0: 0.0064}, "0.03")
    assert v.verdict == ("depends on the cut-off the paper does not give: differs for 1 s, 2 s, 3 s; "
                         "reproduced for 1.5 s")
    assert V.over_cutoffs({1.0: 0.031, 2.0: 0.029}, "0.03").verdict == "reproduced"
    assert V.over_cutoffs({1.0: 0.1, 2.0: 0.005}, "0.03").verdict == "differs"       # larger, then smaller


def test_small_error_boundaries():
    assert V.small_error(0.03, 1.0).verdict == "holds"
    assert V.small_error(0.031, 1.0).verdict == "differs"
    assert V.small_error(0.1, 1.0).verdict == "differs"                 # exactly 10 %: not beyond
    assert V.small_error(0.101, 1.0).verdict.startswith("refuted")
    assert V.small_error(0.481, 0.54).verdict == "refuted (89% of the range)"


def test_stable_reads_the_burst_detector():
    assert V.stable(0.0, math.nan, 600).verdict == "holds"
    assert V.stable(1.0, 18.94, 600).verdict == "refuted (bursts from t = 18.9 s)"
    assert V.stable(math.nan, math.nan, 600).verdict == "no data"


def test_relies_on_the_disturbance():
    assert V.relies_on(0.0361, 0.0239).verdict == "refuted (without: 66% of with)"   # the figures
    assert V.relies_on(0.04, 0.02).verdict == "holds"                               # exactly half
    assert V.relies_on(0.04, 0.0201).verdict.startswith("refuted")


def test_start_peak_absent_is_refuted_not_differs():
    assert V.start_peak(0.311, 0.446, "9").verdict.startswith("refuted")      # our run: below the steady state
    assert V.start_peak(0.446, 0.446, "9").verdict.startswith("refuted")
    assert V.start_peak(3.0, 0.45, "9").verdict == "differs (3.0× smaller)"
    assert V.start_peak(8.6, 0.45, "9").verdict == "reproduced"


def test_band_within_but_not_filling_it_differs():
    assert V.band(0.07, 0.44, "1.5").verdict.startswith("differs (within")        # never negative, 3× smaller
    assert V.band(-1.2, 1.3, "1.5").verdict == "reproduced"
    assert V.band(-1.1, 1.3, "1.5").verdict.startswith("differs")                 # 1.1 < 0.75 × 1.5
    assert V.band(-0.5, 1.55, "1.5").verdict.startswith("refuted")
    assert V.band(-1.549, 1.2, "1.5").verdict == "reproduced"


def test_settled_and_converged():
    t = np.linspace(0.0, 10.0, 1001)
    flat = 1.0 - np.exp(-5.0 * t)                  # settled by 5 s: moves 1.4e-11 after it
    drift = 0.2 * t                                # still moving: 50 % of its largest value after 5 s
    ok, m = V.settled(t, flat, 5.0)
    assert ok and m < 1e-9
    ok, m = V.settled(t, drift, 5.0)
    assert not ok and m == pytest.approx(0.5, rel=1e-12)
    assert V.converged({"Kr": 0.05, "Kx2": 0.0}).verdict == "holds"                # 5 %: settled
    assert V.converged({"Kr": 0.051, "Kx2": 0.0}).verdict == "partly (only Kx2)"
    assert V.converged({"Kr": 0.2, "Kx2": 0.3}).verdict.startswith("refuted")


def test_spearman_against_hand_ranks():
    assert V.spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert V.spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    # ranks x 1..5, y (1, 3, 2, 5, 4): rho = 1 - 6 * sum d^2 / (n (n^2 - 1)) = 1 - 6 * 4 / 120 = 0.8
    assert V.spearman([1, 2, 3, 4, 5], [1, 3, 2, 5, 4]) == pytest.approx(0.8, rel=1e-12)
    assert math.isnan(V.spearman([1, 2], [1, 2]))


def test_trend_rule():
    g = [1, 2, 4, 8]
    assert V.trend(g, [0.4, 0.3, 0.2, 0.1], -1).verdict == "holds"
    assert V.trend(g, [0.1, 0.2, 0.3, 0.4], -1).verdict == "refuted (the opposite trend)"
    assert V.trend(g, [0.100, 0.102, 0.104, 0.105], -1).verdict == "not seen (changes by 5 %)"
    assert V.trend(g, [0.1, 0.4, 0.1, 0.4], -1).verdict == "not seen (no monotonic trend)"
    assert V.trend(g, [0.2, 0.2, 0.2, 0.2], -1).verdict == "not seen (changes by 0 %)"   # the fixed initial error


def test_trend_by_window_counts_the_windows():
    h, r, n = V.Verdict("holds", ""), V.Verdict("refuted (x)", ""), V.Verdict("not seen (y)", "")
    assert V.trend_by_window({"a": n, "b": h, "c": h, "d": h, "e": h}).verdict == "holds (in 4 of 5 windows)"
    assert V.trend_by_window({"a": n, "b": h, "c": r, "d": r, "e": r}).verdict == "refuted (in 3 of 5 windows)"
    assert V.trend_by_window({"a": n, "b": h, "c": h, "d": r}).verdict == "mixed (holds in 2 of 4 windows)"


def test_reversal_uses_the_limb_rate_x2():
    # x2 = cos(2 pi t): the limb reverses where x2 = 0, at t = 0.25, 0.75 (+ k); the error peaks there
    t = np.linspace(0.0, 5.0, 5001)
    x2 = np.cos(2 * np.pi * t)
    e1 = np.exp(-((np.mod(t, 1.0) - 0.25) / 0.02) ** 2)
    fr = V.at_reversal(t, e1, x2, 1.0, 1.0)
    assert len(fr) == 4 and max(fr) < 1e-3
    assert V.mostly(fr).verdict == "holds"
    late = V.at_reversal(t, np.exp(-((np.mod(t, 1.0) - 0.5) / 0.02) ** 2), x2, 1.0, 1.0)   # at x2 = -1
    assert min(late) > 0.99 and V.mostly(late).verdict == "refuted"
    assert V.mostly([0.1, 0.1, 0.5, 0.5]).verdict == "differs"       # 50 %: between 25 and 75 %


def test_share_within():
    v, out = V.share_within([0.01] * 19 + [0.05], 0.03)
    assert v.verdict == "holds" and out == pytest.approx(0.05)        # 95 % inside
    v, out = V.share_within([0.01] * 33 + [0.05] * 7, 0.03)
    assert v.verdict == "differs (17.5 % exceed)" and out == pytest.approx(0.175)
    v, _ = V.share_within([0.01] * 18 + [math.nan, 0.05], 0.03)      # a failed run counts outside
    assert v.verdict == "differs (10.0 % exceed)"
    assert V.share_within([0.05] * 3 + [0.01], 0.03)[0].verdict.startswith("refuted")


def test_reference_model_lag_of_one_harmonic_by_hand():
    # r = 10 deg cos(w t), T = 2 pi (w = 1), Am = [[0,1],[-6,-4]], Bm = [0,6]: H(j) = 6 / (5 + 4j),
    # |1 - H| r_amp = |(-1 + 4j) / (5 + 4j)| * 10 deg
    from legsea_core.params import ReferenceParams
    ref = ReferenceParams(period=2 * math.pi, c0=0.0, a=(10.0,), b=(0.0,))
    want = abs(complex(-1, 4) / complex(5, 4)) * 10 * math.pi / 180
    got = ct.refmodel_lag(ref, ((0.0, 1.0), (-6.0, -4.0)), (0.0, 6.0))
    assert got == pytest.approx(want, rel=1e-5)
    # a DC offset passes (H(0) = 1); a b coefficient is the same harmonic shifted
    assert ct.refmodel_lag(ReferenceParams(period=2 * math.pi, c0=20.0, a=(0.0,), b=(10.0,)),
                           ((0.0, 1.0), (-6.0, -4.0)), (0.0, 6.0)) == pytest.approx(want, rel=1e-5)


def test_period_for_lag_is_where_the_lag_crosses_the_limit():
    Am, Bm = ((0.0, 1.0), (-6.0, -4.0)), (0.0, 6.0)
    T = ct.period_for_lag(0.03, Am, Bm)
    from legsea_core.params import ReferenceParams
    assert ct.refmodel_lag(ReferenceParams(period=T), Am, Bm) <= 0.03
    assert ct.refmodel_lag(ReferenceParams(period=0.99 * T), Am, Bm) > 0.03


def test_boundaries_at_exact_binary_values():
    assert V.approx(8.5, "9").verdict == "reproduced"          # the interval is closed below
    assert V.approx(9.5, "9").verdict.startswith("differs")    # and open above
    t = np.array([0.0, 4.0, 5.0, 6.0])
    assert V.settled(t, np.array([1.0, 0.0, 0.5, 0.5625]), 5.0, tol=0.0625)[0]       # range 1/16 of 1: settled
    assert not V.settled(t, np.array([1.0, 0.0, 0.5, 0.5625]), 5.0, tol=0.0624)[0]


def test_spearman_averages_tied_ranks():
    # ranks x (0, 1.5, 1.5, 3), y (0, 1, 2, 3): Pearson = 4.5 / sqrt(4.5 * 5) = 0.9487
    assert V.spearman([1, 2, 2, 3], [1, 2, 3, 4]) == pytest.approx(4.5 / math.sqrt(22.5), rel=1e-12)


# ---------------------------------------------------------------- the table on a hand-made study

def _context(e1_tail=0.03):
    import pandas as pd
    t = np.round(np.arange(0.0, 10.0 + 1e-9, 1e-3), 9)
    r = 0.3 + 0.25 * np.cos(2 * np.pi * t)
    e1 = e1_tail * np.exp(-(t - 1.0)) * (t >= 1.0) + 0.2 * (t < 1.0)
    x1 = r + e1                                    # the model follows r exactly here: xm1 = r
    x2 = np.gradient(x1, t)
    tau = -1.2 + 2.5 * (0.5 + 0.5 * np.sin(2 * np.pi * t)) + 8.0 * np.exp(-((t - 0.1) / 0.05) ** 2)
    d = pd.DataFrame({"time": t, "plant.phi": x1, "controller.xm1": r, "reference.r": r, "plant.phi_dot": x2,
                      "controller.xm2": x2 - 0.01 * np.exp(-t), "plant.tau_sea": tau,
                      "controller.Kr": 1 - np.exp(-3 * t), "controller.Kx2": 0.1 * t,
                      "controller.Theta2": np.exp(-t), "controller.Kx1": -e1, "controller.Theta1": 0.01 * np.sin(t)})
    nominal = pd.Series({"max_abs_x1_minus_r_after": float(np.max(np.abs(e1[t >= 2]))),
                         "max_abs_e1_after": float(np.max(np.abs(e1[t >= 2]))),
                         "max_abs_tau_sea_after": float(np.max(np.abs(tau[t >= 2])))})
    rows = []
    for g, v0 in ct.GAINS.items():
        for f in (0.125, 0.5, 1.0, 2.0, 8.0):
            row = {k: v for k, v in ct.GAINS.items() if k != "gamma_theta"}
            row.update({"controller.gamma_theta11": 50.0, "status": "ok", "peak_abs_tau_sea": 1.0 / f,
                        f"min:{ct.E1}@0:2": 0.01, f"rms:{ct.E2}@2:": f, f"max_abs:{ct.E1}@5:": 1.0 / f,
                        f"max_abs:{ct.E1}@3:5": 1.0 / f, f"max_abs:{ct.E1}@1:2": 1.0})
            row.update({ct.window_metric(a, b): 0.01 / f for a, b in ct.TREND_WINDOWS})
            row["controller.gamma_theta11" if g == "gamma_theta" else g] = v0 * f
            rows.append(row)
    oat = pd.DataFrame(rows)
    ok = pd.Series({"status": "ok"})
    quiet = pd.DataFrame({"time": t * 3, "controller.Theta1": 0.2 * np.sin(t)})
    loud = pd.DataFrame({"time": t * 3, "controller.Theta1": 1.0 * np.sin(t)})
    long = pd.Series({"status": "ok", "t_end": 600.0, "burst": 1.0, "burst_time_s": 18.94, "burst_cycles": 500.0,
                      "n_cycles": 598.0, "cycle_max_e1_worst": 0.2})
    ten = pd.DataFrame([{"controller.derivative_mode": m, "algorithm": a, "status": "ok" if m == "model" else "failed",
                         "max_abs_e1_after": 0.01, "peak_abs_tau_sea": 0.6}
                        for m in ("difference", "model") for a in ("gauss-seidel", "jacobi")])
    mc = pd.DataFrame({"status": ["ok"] * 40, "max_abs_e1_after": [0.01] * 33 + [0.05] * 7})
    one = pd.DataFrame({"plant.phi0": [0.2, 1.2], "status": ["ok", "ok"], "peak_abs_tau_sea": [0.5, 9.5]})
    return ct.Context(nominal=nominal, d=d, oat=oat, periodic=(ok, loud), quiet=(ok, quiet), long=long,
                      ten_ms=ten, mc=mc, search_one=one)


def test_the_table_on_a_hand_made_study():
    rows = {r["id"]: r for r in ct.rows(_context())}
    assert list(rows) == ["1", "1b", "2", "3", "4", "5", "6", "7", "8", "9", "9b", "10", "11", "12", "13", "14",
                          "15", "16", "17", "18", "19", "20"]
    assert all(r["rule"] and r["verdict"] for r in rows.values())
    # claim 1: e1 = 0.03 e^-(t-1) after 1 s: 0.03 (reproduced) after 1 s, 0.011 after 2 s (differs)
    assert rows["1"]["verdict"].startswith("depends on the cut-off") and "reproduced for 1 s" in rows["1"]["verdict"]
    # start peak at 0.1 s: -1.2 + 2.5 (0.5 + 0.5 sin 0.2 pi) + 8 = 8.78 N.m, rounds to 9
    assert rows["5"]["verdict"] == "reproduced"
    assert rows["6"]["verdict"] == "reproduced"                    # [-1.2, 1.3] fills ±1.5 to 75 %
    # Kr = 1 - e^-3t and Theta2 = e^-t have settled by 5 s (3e-7, 0.7 %), Kx2 = 0.1 t has not (50 %)
    assert rows["7"]["verdict"] == "partly (only Kr, Theta2)"
    assert rows["9b"]["verdict"] == "holds"                        # 0.2 without against 1.0 with
    assert rows["10"]["verdict"] == "holds (in 5 of 5 windows)"   # every window falls as 1/f
    assert rows["12"]["verdict"] == "holds" and rows["13"]["verdict"] == "holds"
    assert rows["18"]["verdict"].startswith("differs (stable only with model/gauss-seidel and model/jacobi")
    assert rows["19"]["verdict"] == "differs (17.5 % exceed)"
    assert rows["20"]["verdict"] == "refuted (bursts from t = 18.9 s)"
    assert ct.id_of(list(rows.values()), "10 ms") == "18"


# ---------------------------------------------------------------- the torque explained

def test_steady_reference_model_against_an_integration_of_eq34():
    # independent: RK4 of X_m' = A_m X_m + B_m r for 12 s (transient e^-2t: 4e-11), then the last second
    from legsea_core.params import ReferenceParams
    from legsea_core.reference import fourier
    from legsea_tools import torque_explained as te
    ref = ReferenceParams(period=1.0)
    Am, Bm = ((0.0, 1.0), (-6.0, -4.0)), (0.0, 6.0)

    def f(t, x):
        r = fourier(ref, t)[0]
        return np.array([Am[0][0] * x[0] + Am[0][1] * x[1] + Bm[0] * r, Am[1][0] * x[0] + Am[1][1] * x[1] + Bm[1] * r])
    h, x, t = 1e-3, np.zeros(2), 0.0
    ts, xs = [], []
    while t < 12.0 - 1e-9:
        k1 = f(t, x); k2 = f(t + h / 2, x + h / 2 * k1); k3 = f(t + h / 2, x + h / 2 * k2); k4 = f(t + h, x + h * k3)  # noqa: E702
        x, t = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t + h
        if t >= 11.0:
            ts.append(t)
            xs.append(x.copy())
    ts, xs = np.array(ts), np.array(xs)
    xm, xmd, xmdd = te.steady_xm(ref, Am, Bm, ts)
    np.testing.assert_allclose(xm, xs[:, 0], atol=1e-9)
    np.testing.assert_allclose(xmd, xs[:, 1], atol=1e-8)
    r = np.array([fourier(ref, float(tt))[0] for tt in ts])
    np.testing.assert_allclose(xmdd, Am[1][0] * xs[:, 0] + Am[1][1] * xs[:, 1] + Bm[1] * r, atol=1e-7)


def test_inverse_dynamics_terms_by_hand():
    from legsea_core.params import PlantParams
    from legsea_tools import torque_explained as te
    c = PlantParams().derived()
    t = np.linspace(0.0, 1.0, 101)
    phi, phid, phidd = 0.3 * np.sin(2 * np.pi * t), 0.6 * np.pi * np.cos(2 * np.pi * t), -1.2 * np.pi ** 2 * np.sin(2 * np.pi * t)
    terms = te.inverse_dynamics(c, phi, phid, phidd)
    np.testing.assert_allclose(terms["inertia J phi''"], 2 * 0.0525 ** 2 * phidd, rtol=1e-12)
    np.testing.assert_allclose(terms["damping D phi'"], 0.5 * phid, rtol=1e-12)
    np.testing.assert_allclose(terms["gravity m g d3 sin phi"], 2 * 9.81 * 0.0525 * np.sin(phi), rtol=1e-12)
    np.testing.assert_allclose(terms["total"], sum(terms[k] for k in terms if k != "total"), rtol=1e-12)
