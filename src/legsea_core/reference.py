"""Gait reference r(t), r'(t), r''(t) for the hip angle (Section 4, docs/model.md).

Two sources:
- :func:`fourier`: the four-harmonic fit of normative hip flexion
  (``shared/data/hip_flexion_normative.csv``), periodic with period T;
- :class:`Table`: a user's recorded gait (time [s], angle [rad]) through a
  natural cubic spline (C2, so r'' is continuous); outside the table's time
  range it follows ``extrapolation``: ``error`` (default: a time outside is an
  error), ``hold`` (the end values, zero rate) or ``periodic`` (the table
  repeats with period t_N - t_0; r' and r'' jump at the seam unless the table
  is itself periodic).
"""
from __future__ import annotations

import bisect
import csv
import math
from dataclasses import dataclass, field
from typing import List, Optional, Sequence, Tuple

from .errors import ParameterError
from .params import ReferenceParams, _Validated, _meta

TWO_PI = 2.0 * math.pi
EXTRAPOLATIONS = ("error", "hold", "periodic")
DEG = math.pi / 180.0


def fourier(p: ReferenceParams, t: float) -> Tuple[float, float, float]:
    """(r, r', r'') in rad, rad/s, rad/s^2 from the Fourier fit."""
    w = TWO_PI / p.period
    th, thd, thdd = p.c0, 0.0, 0.0
    c1, s1 = math.cos(w * t), math.sin(w * t)
    cs, sn = 1.0, 0.0
    for n, (a, b) in enumerate(zip(p.a, p.b), start=1):
        cs, sn = cs * c1 - sn * s1, sn * c1 + cs * s1      # cos(n w t), sin(n w t) by angle addition
        wn = n * w
        th += a * cs + b * sn
        thd += wn * (-a * sn + b * cs)
        thdd += -wn * wn * (a * cs + b * sn)
    k = p.scale * DEG
    return p.offset + k * th, k * thd, k * thdd


def fourier_jerk(p: ReferenceParams, t: float) -> Tuple[float, float, float, float]:
    """(r, r', r'', r_dddot) from the Fourier fit; the first three are :func:`fourier`'s, bit for bit.

    r_dddot feeds the tracking mode's command prefilter (legsea_core.prefilter).
    """
    r, rd, rdd = fourier(p, t)
    w = TWO_PI / p.period
    c1, s1 = math.cos(w * t), math.sin(w * t)
    cs, sn = 1.0, 0.0
    thddd = 0.0
    for n, (a, b) in enumerate(zip(p.a, p.b), start=1):
        cs, sn = cs * c1 - sn * s1, sn * c1 + cs * s1
        wn = n * w
        thddd += wn * wn * wn * (a * sn - b * cs)
    return r, rd, rdd, p.scale * DEG * thddd


