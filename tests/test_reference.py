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
    assert tb(-5.0) == (ys[0], 0.0, 0.0) and tb(99.0) == (ys[-1], 0.0, 0.0)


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
