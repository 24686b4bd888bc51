"""cosim compare: the tube on analytic cases, properties, readers, reports, and fmpy's band."""
import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from cosim.compare import (CompareError, Tolerance, compare_files, compare_frames, compare_signal,
                           envelope, read_result, tube_size, write_report)

T = np.linspace(0.0, 10.0, 2001)
SINE = np.sin(2 * np.pi * T / 10.0 * 3)


def test_identical_curves_pass():
    r = compare_signal("s", T, SINE, T, SINE)
    assert r.passed and r.violations == 0 and r.max_error == 0.0


def test_time_shift_below_delta_t_passes_and_above_fails():
    # a cosine: flat at both ends, where a shifted curve shows values from outside the reference
    f = lambda t: np.cos(2 * np.pi * t / 10.0 * 3)
    ref = f(T)
    dt, _ = tube_size(T, ref, Tolerance())
    assert dt == pytest.approx(0.02, rel=1e-12)
    assert compare_signal("s", T, f(T - 0.5 * dt), T, ref).passed
    assert compare_signal("s", T, f(T - 0.99 * dt), T, ref).passed
    r = compare_signal("s", T, f(T - 5 * dt), T, ref)
    assert not r.passed and r.violations > 0


def test_the_time_width_is_from_the_references_span_not_its_end_time():
    """A reference over [1000, 1010] s: dt = rtol_t x 10 s = 0.02 s (not x 1010 s = 2.02 s); a
    cosine shifted by 0.5 s is outside the tube, for Reals as for Strings. Every other test
    reference starts at t = 0, where span and end time are one number."""
    t = 1000.0 + T
    f = lambda t: np.cos(2 * np.pi * (t - 1000.0) / 10.0 * 3)
    dt, _ = tube_size(t, f(t), Tolerance())
    assert dt == pytest.approx(0.02, rel=1e-9)
    assert compare_signal("s", t, f(t - 0.5 * dt), t, f(t)).passed
    r = compare_signal("s", t, f(t - 0.5), t, f(t))
    assert not r.passed and r.delta_t == pytest.approx(0.02, rel=1e-9)
    from cosim.compare import compare_strings
    labels = np.where(t >= 1005.0, "b", "a").astype(object)
    assert compare_strings("w", t, np.where(t >= 1005.01, "b", "a").astype(object), t, labels).passed
    w = compare_strings("w", t, np.where(t >= 1005.5, "b", "a").astype(object), t, labels)
    assert not w.passed and w.delta_t == pytest.approx(0.02, rel=1e-9)


def test_step_event_shifted_within_delta_t_passes():
    # reference with an event at t = 5: duplicate time, values 0 then 1
    tr = np.array([0.0, 5.0, 5.0, 10.0])
    yr = np.array([0.0, 0.0, 1.0, 1.0])
    tt = np.linspace(0, 10, 1001)
    assert compare_signal("s", tt, (tt >= 5.01).astype(float), tr, yr).passed      # dt = 0.02
    r = compare_signal("s", tt, (tt >= 5.05).astype(float), tr, yr)
    assert not r.passed and 5.02 <= r.max_error_time <= 5.05


def test_constant_and_zero_signals_get_the_floor():
    c = np.full_like(T, 3.0)
    _, dy = tube_size(T, c, Tolerance())
    assert dy == pytest.approx(0.006, rel=1e-12)                      # 0.002 * |r_min|
    assert compare_signal("s", T, c + 0.005, T, c).passed
    assert not compare_signal("s", T, c + 0.01, T, c).passed
    z = np.zeros_like(T)
    _, dz = tube_size(T, z, Tolerance())
    assert dz == pytest.approx(2e-6, rel=1e-12)                       # 0.002 * nominal floor 0.001
    assert compare_signal("s", T, z + 1e-6, T, z).passed
    assert not compare_signal("s", T, z + 1e-5, T, z).passed


def test_single_outlier_is_found_with_its_time():
    y = SINE.copy()
    k = int(np.argmin(np.abs(T - 7.3)))
    y[k] += 1.0
    r = compare_signal("s", T, y, T, SINE)
    assert not r.passed and r.violations == 1
    assert r.max_error_time == pytest.approx(7.3, rel=1e-12)
    assert r.max_error == pytest.approx(1.0 - 0.004, abs=0.02)


