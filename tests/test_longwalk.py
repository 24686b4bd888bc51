"""Long walks: robust adaptive laws, tracking mode, per-cycle metrics and the burst detector."""
import json
import math

import numpy as np
import pandas as pd
import pytest

from legsea_core import adaptation, prefilter
from legsea_core import controller as ctl
from legsea_core.closed_loop import simulate
from legsea_core.errors import ParameterError
from legsea_core.params import ControllerParams, ReferenceParams
from legsea_core.reference import Table, fourier, fourier_jerk
from legsea_tools import analysis, longwalk
from legsea_tools.longwalk_study import RECOMMENDED, TRACKING

GAMMA = dict(gamma_x=((4000.0, 0.0), (0.0, 50.0)), gamma_r=2000.0, gamma_theta=((50.0, 0.0), (0.0, 50.0)))


def _df(d):
    d = dict(d)
    assert d.pop("status") == "ok"
    return pd.DataFrame(d)


@pytest.fixture(scope="module")
def paper_60s():
    return _df(simulate(stop=60.0, record_every=2))


@pytest.fixture(scope="module")
def robust_60s():
    return _df(simulate(control=ControllerParams(**RECOMMENDED), stop=60.0, record_every=2))


# ---------------------------------------------------------------- the laws, by hand

def _robust(**kw):
    p = ControllerParams(**kw)
    rb = adaptation.from_params(p)
    assert rb is not None
    return rb


def test_paper_laws_have_no_modification():
    cc = ctl.constants(ControllerParams())
    assert cc.robust is None and cc.track is None


def test_dead_zone_by_hand():
    assert adaptation.dead_zone(0.01, 0.025, 3.0) == (pytest.approx(0.015), 3.0)
    assert adaptation.dead_zone(0.01, -0.025, 3.0) == (pytest.approx(-0.015), 3.0)
    assert adaptation.dead_zone(0.01, 0.004, 3.0) == (0.0, 0.0)
    assert adaptation.error_signal(_robust(dead_zone=0.01), 0.03, 1.0) == (pytest.approx(0.02), 1.0)


def test_sigma_modification_by_hand():
    rb = _robust(sigma_mod=0.01, Kx0=(0.1, 0.0), Kr0=0.0, Theta0=(0.0, 0.0))
    theta = (0.6, 0.2, -0.5, 0.3, 0.1)
    d = (1.0, 2.0, 3.0, 4.0, 5.0)
    dd = (0.0, 0.0, 0.0, 0.0, 0.0)
    md, mdd = adaptation.modify(rb, theta, d, dd, 0.0, 0.0)
    # theta' = d - sigma Gamma (theta - theta0), Gamma = diag(4000, 50, 2000, 50, 50)
    want = [1.0 - 0.01 * 4000 * 0.5, 2.0 - 0.01 * 50 * 0.2, 3.0 - 0.01 * 2000 * (-0.5),
            4.0 - 0.01 * 50 * 0.3, 5.0 - 0.01 * 50 * 0.1]
    assert md == pytest.approx(want, rel=1e-14)
    # theta'' = dd - sigma Gamma theta'
    g = (4000, 50, 2000, 50, 50)
    assert mdd == pytest.approx([-0.01 * g[i] * want[i] for i in range(5)], rel=1e-14)


def test_e_modification_by_hand():
    rb = _robust(e_mod=2.0)
    theta = (0.5, 0.0, 0.0, 0.0, -0.2)
    d = (0.1, 0.0, 0.0, 0.0, 0.0)
    dd = (0.0,) * 5
    s, s_d = -0.003, 0.5
    md, mdd = adaptation.modify(rb, theta, d, dd, s, s_d)
    w = 2.0 * 0.003                       # nu |s|
    assert md[0] == pytest.approx(0.1 - 4000 * w * 0.5, rel=1e-14)
    assert md[4] == pytest.approx(-50 * w * (-0.2), rel=1e-14)
    # w' = nu sign(s) s' = -1.0; theta'' = -Gamma (w' theta + w theta')
    assert mdd[0] == pytest.approx(-4000 * (-1.0 * 0.5 + w * md[0]), rel=1e-14)
    assert mdd[4] == pytest.approx(-50 * (-1.0 * (-0.2) + w * md[4]), rel=1e-14)