class Table:
    """Natural cubic spline through (t_i, y_i); strictly increasing times."""

    def __init__(self, times: Sequence[float], values: Sequence[float], source: str = "table",
                 extrapolation: str = "error"):
        if extrapolation not in EXTRAPOLATIONS:
            raise ParameterError(f"`extrapolation` must be one of {', '.join(EXTRAPOLATIONS)}, "
                                 f"got {extrapolation!r}")
        self.source = source
        self.extrapolation = extrapolation
        if len(times) != len(values):
            raise ParameterError(f"{source}: {len(times)} times but {len(values)} values")
        if len(times) < 2:
            raise ParameterError(f"{source}: a reference table needs at least 2 rows, got {len(times)}")
        for i in range(len(times)):
            if not (math.isfinite(times[i]) and math.isfinite(values[i])):
                raise ParameterError(f"{source}: row {i + 1} is not finite ({times[i]!r}, {values[i]!r})")
            if i and not times[i] > times[i - 1]:
                raise ParameterError(
                    f"{source}: time must be strictly increasing, row {i + 1} has "
                    f"{times[i]!r} after {times[i - 1]!r}")
        self.t = [float(v) for v in times]
        self.y = [float(v) for v in values]
        self.m = _natural_spline_second_derivatives(self.t, self.y)

    def _inside(self, t: float) -> float:
        """``t`` mapped into the table's range by the extrapolation rule."""
        t0, t1 = self.t[0], self.t[-1]
        if t0 <= t <= t1 or self.extrapolation == "hold":
            return t
        if self.extrapolation == "periodic":
            return t0 + (t - t0) % (t1 - t0)
        raise ParameterError(
            f"{self.source}: t = {t!r} s is outside the reference table's time range [{t0!r}, {t1!r}] s "
            "(set extrapolation = 'periodic' or 'hold' to go beyond it)")

    def __call__(self, t: float) -> Tuple[float, float, float]:
        ts, ys, ms = self.t, self.y, self.m
        t = self._inside(t)
        if t <= ts[0]:
            return ys[0], 0.0, 0.0
        if t >= ts[-1]:
            return ys[-1], 0.0, 0.0
        i = bisect.bisect_right(ts, t) - 1
        h = ts[i + 1] - ts[i]
        a = (ts[i + 1] - t) / h
        b = (t - ts[i]) / h
        y = a * ys[i] + b * ys[i + 1] + ((a ** 3 - a) * ms[i] + (b ** 3 - b) * ms[i + 1]) * h * h / 6.0
        yd = (ys[i + 1] - ys[i]) / h + (-(3 * a * a - 1) * ms[i] + (3 * b * b - 1) * ms[i + 1]) * h / 6.0
        ydd = a * ms[i] + b * ms[i + 1]
        return y, yd, ydd

    def jerk(self, t: float) -> float:
        """r_dddot of the spline: piecewise constant (m_i+1 - m_i)/h_i; 0 outside the table."""
        ts, ms = self.t, self.m
        t = self._inside(t)
        if t <= ts[0] or t >= ts[-1]:
            return 0.0
        i = bisect.bisect_right(ts, t) - 1
        return (ms[i + 1] - ms[i]) / (ts[i + 1] - ts[i])

    @classmethod
    def from_csv(cls, path: str, extrapolation: str = "error") -> "Table":
        """Read ``time,angle`` rows (s, rad); a header row and ``#`` comments are allowed."""
        times: List[float] = []
        values: List[float] = []
        try:
            with open(path, newline="") as f:
                for lineno, row in enumerate(csv.reader(f), start=1):
                    if not row or row[0].lstrip().startswith("#"):
                        continue
                    if len(row) < 2:
                        raise ParameterError(f"{path}:{lineno}: expected 2 columns (time, angle), got {row!r}")
                    try:
                        t, y = float(row[0]), float(row[1])
                    except ValueError:
                        if not times:  # header
                            continue
                        raise ParameterError(f"{path}:{lineno}: not numbers: {row[:2]!r}") from None
                    times.append(t)
                    values.append(y)
        except OSError as exc:
            raise ParameterError(f"reference file {path!r} cannot be read: {exc.strerror}") from None
        except UnicodeDecodeError as exc:
            raise ParameterError(f"reference file {path!r} is not a text CSV of time [s], angle [rad] "
                                 f"(byte {exc.start} is not UTF-8)") from None
        except csv.Error as exc:
            raise ParameterError(f"reference file {path!r} is not a CSV of time [s], angle [rad]: {exc}") from None
        return cls(times, values, source=path, extrapolation=extrapolation)


def _natural_spline_second_derivatives(t: Sequence[float], y: Sequence[float]) -> List[float]:
    """Second derivatives of the natural cubic spline (tridiagonal Thomas solve)."""
    n = len(t)
    m = [0.0] * n
    if n < 3:
        return m
    c = [0.0] * n
    d = [0.0] * n
    for i in range(1, n - 1):
        h0, h1 = t[i] - t[i - 1], t[i + 1] - t[i]
        diag = 2.0 * (h0 + h1)
        rhs = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0)
        denom = diag - h0 * c[i - 1]
        c[i] = h1 / denom
        d[i] = (rhs - h0 * d[i - 1]) / denom
    for i in range(n - 2, 0, -1):
        m[i] = d[i] - c[i] * m[i + 1]
    return m


@dataclass(frozen=True)
class TableSource(_Validated):
    """Where the GaitReference FMU takes its angle from: a CSV table, or the Fourier fit."""
    table_file: str = field(default="", metadata=_meta(
        "", "CSV of time [s], angle [rad] to use instead of the Fourier fit; empty -> Fourier fit"))
    extrapolation: str = field(default="error", metadata=_meta(
        "", "outside the table's time range: 'error' (refused), 'hold' (end values, zero rate) or "
        "'periodic' (the table repeats)"))

    def __post_init__(self):
        if self.extrapolation not in EXTRAPOLATIONS:
            raise ParameterError(f"`extrapolation` must be one of {', '.join(EXTRAPOLATIONS)}, "
                                 f"got {self.extrapolation!r}")


def source(p: ReferenceParams, src: TableSource):
    """t -> (r, r', r'', r_dddot): the table scaled and offset by ``p``, or the Fourier fit of ``p``.

    r_dddot feeds the controller's tracking mode (legsea_core.prefilter).
    """
    if src.table_file:
        table = Table.from_csv(src.table_file, extrapolation=src.extrapolation)

        def fn(t, _tb=table, _p=p):
            y, yd, ydd = _tb(t)
            return _p.offset + _p.scale * y, _p.scale * yd, _p.scale * ydd, _p.scale * _tb.jerk(t)
        fn.table = table
        return fn
    return lambda t, _p=p: fourier_jerk(_p, t)


def check_experiment(fn, start: float, stop: Optional[float]) -> None:
    """Refuse, before the run, an experiment that leaves a table with extrapolation 'error'."""
    table = getattr(fn, "table", None)
    if table is None or table.extrapolation != "error":
        return
    for t in (start,) + ((stop,) if stop is not None else ()):
        table._inside(t)