def test_missing_nan_and_coverage_fail_with_reasons():
    ref = pd.DataFrame({"time": T, "a": SINE, "b": SINE})
    test = pd.DataFrame({"time": T, "a": np.where(T > 4, np.nan, SINE)})
    c = compare_frames(test, ref)
    by = {s.name: s for s in c.signals}
    assert "missing in the test result" in by["b"].reason
    assert "non-finite value at t=" in by["a"].reason
    short = pd.DataFrame({"time": T[:1000], "a": SINE[:1000], "b": SINE[:1000]})
    c = compare_frames(short, ref)
    assert all("covers" in s.reason for s in c.signals) and not c.passed
    with pytest.raises(CompareError, match="no signal in common"):
        compare_frames(pd.DataFrame({"time": T, "x": SINE}), ref)


def test_per_signal_tolerances_and_window():
    ref = pd.DataFrame({"time": T, "a": SINE, "b": SINE})
    test = pd.DataFrame({"time": T, "a": SINE + 0.01, "b": SINE + np.where(T > 8, 1.0, 0.0)})
    c = compare_frames(test, ref, per_signal=[("a", Tolerance(rtol_y=0.01))])
    assert [s.passed for s in c.signals] == [True, False]
    c = compare_frames(test, ref, per_signal=[("*", Tolerance(rtol_y=0.01))], window=(0.0, 7.9))
    assert c.passed


def test_envelope_is_exact_for_a_coarse_reference_between_samples():
    # a triangle with its peak at a knot between test samples: the tube must contain the peak
    tr = np.array([0.0, 1.0, 2.0])
    yr = np.array([0.0, 1.0, 0.0])
    lo, hi = envelope(tr, yr, np.array([0.99, 1.5]), dt=0.02, dy=0.0)
    assert hi[0] == pytest.approx(1.0, rel=1e-12) and lo[0] == pytest.approx(0.97, rel=1e-12)
    assert hi[1] == pytest.approx(0.52, rel=1e-12) and lo[1] == pytest.approx(0.48, rel=1e-12)


smooth = st.lists(st.floats(-5, 5, allow_nan=False), min_size=2, max_size=6)


@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(smooth, st.integers(5, 400))
def test_property_identical_inputs_always_pass(coeffs, n):
    t = np.linspace(0, 3, n)
    y = sum(c * np.cos((i + 1) * t) for i, c in enumerate(coeffs))
    assert compare_signal("s", t, y, t, y).passed


@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(smooth, st.floats(0.0, 0.05), st.floats(1.0, 10.0), st.integers(0, 10_000))
def test_property_widening_never_turns_a_pass_into_a_fail(coeffs, noise, factor, seed):
    t = np.linspace(0, 3, 300)
    y = sum(c * np.cos((i + 1) * t) for i, c in enumerate(coeffs))
    y_test = y + noise * np.random.default_rng(seed).standard_normal(len(t))
    tol = Tolerance()
    if compare_signal("s", t, y_test, t, y, tol).passed:
        assert compare_signal("s", t, y_test, t, y, tol.widened(factor)).passed


@settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(2, 300), st.integers(2, 300), st.floats(-0.2, 0.2))
def test_property_either_grid_may_be_finer(n_ref, n_test, shift):
    tr, tt = np.linspace(0, 1, n_ref), np.linspace(0, 1, n_test)
    # either grid may be the finer one: the verdict and the violations are those of a brute-force tube
    for t_test, t_ref in ((tt, tr), (tr, tt)):
        y_test, y_ref = np.sin(5 * t_test) + shift, np.sin(5 * t_ref)
        r = compare_signal("s", t_test, y_test, t_ref, y_ref)
        dt, dy = tube_size(t_ref, y_ref, Tolerance())
        lo, hi = _brute_envelope(t_ref, y_ref, t_test, dt, dy)
        outside = int(np.sum((y_test > hi + 1e-12) | (y_test < lo - 1e-12)))
        inside = int(np.sum((y_test < hi - 1e-12) & (y_test > lo + 1e-12)))
        assert outside <= r.violations <= len(t_test) - inside
        assert r.passed == (r.violations == 0)
        if shift == 0.0 and n_ref == n_test:
            assert r.passed and r.max_error == 0.0