def test_projection_by_hand():
    rb = _robust(projection="box", proj_Kx2_max=0.35, proj_Kr_min=-1.0)
    theta = (0.0, 0.35, -1.0, 0.0, 0.0)
    md, mdd = adaptation.modify(rb, theta, (1.0, 2.0, -3.0, 4.0, 5.0), (1.0, 1.0, 1.0, 1.0, 1.0), 0.0, 0.0)
    assert md == [1.0, 0.0, 0.0, 4.0, 5.0]       # Kx2 at its max going up, Kr at its min going down
    assert mdd == [1.0, 0.0, 0.0, 1.0, 1.0]
    md, _ = adaptation.modify(rb, theta, (1.0, -2.0, 3.0, 4.0, 5.0), (0.0,) * 5, 0.0, 0.0)
    assert md == [1.0, -2.0, 3.0, 4.0, 5.0]      # pointing inwards: unchanged
    assert adaptation.clip(rb, (0.0, 0.4, -1.5, 0.0, 0.0)) == [0.0, 0.35, -1.0, 0.0, 0.0]


def test_controller_applies_the_modified_law():
    """The hooks in controller.evaluate/step: Eq. (45)'s rates minus sigma Gamma theta, and the box."""
    u = [0.5, 0.1, 0.0, 0.3, 0.05, 0.4, 0.0]
    base = ctl.constants(ControllerParams())
    sig_cc = ctl.constants(ControllerParams(sigma_mod=1e-3))
    s = ctl.latch(ctl.initial_state(base.params), u)
    s[ctl.KX1], s[ctl.KX2], s[ctl.KR], s[ctl.TH1], s[ctl.TH2] = 0.6, 0.2, -0.5, 0.3, 0.1
    d0 = ctl.evaluate(base, s, u, 1e-3).dstate
    d1 = ctl.evaluate(sig_cc, s, u, 1e-3).dstate
    g = (4000, 50, 2000, 50, 50)
    theta = (0.6, 0.2, -0.5, 0.3, 0.1)
    assert d1[2:7] == pytest.approx([d0[2 + i] - 1e-3 * g[i] * theta[i] for i in range(5)], rel=1e-12)
    assert d1[:2] == d0[:2]
    # box: K_x1' = -gamma x1 e^T P B does not depend on K_x1; start just inside the lower bound
    box = ctl.constants(ControllerParams(projection="box", proj_Kx1_min=-0.0501))
    s[ctl.KX1] = -0.05
    assert -0.05 + 1e-3 * d0[2] < -0.0501        # the unprojected step would leave the box
    new = ctl.step(box, s, u, 1e-3)
    assert new[ctl.KX1] == -0.0501 and new[ctl.KR] == ctl.step(base, s, u, 1e-3)[ctl.KR]
    s[ctl.KX1] = -0.0501                          # at the bound, pointing out: the law is held
    assert ctl.evaluate(box, s, u, 1e-3).dstate[2] == 0.0


def test_bad_robust_parameters_are_named():
    with pytest.raises(ParameterError, match="`sigma_mod` must be non-negative"):
        ControllerParams(sigma_mod=-1.0)
    with pytest.raises(ParameterError, match="`projection` must be one of"):
        ControllerParams(projection="on")
    with pytest.raises(ParameterError, match="`proj_Kr_min` must be less than `proj_Kr_max`"):
        ControllerParams(proj_Kr_min=2.0, proj_Kr_max=1.0)
    with pytest.raises(ParameterError, match="diagonal `gamma_x`"):
        ControllerParams(projection="box", gamma_x=((4000.0, 1.0), (1.0, 50.0)))
    with pytest.raises(ParameterError, match="`tracking` must be one of"):
        ControllerParams(tracking="yes")
    with pytest.raises(ParameterError, match="companion|A_m"):
        ControllerParams(tracking="prefilter", Am=((-1.0, 0.0), (0.0, -2.0)))


# ---------------------------------------------------------------- tracking mode

