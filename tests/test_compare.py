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
    assert dt == pytest.approx(0.02)
    assert compare_signal("s", T, f(T - 0.5 * dt), T, ref).passed
    assert compare_signal("s", T, f(T - 0.99 * dt), T, ref).passed
    r = compare_signal("s", T, f(T - 5 * dt), T, ref)
    assert not r.passed and r.violations > 0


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
    assert dy == pytest.approx(0.006)                      # 0.002 * |r_min|
    assert compare_signal("s", T, c + 0.005, T, c).passed
    assert not compare_signal("s", T, c + 0.01, T, c).passed
    z = np.zeros_like(T)
    _, dz = tube_size(T, z, Tolerance())
    assert dz == pytest.approx(2e-6)                       # 0.002 * nominal floor 0.001
    assert compare_signal("s", T, z + 1e-6, T, z).passed
    assert not compare_signal("s", T, z + 1e-5, T, z).passed


def test_single_outlier_is_found_with_its_time():
    y = SINE.copy()
    k = int(np.argmin(np.abs(T - 7.3)))
    y[k] += 1.0
    r = compare_signal("s", T, y, T, SINE)
    assert not r.passed and r.violations == 1
    assert r.max_error_time == pytest.approx(7.3)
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
    assert hi[0] == pytest.approx(1.0) and lo[0] == pytest.approx(0.97)
    assert hi[1] == pytest.approx(0.52) and lo[1] == pytest.approx(0.48)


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
    a = compare_signal("s", tt, np.sin(5 * tt) + shift, tr, np.sin(5 * tr))
    b = compare_signal("s", tr, np.sin(5 * tr) + shift, tt, np.sin(5 * tt))
    assert isinstance(a.passed, bool) and isinstance(b.passed, bool)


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