def _brute_envelope(t_ref, y_ref, t, dt, dy):
    """The tube by brute force: over [t - dt, t + dt] clipped to the reference, the extremes of the
    piecewise-linear reference are at the window's ends or at knots inside it (events included)."""
    lo, hi = np.empty(len(t)), np.empty(len(t))
    for i, ti in enumerate(t):
        a, b = max(ti - dt, t_ref[0]), min(ti + dt, t_ref[-1])
        vals = list(y_ref[(t_ref >= a) & (t_ref <= b)])
        for x in (a, b):
            j = int(np.searchsorted(t_ref, x, side="right"))
            j = min(max(j, 1), len(t_ref) - 1)
            t0, t1 = t_ref[j - 1], t_ref[j]
            if t1 > t0:
                w = min(max((x - t0) / (t1 - t0), 0.0), 1.0)
                vals.append(y_ref[j - 1] + w * (y_ref[j] - y_ref[j - 1]))
            vals += list(y_ref[t_ref == x])
        lo[i], hi[i] = min(vals) - dy, max(vals) + dy
    return lo, hi


@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.floats(0.0, 1.0), st.floats(-3, 3)), min_size=2, max_size=25),
       st.lists(st.floats(-0.2, 1.2), min_size=1, max_size=30), st.floats(0.0, 0.3), st.floats(0.0, 0.5),
       st.integers(0, 3))
def test_property_envelope_is_the_brute_force_tube(knots, times, dt, dy, n_events):
    t_ref = np.cumsum([0.0] + [k[0] for k in knots[1:]])
    y_ref = np.array([k[1] for k in knots])
    for j in range(1, min(n_events, len(t_ref) - 1) + 1):      # duplicate times mark events
        t_ref[j] = t_ref[j - 1]
    t_ref = np.maximum.accumulate(t_ref)
    if t_ref[-1] <= t_ref[0]:
        t_ref[-1] = t_ref[0] + 1.0
    t = t_ref[0] + np.array(times) * (t_ref[-1] - t_ref[0])
    lo, hi = envelope(t_ref, y_ref, t, dt, dy)
    blo, bhi = _brute_envelope(t_ref, y_ref, t, dt, dy)
    assert lo == pytest.approx(blo, rel=1e-12, abs=1e-12)
    assert hi == pytest.approx(bhi, rel=1e-12, abs=1e-12)


# --------------------------------------------------------------- against fmpy.util.validate_signal

def _fmpy_pass(t, y, t_ref, y_ref, dx, dy):
    from fmpy.util import validate_signal
    *_, i_out = validate_signal(t, y, t_ref.copy(), y_ref, num=1000, dx=dx, dy=dy)
    return not np.any(i_out)


@pytest.mark.parametrize("perturb, expected", [
    (lambda t, y: y, True),                                  # identical
    (lambda t, y: y + 0.05 * 2.0, True),                     # offset inside 0.1 * range
    (lambda t, y: y + 0.15 * 2.0, False),                    # offset outside
    (lambda t, y: np.sin(2 * np.pi * (t - 0.004)), True),    # time shift of 4 samples
    (lambda t, y: np.sin(2 * np.pi * (t - 0.05)), False),    # time shift of 50 samples
])
def test_verdicts_agree_with_fmpy_validate_signal(perturb, expected):
    pytest.importorskip("scipy")
    # fmpy: uniform band grid of num=1000 over the reference, window dx=20 samples, w = dy * range.
    # Equivalent tube: dt = (dx/2) samples = 10/999 of the span, dy relative to the range.
    t_ref = np.linspace(0.0, 1.0, 1000)
    y_ref = np.sin(2 * np.pi * t_ref)                        # range 2 >= |r_min| 1: same dy
    t = np.linspace(0.0, 1.0, 777)
    y = perturb(t, np.sin(2 * np.pi * t))
    ours = compare_signal("s", t, y, t_ref, y_ref, Tolerance(rtol_t=10 / 999, rtol_y=0.1)).passed
    assert ours == expected
    assert _fmpy_pass(t, y, t_ref, y_ref, dx=20, dy=0.1) == expected