def test_prefilter_makes_the_reference_a_solution_of_the_model():
    a0, a1, b = prefilter.coefficients(((0.0, 1.0), (-6.0, -4.0)), (0.0, 6.0))
    assert (a0, a1, b) == (6.0, 4.0, 6.0)
    r, rd, rdd, rddd, rdddd = 0.4, -1.2, 3.0, 7.0, -20.0
    rc, rcd, rcdd = prefilter.command((a0, a1, b), r, rd, rdd, rddd, rdddd)
    # A_m (r, r') + B_m r_c = (r', r'')
    assert -a0 * r - a1 * rd + b * rc == pytest.approx(rdd, rel=1e-14)
    assert -a0 * rd - a1 * rdd + b * rcd == pytest.approx(rddd, rel=1e-14)
    assert -a0 * rdd - a1 * rddd + b * rcdd == pytest.approx(rdddd, rel=1e-14)


def test_reference_jerk_is_the_derivative_of_the_acceleration():
    p = ReferenceParams(period=0.8)
    h = 1e-5
    for t in (0.0, 0.13, 0.5):
        r, rd, rdd, rddd = fourier_jerk(p, t)
        assert (r, rd, rdd) == fourier(p, t)
        num = (fourier(p, t + h)[2] - fourier(p, t - h)[2]) / (2 * h)
        assert rddd == pytest.approx(num, rel=1e-6)
    tb = Table([0.0, 1.0, 2.0, 3.0], [0.0, 0.5, 0.2, 0.0], extrapolation="hold")
    num = (tb(1.5 + h)[2] - tb(1.5 - h)[2]) / (2 * h)
    assert tb.jerk(1.5) == pytest.approx(num, rel=1e-6)
    assert tb.jerk(-1.0) == 0.0


def test_tracking_mode_follows_the_gait():
    """Closed loop: with the prefilter the leg follows r itself, not the lagging reference model."""
    d = _df(simulate(control=ControllerParams(**TRACKING), stop=8.0, record_every=2))
    t = d["time"].to_numpy()
    after = t >= 2.0
    err_r = np.abs(d["plant.phi"] - d["reference.r"]).to_numpy()[after].max()
    err_m = np.abs(d["controller.xm1"] - d["reference.r"]).to_numpy()[after].max()
    assert err_r <= 0.05
    assert err_m <= 0.02
    # the same loop without the prefilter lags the gait by the reference model's delay
    kw = {k: v for k, v in TRACKING.items() if k != "tracking"}
    d0 = _df(simulate(control=ControllerParams(**kw), stop=4.0, record_every=2))
    lag = np.abs(d0["plant.phi"] - d0["reference.r"]).to_numpy()[d0["time"].to_numpy() >= 2.0].max()
    assert lag > 0.3


# ---------------------------------------------------------------- metrics and the detector

@pytest.mark.slow
def test_detector_flags_the_paper_laws_within_60_s(paper_60s):
    m = analysis.metrics(paper_60s, 2.0)
    assert m["period_s"] == pytest.approx(1.0, abs=2e-3)        # estimated from reference.r
    assert m["burst"] == 1.0
    assert 15.0 < m["burst_time_s"] < 21.0                       # the burst of t = 19 s
    assert m["cycle_peak_tau_sea_max_ratio"] > 1.4
    w = analysis.burst_warning(m)
    assert "burst" in w and f"{m['burst_time_s']:.2f} s" in w


@pytest.mark.slow
def test_detector_is_quiet_for_the_robust_setting(robust_60s):
    m = analysis.metrics(robust_60s, 2.0)
    assert m["burst"] == 0.0 and math.isnan(m["burst_time_s"])
    assert m["n_cycles"] == 58.0
    assert analysis.burst_warning(m) is None
    # the acceptance figures over the same window
    assert 0.9 <= m["cycle_peak_tau_sea_min_ratio"] and m["cycle_peak_tau_sea_max_ratio"] <= 1.1
    assert m["max_abs_e1_after"] <= 0.02


def test_detector_ignores_the_start_up_transient(robust_60s):
    """Counted from t = 0 the start-up cycles would look like a burst; from the transient on they are not."""
    lw = longwalk.per_cycle(robust_60s, transient=0.0, period=1.0)
    assert lw["summary"]["burst"] == 1.0 and lw["cycles"]["burst"][0] == 1.0   # the start-up cycle
    assert sum(lw["cycles"]["burst"]) == 1.0
    assert longwalk.per_cycle(robust_60s, 2.0, 1.0)["summary"]["burst"] == 0.0


