import csv
import math

import pytest

from legsea_core import ParameterError
from legsea_core.params import ReferenceParams
from legsea_core.reference import Table, fourier
from legsea_tools import resources

# found as the build finds it: the checkout's data/ or the installed package's copy
DATA = resources.source("data/hip_flexion_normative.csv")


def _normative():
    rows = [r for r in csv.reader(open(DATA)) if r and not r[0].startswith("#")][1:]
    return [(float(a), float(b)) for a, b in rows]


def test_fourier_fit_reproduces_the_normative_data():
    # GUIDE: four-harmonic fit, 0.35 deg RMS residual over 51 points
    p = ReferenceParams(period=1.0)
    pts = _normative()
    assert len(pts) == 51
    res = [math.degrees(fourier(p, pct / 100.0)[0]) - deg for pct, deg in pts]
    rms = math.sqrt(sum(r * r for r in res) / len(res))
    assert rms == pytest.approx(0.35, abs=0.02)


def test_fourier_derivatives_match_finite_differences():
    p = ReferenceParams(period=0.8, scale=1.3, offset=-0.1)
    for t in (0.0, 0.17, 0.55):
        h = 1e-5
        r0, rd, rdd = fourier(p, t)
        rp, rm = fourier(p, t + h)[0], fourier(p, t - h)[0]
        assert rd == pytest.approx((rp - rm) / (2 * h), rel=1e-7)
        assert rdd == pytest.approx((rp - 2 * r0 + rm) / (h * h), rel=1e-4)
    assert fourier(p, 0.0)[0] == pytest.approx(-0.1 + 1.3 * math.radians(15.39888 + 22.20865 - 2.66477
                                                                         - 1.15822 + 0.26384), rel=1e-12)


def test_table_spline_interpolates_and_is_smooth():
    ts = [0.1 * i for i in range(30)]
    ys = [math.sin(2 * t) for t in ts]
    tb = Table(ts, ys)
    for t, y in zip(ts, ys):
        assert tb(t)[0] == pytest.approx(y, abs=1e-12)
    y, yd, ydd = tb(1.23)
    assert y == pytest.approx(math.sin(2.46), abs=1e-4)
    assert yd == pytest.approx(2 * math.cos(2.46), abs=2e-3)
    assert ydd == pytest.approx(-4 * math.sin(2.46), abs=5e-2)
    # r'' continuous across a knot
    assert tb(1.0 - 1e-9)[2] == pytest.approx(tb(1.0 + 1e-9)[2], abs=1e-6)
    hold = Table(ts, ys, extrapolation="hold")
    assert hold(-5.0) == (ys[0], 0.0, 0.0) and hold(99.0) == (ys[-1], 0.0, 0.0)


def test_table_from_csv_and_its_errors(tmp_path):
    f = tmp_path / "gait.csv"
    f.write_text("time,angle\n# comment\n0,0.1\n0.5,0.3\n1.0,0.2\n")
    assert Table.from_csv(str(f))(0.5)[0] == pytest.approx(0.3, rel=1e-12)
    f.write_text("time,angle\n0,0.1\n0.5,0.3\n0.5,0.2\n")
    with pytest.raises(ParameterError, match="strictly increasing, row 3"):
        Table.from_csv(str(f))
    f.write_text("0,0.1\n0.5,abc\n")
    with pytest.raises(ParameterError, match=":2: not numbers"):
        Table.from_csv(str(f))
    with pytest.raises(ParameterError, match="cannot be read"):
        Table.from_csv(str(tmp_path / "missing.csv"))


@pytest.mark.parametrize("times, values, text", [
    ([0.0, 1.0], [1.0], "2 times but 1 values"),
    ([0.0], [1.0], "at least 2 rows, got 1"),
    ([0.0, float("nan")], [1.0, 2.0], "row 2 is not finite"),
    ([0.0, 1.0], [1.0, float("inf")], "row 2 is not finite"),
    ([0.0, 1.0, 0.5], [1.0, 2.0, 3.0], "strictly increasing, row 3 has 0.5 after 1.0"),
])
def test_table_rejects_bad_rows(times, values, text):
    with pytest.raises(ParameterError, match=text):
        Table(times, values)


def test_two_point_table_is_linear():
    tb = Table([0.0, 2.0], [1.0, 3.0])
    assert tb(0.5) == (pytest.approx(1.5, rel=1e-15), pytest.approx(1.0, rel=1e-15), 0.0)


# ----------------------------------------------------------------------------- extrapolation

def test_table_extrapolation_error_hold_periodic():
    ts, ys = [0.5, 1.0, 1.5, 2.5], [0.1, 0.4, 0.2, 0.3]
    err = Table(ts, ys)                       # the default refuses times outside
    assert err.extrapolation == "error"
    with pytest.raises(ParameterError, match=r"t = 2\.75 s is outside the reference table's time range "
                                             r"\[0\.5, 2\.5\] s \(set extrapolation"):
        err(2.75)
    with pytest.raises(ParameterError, match="outside"):
        err.jerk(0.4)
    hold = Table(ts, ys, extrapolation="hold")
    assert hold(2.5) == (0.3, 0.0, 0.0) and hold(-1.0) == (0.1, 0.0, 0.0) and hold.jerk(3.0) == 0.0
    per = Table(ts, ys, extrapolation="periodic")
    for t in (0.8, 1.25, 2.1):               # the table repeats with period t_N - t_0 = 2 s
        for k in (1, 3, -2):
            assert per(t + 2.0 * k) == pytest.approx(err(t), rel=1e-12, abs=1e-15)
            assert per.jerk(t + 2.0 * k) == pytest.approx(err.jerk(t), rel=1e-12, abs=1e-15)
    with pytest.raises(ParameterError, match="`extrapolation` must be one of error, hold, periodic"):
        Table(ts, ys, extrapolation="wrap")


def test_gait_source_checks_the_experiment_against_its_table(tmp_path):
    from legsea_core.params import ReferenceParams
    from legsea_core.reference import TableSource, check_experiment, source
    f = tmp_path / "gait.csv"
    f.write_text("time,angle\n0,0\n1,0.5\n2,0\n")
    fn = source(ReferenceParams(), TableSource(table_file=str(f)))
    check_experiment(fn, 0.0, 2.0)            # inside: fine
    check_experiment(fn, 0.0, None)           # no stop time given: checked when stepping
    with pytest.raises(ParameterError, match=r"t = 3\.0 s is outside"):
        check_experiment(fn, 0.0, 3.0)
    with pytest.raises(ParameterError, match=r"t = -1\.0 s is outside"):
        check_experiment(fn, -1.0, 1.0)
    for mode in ("hold", "periodic"):
        check_experiment(source(ReferenceParams(), TableSource(table_file=str(f), extrapolation=mode)), 0.0, 9.0)
    check_experiment(source(ReferenceParams(), TableSource()), 0.0, 1e6)   # the Fourier fit has no end
    with pytest.raises(ParameterError, match="`extrapolation` must be one of"):
        TableSource(table_file=str(f), extrapolation="")


def test_a_binary_gait_table_is_one_error_naming_the_file(tmp_path):
    from legsea_core.errors import ParameterError
    from legsea_core.reference import Table
    p = tmp_path / "gait.csv"
    p.write_bytes(b"time,angle\n0,0.1\n\xff\xfe\x00\x01binary\n")
    with pytest.raises(ParameterError, match=r"reference file '.*gait\.csv' is not a text CSV of time \[s\], "
                                             r"angle \[rad\] \(byte \d+ is not UTF-8\)"):
        Table.from_csv(str(p))