def test_where_fmpy_and_csv_compare_differ():
    """fmpy scales the band by the range only; csv-compare (and we) also by |r_min|, so a
    signal with a large offset gets a wider tube here: 10 + 0.1 sin with a 0.05 offset."""
    pytest.importorskip("scipy")
    t_ref = np.linspace(0.0, 1.0, 1000)
    y_ref = 10.0 + 0.1 * np.sin(2 * np.pi * t_ref)
    t = np.linspace(0.0, 1.0, 500)
    y = 10.05 + 0.1 * np.sin(2 * np.pi * t)
    assert not _fmpy_pass(t, y, t_ref, y_ref, dx=20, dy=0.1)               # w = 0.1 * 0.2 = 0.02
    assert compare_signal("s", t, y, t_ref, y_ref, Tolerance(rtol_t=10 / 999, rtol_y=0.1)).passed  # dy = 0.99


# --------------------------------------------------------------- files

def test_readers_fmpy_csv_compare_and_libcosim(tmp_path):
    a = tmp_path / "fmpy.csv"
    a.write_text('"time","plant.phi"\n0.0,1.0\n1.0,2.0\n')
    b = tmp_path / "cc.csv"
    b.write_text('time;plant.phi\n0.0;1.0\n1.0;2.0\n')
    folder = tmp_path / "libcosim"
    folder.mkdir()
    (folder / "plant_20261213_101010_123456.csv").write_text(
        "Time,StepCount,phi [0 Real output],U_eq [7 Real input]\n0,0,1,0\n1,1,2,0\n")
    (folder / "reference_20261213_101010_123456.csv").write_text(
        "Time,StepCount,r [1 Real output]\n0,0,5\n1,1,6\n")
    for p in (a, b):
        assert list(read_result(str(p)).columns) == ["time", "plant.phi"]
    one = read_result(str(folder / "plant_20261213_101010_123456.csv"))
    assert list(one.columns) == ["time", "plant.phi", "plant.U_eq"]
    both = read_result(str(folder))
    assert set(both.columns) == {"time", "plant.phi", "plant.U_eq", "reference.r"}
    assert compare_files(str(folder), str(a)).passed
    assert compare_files(str(b), str(a), mapping={"plant.phi": "plant.phi"}).passed


@pytest.mark.parametrize("text, match", [
    ("", "empty file"),
    ('"t","x"\n0,1\n', "first column is 't', expected 'time'"),
    ('"time","x"\n0,abc\n1,2\n', "non-numeric column"),
    ('"time","x"\n1,1\n0,2\n', "time decreases at row 3"),
])
def test_a_file_that_is_not_what_it_claims_is_reported(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(CompareError, match=match):
        read_result(str(p))


def test_report_files(tmp_path):
    ref = pd.DataFrame({"time": T, "a": SINE, "b": SINE})
    test = pd.DataFrame({"time": T, "a": SINE, "b": SINE + np.where(T > 8, 1.0, 0.0)})
    c = compare_frames(test, ref, keep_arrays=True)
    index = write_report(c, str(tmp_path / "rep"), failed_only=True)
    files = sorted(p.name for p in (tmp_path / "rep").iterdir())
    assert files == ["b.csv", "b.png", "index.html", "summary.json"]
    summary = json.loads((tmp_path / "rep" / "summary.json").read_text())
    b = summary["signals"][1]
    assert summary["passed"] is False and b["verdict"] == "fail" and b["violations"] > 0
    assert {"fraction_outside", "max_error", "max_error_time", "integrated_error", "tolerance"} <= set(b)
    rows = (tmp_path / "rep" / "b.csv").read_text().splitlines()
    assert rows[0] == "time,reference,test,lower,upper,error" and len(rows) == len(T) + 1
    assert "FAIL" in open(index).read()


def test_cli_exit_codes(tmp_path):
    ref = tmp_path / "ref.csv"
    ok = tmp_path / "ok.csv"
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"time": T, "x": SINE}).to_csv(ref, index=False)
    pd.DataFrame({"time": T, "x": SINE}).to_csv(ok, index=False)
    pd.DataFrame({"time": T, "x": SINE + 1}).to_csv(bad, index=False)
    run = lambda *a: subprocess.run([sys.executable, "-m", "cosim", "compare", *map(str, a)],
                                    capture_output=True, text=True)
    assert run(ok, ref).returncode == 0
    p = run(bad, ref, "--report", tmp_path / "r")
    assert p.returncode == 1 and "0 of 1 signals pass" in p.stdout and (tmp_path / "r" / "index.html").exists()
    p = run(tmp_path / "missing.csv", ref)
    assert p.returncode == 2 and "no such file" in p.stderr and "Traceback" not in p.stderr
    p = run(ok, ref, "--tol", "x:rtol_q=1")
    assert p.returncode == 2 and "rtol_q" in p.stderr