def test_metrics_are_flat_floats_with_stable_keys(robust_60s, paper_60s):
    a = analysis.metrics(robust_60s, 2.0)
    b = analysis.metrics(paper_60s.iloc[:3000], 2.0)     # 6 s
    assert set(longwalk.summary_keys()) <= set(a)
    assert list(a) == list(b)
    c = analysis.metrics(paper_60s.iloc[:1000], 2.0)     # 2 s: no whole cycle, the same keys
    assert list(c) == list(a) and c["n_cycles"] == 0.0 and math.isnan(c["burst"])
    assert all(isinstance(v, float) for v in a.values())
    assert a["drift_Kx1_per_s"] == pytest.approx(
        np.polyfit(np.asarray(longwalk.per_cycle(robust_60s, 2.0)["cycles"]["t_start"]) + 0.5,
                   longwalk.per_cycle(robust_60s, 2.0)["cycles"]["mean_Kx1"], 1)[0], rel=1e-9)


def test_report_returns_json_ready_metrics_and_warns(paper_60s, tmp_path):
    lines = []
    df = paper_60s[paper_60s["time"] <= 25.0]
    m = __import__("legsea_tools.scenario", fromlist=["report"]).report(
        df, str(tmp_path / "w.csv"), plots=False, log=lines.append)
    text = json.dumps(m, allow_nan=False)            # strict JSON: NaN became null
    assert json.loads(text)["per_cycle"]["t_start"][0] == pytest.approx(2.0)
    assert len(m["per_cycle"]["burst"]) == int(m["n_cycles"])
    warn = [ln for ln in lines if "burst" in ln and "warning" in ln]
    assert len(warn) == 1 and "t = 1" in warn[0]


# ---------------------------------------------------------------- through the real FMUs

@pytest.mark.fmu
@pytest.mark.parametrize("name,kw", [("walking_robust", RECOMMENDED), ("walking_tracking", TRACKING)])
def test_shipped_long_walks_equal_the_in_process_loop(scenario_ssd, name, kw):
    from cosim import load_system, simulate as cosimulate
    r = cosimulate(load_system(str(scenario_ssd(name))), stop=1.5, step=1e-3)
    assert r.ok, r.message
    d = simulate(control=ControllerParams(**kw), stop=1.5)
    for c in r.df.columns:
        if c == "disturbance.y":        # the system's disturbance source (y = 0); tau_D = 0 in-process
            assert not r.df[c].to_numpy().any()
            continue
        a, b = np.asarray(d[c]), r.df[c].to_numpy()
        assert float(np.max(np.abs(a - b)) / (1.0 + np.max(np.abs(a)))) < 1e-11, c


@pytest.mark.slow
def test_longwalk_study_writes_its_table_and_plots(tmp_path, capsys):
    from legsea_tools import longwalk_study
    out = tmp_path / "lw"
    assert longwalk_study.main(["--stop", "4.5", "--jobs", "1", "--laws", "paper (Eq. 45),PID",
                                "--plants", "nominal,D,m +20%", "--out", str(out)]) == 0
    rows = pd.read_csv(out / "longwalk.csv")
    assert len(rows) == 8 and set(rows["status"]) == {"ok"}
    assert set(rows["law"]) == {"paper (Eq. 45)", "PID"}
    assert rows["n_cycles"].min() == 2.0
    assert "| paper (Eq. 45) | nominal | gauss-seidel |" in (out / "longwalk.md").read_text()
    assert len(list(out.glob("cycles_*.png"))) == 4
    # on the sweep engine: one row per walk in runs/, its per-cycle arrays kept with it
    runs = pd.read_parquet(out / "runs" / "runs.parquet")
    assert len(runs) == 8 and set(runs["status"]) == {"ok"}
    assert list(runs["max_abs_e1_after"]) == list(rows["max_abs_e1_after"])
    done = [json.loads(x) for x in (out / "runs" / "done.jsonl").read_text().splitlines()]
    assert len(done) == 8
    for d in done:
        cyc = d["extra"]["cycles"]
        assert len(cyc["t_start"]) == d["metrics"]["n_cycles"] == 2
        assert max(cyc["peak_abs_tau_sea"]) == pytest.approx(d["metrics"]["cycle_peak_tau_sea_first"]
                                                            * d["metrics"]["cycle_peak_tau_sea_max_ratio"])
    # the same command again resumes: nothing is walked again, the same table and plots
    first = (out / "longwalk.csv").read_text()
    (out / "cycles_nominal_jacobi.png").unlink()
    assert longwalk_study.main(["--stop", "4.5", "--jobs", "1", "--laws", "paper (Eq. 45),PID",
                                "--plants", "nominal,D,m +20%", "--out", str(out)]) == 0
    assert "(0 run now, 8 resumed)" in (out / "longwalk.md").read_text()
    assert (out / "longwalk.csv").read_text() == first
    assert (out / "cycles_nominal_jacobi.png").stat().st_size > 10000
    assert longwalk_study.main(["--laws", "nope", "--out", str(out)]) == 2
    assert "unknown law" in capsys.readouterr().err