def test_fmu_nominal_attributes_serve_as_floors(tmp_path):
    import zipfile
    from cosim.compare import nominals_from_fmus
    fmu = tmp_path / "n.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", '''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="n" guid="{0}">
  <CoSimulation modelIdentifier="n"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output"><Real nominal="5.0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>
</fmiModelDescription>''')
    side = tmp_path / "run.json"
    side.write_text(json.dumps({"components": {"inst": {"source": str(fmu)}}}))
    nominals = nominals_from_fmus(str(side))
    assert nominals == {"inst.y": 5.0}
    z = np.zeros_like(T)
    ref = pd.DataFrame({"time": T, "inst.y": z})
    test = pd.DataFrame({"time": T, "inst.y": z + 0.005})
    assert not compare_frames(test, ref).passed                      # floor 0.001 -> dy = 2e-6
    assert compare_frames(test, ref, nominals=nominals).passed       # floor 5 -> dy = 0.01


# --------------------------------------------------------------- the tube's parts, one by one

def test_tube_size_each_branch():
    tol = Tolerance()
    assert tube_size(T, SINE, tol) == (pytest.approx(0.002 * 10.0, rel=1e-12), pytest.approx(0.002 * 2.0, rel=1e-12))
    assert tube_size(T, SINE, Tolerance(atol_t=0.5))[0] == 0.5                     # atol_t above rtol_t span
    assert tube_size(T, SINE, Tolerance(atol_y=0.5))[1] == 0.5                     # atol_y above the relative part
    neg = -5.0 + 0.1 * SINE                                                        # range 0.2 < |r_min| 5.1 > |r_max| 4.9
    assert tube_size(T, neg, tol)[1] == pytest.approx(0.002 * 5.1, rel=1e-9)
    assert tube_size(T, -neg, tol)[1] == pytest.approx(0.002 * 4.9, rel=1e-9)      # |r_min|, not |r_max|


def test_below_and_above_the_tube_by_hand():
    c = np.full_like(T, 3.0)                                                       # dy = 0.006
    for sign in (1.0, -1.0):
        r = compare_signal("s", T, c + sign * 0.01, T, c)
        assert not r.passed and r.violations == len(T)
        assert r.max_error == pytest.approx(0.004, rel=1e-9)
        assert r.fraction_outside == pytest.approx(1.0, rel=1e-15)
        assert r.integrated_error == pytest.approx(0.004 * 10.0, rel=1e-9)
    assert compare_signal("s", T, c + 0.0059, T, c).passed
    assert compare_signal("s", T, c - 0.0059, T, c).passed


def test_one_outlier_counts_once_and_integrates_over_its_two_intervals():
    y = SINE.copy()
    y[1000] += 1.0                                                                 # t = 5.0
    r = compare_signal("s", T, y, T, SINE, keep_arrays=True)
    assert r.violations == 1 and r.fraction_outside == pytest.approx(1 / len(T), rel=1e-12)
    e = r.error[1000]
    assert e == pytest.approx(r.max_error, rel=1e-15) and e > 0.9
    assert r.integrated_error == pytest.approx(e * 0.005, rel=1e-9)                # trapezoids: e h/2 twice
    assert r.max_error_time == pytest.approx(5.0, rel=1e-12)
    ok = compare_signal("s", T, SINE, T, SINE)
    assert ok.passed and ok.max_error_time is None and ok.integrated_error == 0.0 and ok.reason == ""


def test_the_time_window_is_inclusive_and_both_ends_count():
    lo_t, hi_t = T[400], T[800]                                                    # 2.0 and 4.0
    for k, inside in ((400, True), (800, True), (399, False), (801, False), (200, False), (1400, False)):
        y = SINE.copy()
        y[k] += 1.0
        r = compare_signal("s", T, y, T, SINE, window=(lo_t, hi_t))
        assert r.passed != inside, k
        if inside:
            assert r.max_error_time == pytest.approx(T[k], rel=1e-12)
            assert r.samples == 401
    y = SINE.copy()
    y[100] += 1.0                                                                  # t = 0.5, before the window
    assert compare_signal("s", T, y, T, SINE, window=(lo_t, None)).passed
    assert not compare_signal("s", T, y, T, SINE, window=(None, hi_t)).passed
    y = SINE.copy()
    y[1900] += 1.0                                                                 # t = 9.5, after the window
    assert compare_signal("s", T, y, T, SINE, window=(None, hi_t)).passed
    assert not compare_signal("s", T, y, T, SINE, window=(lo_t, None)).passed
    assert compare_signal("s", T, SINE, T, SINE, window=(20.0, 30.0)).reason == "no samples in the time window"


def test_the_test_must_cover_the_reference_within_delta_t():
    dt = 0.02
    late = T + 0.9 * dt
    assert compare_signal("s", late, np.sin(2 * np.pi * (late - 0.9 * dt) / 10 * 3), T, SINE).passed
    for shift in (1.5 * dt, -1.5 * dt):
        tt = T + shift
        r = compare_signal("s", tt, SINE, T, SINE)
        assert not r.passed and "covers" in r.reason, shift
    cut = T[T <= 10.0 - 1.5 * dt]
    r = compare_signal("s", cut, np.sin(2 * np.pi * cut / 10 * 3), T, SINE)
    assert not r.passed and "covers" in r.reason


def test_the_last_matching_per_signal_tolerance_wins():
    ref = pd.DataFrame({"time": T, "a": SINE, "b": SINE})
    test = pd.DataFrame({"time": T, "a": SINE + 0.01, "b": SINE + 0.01})
    loose, strict = Tolerance(rtol_y=0.01), Tolerance()
    c = compare_frames(test, ref, per_signal=[("*", loose), ("a", strict)])
    assert [s.passed for s in c.signals] == [False, True]
    assert c.signals[0].delta_y == pytest.approx(0.004, rel=1e-12)
    assert c.signals[1].delta_y == pytest.approx(0.02, rel=1e-12)
    c = compare_frames(test, ref, per_signal=[("a", strict), ("*", loose)])
    assert c.passed


def test_signals_glob_and_mapping():
    ref = pd.DataFrame({"time": T, "plant.phi": SINE, "ctl.U": SINE})
    c = compare_frames(pd.DataFrame({"time": T, "plant.phi": SINE}), ref, signals=["plant.*"])
    assert [s.name for s in c.signals] == ["plant.phi"] and c.passed
    with pytest.raises(CompareError, match="no reference signal matches"):
        compare_frames(ref, ref, signals=["nothing.*"])


def test_readers_map_libcosim_strings_and_mismatched_folders(tmp_path):
    ref = tmp_path / "ref.csv"
    ref.write_text('"time","plant.phi"\n0.0,1.0\n1.0,2.0\n')
    renamed = tmp_path / "renamed.csv"
    renamed.write_text('"time","phi"\n0.0,1.0\n1.0,2.0\n')
    assert list(read_result(str(renamed), {"phi": "plant.phi"}).columns) == ["time", "plant.phi"]
    assert compare_files(str(renamed), str(ref), mapping={"phi": "plant.phi"}).passed
    with pytest.raises(CompareError, match="no signal in common"):
        compare_files(str(renamed), str(ref))
    with pytest.raises(CompareError, match="--map names column"):
        read_result(str(renamed), {"angle": "plant.phi"})
    semi = tmp_path / "semi.csv"
    semi.write_text("time;plant.phi;x\n0.0;1.5;2\n1.0;2.5;3\n")
    df = read_result(str(semi))
    assert list(df.columns) == ["time", "plant.phi", "x"] and df["plant.phi"].tolist() == [1.5, 2.5]
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "ctl_20261213_101010_1.csv").write_text(
        "Time,StepCount,U [0 Real output],mode [3 String parameter]\n0,0,1.5,model\n1,1,2.5,model\n")
    df = read_result(str(lib / "ctl_20261213_101010_1.csv"))
    assert list(df.columns) == ["time", "ctl.U"] and df["ctl.U"].tolist() == [1.5, 2.5]
    (lib / "plant_20261213_101010_1.csv").write_text("Time,StepCount,phi [0 Real output]\n0,0,1\n2,1,2\n")
    with pytest.raises(CompareError, match="do not share one time column"):
        read_result(str(lib))