def _synthetic_walk(chatter_tau_from=None, chatter_u_from=None, stop=10.0, dt=1e-3):
    """A smooth 1 s gait (its first 3 harmonics) in every signal; 28 Hz chatter added to
    tau_SEA alone, or to U_eq alone, from the given times on (a burst of one signal)."""
    t = np.arange(0.0, stop + 0.5 * dt, dt)
    gait = 0.3 * np.sin(2 * np.pi * t) + 0.1 * np.sin(4 * np.pi * t + 0.3) + 0.05 * np.cos(6 * np.pi * t)
    tau, u = 2.0 * gait, 5.0 * gait
    chatter = np.sin(2 * np.pi * 28.0 * t)
    if chatter_tau_from is not None:
        tau = tau + np.where(t >= chatter_tau_from, 0.5 * chatter, 0.0)
    if chatter_u_from is not None:
        u = u + np.where(t >= chatter_u_from, 2.0 * chatter, 0.0)
    cols = {"time": t, "reference.r": gait, "plant.phi": gait, "controller.xm1": gait,
            "plant.tau_sea": tau, "controller.U_eq": u}
    return pd.DataFrame(cols)


@pytest.mark.parametrize("which", ["tau_sea", "U_eq"])
def test_a_burst_of_either_signal_alone_is_a_burst(which):
    """The detector flags a cycle when tau_SEA *or* U_eq chatters (module docstring); the
    walking results always have both chattering together, which `and` would pass as well."""
    kw = {"chatter_tau_from": 6.0} if which == "tau_sea" else {"chatter_u_from": 6.0}
    s = longwalk.per_cycle(_synthetic_walk(**kw), transient=2.0, period=1.0)["summary"]
    assert s["n_cycles"] == 8 and s["burst"] == 1.0
    assert s["burst_cycles"] == 4.0                      # cycles starting at 6, 7, 8, 9 s
    assert s["burst_time_s"] == pytest.approx(6.0, abs=0.02)
    quiet = longwalk.per_cycle(_synthetic_walk(), transient=2.0, period=1.0)["summary"]
    assert quiet["burst"] == 0.0 and quiet["max_hf_fraction_tau_sea"] < 1e-6


def test_longwalk_study_takes_plant_names_that_hold_commas_and_prints_its_help(capsys):
    from legsea_tools import longwalk_study as lws
    assert lws._names("D,m +20%,D,m -20%", lws.PLANTS) == ["D,m +20%", "D,m -20%"]
    assert lws._names("nominal,D,m -20%", lws.PLANTS) == ["nominal", "D,m -20%"]
    assert lws._names("paper (Eq. 45),PID", lws.LAWS) == ["paper (Eq. 45)", "PID"]
    with pytest.raises(SystemExit) as e:
        lws.main(["--help"])        # a % in a help string made argparse raise ValueError
    assert e.value.code == 0 and "D,m -20%" in capsys.readouterr().out
    assert lws.main(["--plants", "D,x"]) == 2