def test_cli_window_and_map(tmp_path, capsys):
    from cosim.cli import main
    ref = tmp_path / "ref.csv"
    test = tmp_path / "test.csv"
    pd.DataFrame({"time": T, "x": SINE}).to_csv(ref, index=False)
    pd.DataFrame({"time": T, "y": np.where(T > 6, SINE + 1, SINE)}).to_csv(test, index=False)

    def run(*a):
        rc = main(["compare", *map(str, a)])
        out, err = capsys.readouterr()
        return rc, out, err
    rc, out, err = run(test, ref, "--map", "y=x", "--window", "0:5")
    assert rc == 0 and "1 of 1 signals pass" in out, out + err
    rc, out, err = run(test, ref, "--map", "y=x", "--window", "5:")
    assert rc == 1 and "0 of 1 signals pass" in out
    rc, out, err = run(test, ref, "--map", "x=y")
    assert rc == 2 and "--map names column" in err
    rc, out, err = run(test, ref, "--map", "y=x", "--window", "a:b")
    assert rc == 2 and "--window" in err and "Traceback" not in err


def test_compare_benchmark_removes_its_files(tmp_path, monkeypatch, capsys):
    """`cosim bench`'s comparison part writes two CSV files into a temporary folder of its own
    and removes it (it once left 80 MB behind per bench run)."""
    import tempfile
    from cosim.compare import benchmark
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    assert benchmark(rows=2000, signals=2, repeats=1) == 0
    assert "2 of 2 pass" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_report_leaves_the_earlier_one_and_nothing_half_written(tmp_path, monkeypatch):
    """Ctrl-C while the report is written: the earlier report stays whole, no temporary
    folder is left; the next complete report replaces the earlier one whole."""
    import cosim.compare_report as cc           # where write_report looks _plot_signal up
    ref = pd.DataFrame({"time": T, "a": SINE, "b": SINE})
    test = pd.DataFrame({"time": T, "a": SINE, "b": SINE + np.where(T > 8, 1.0, 0.0)})
    c = compare_frames(test, ref, keep_arrays=True)
    rep = tmp_path / "rep"
    write_report(c, str(rep), plots=False)
    before = {p.name: p.read_bytes() for p in rep.iterdir()}
    assert sorted(before) == ["a.csv", "b.csv", "index.html", "summary.json"]
    calls = []
    real = cc._plot_signal

    def interrupted(s, path, unit=""):
        calls.append(path)
        if len(calls) == 2:                    # the first signal's files are written by now
            raise KeyboardInterrupt
        return real(s, path, unit)
    monkeypatch.setattr(cc, "_plot_signal", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_report(c, str(rep))
    assert len(calls) == 2
    assert {p.name: p.read_bytes() for p in rep.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]
    monkeypatch.setattr(cc, "_plot_signal", real)
    write_report(c, str(rep), failed_only=True)
    assert sorted(p.name for p in rep.iterdir()) == ["b.csv", "b.png", "index.html", "summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_a_report_refuses_a_folder_of_other_files(tmp_path):
    c = compare_frames(pd.DataFrame({"time": T, "a": SINE}), pd.DataFrame({"time": T, "a": SINE}), keep_arrays=True)
    (tmp_path / "mine.txt").write_text("keep me")
    with pytest.raises(CompareError, match="is a folder that is not an earlier report"):
        write_report(c, str(tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.txt"]
