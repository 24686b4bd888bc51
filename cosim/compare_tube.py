"""The tube and the comparison of signals (csv-compare / funnel style), on numpy.

Generic analysis (layer 4): it reads result files and knows nothing of the
master or of SEAs. Algorithm (docs/compare.md), for reference samples
(t_k, r_k) with piecewise-linear interpolant r(t), duplicate times marking
events:

- dt = max(atol_t, rtol_t (t_N - t_0))
- dy = max(atol_y, rtol_y max(r_max - r_min, |r_min|, nominal))
- U(t) = max r(s) over s in [t - dt, t + dt] n [t_0, t_N], plus dy; L(t) the min, minus dy
- error at a test sample: max(0, y - U(t)) + max(0, L(t) - y)

A signal passes when every test sample in the overlap of the two time
ranges has zero error. A missing signal, a NaN, or a test that does not
cover the reference's time range fails, with the reason. Defaults are those
of csv-compare 2.1.1: relative tolerance 0.002 in time and value, floor
(nominal) 0.001. The envelope is exact for the piecewise-linear reference:
the extremum over a window is at its ends or at a knot inside, found with a
sparse table in O(1) per sample, all vectorised.
"""
from __future__ import annotations

import fnmatch
import math
from dataclasses import asdict, dataclass, field
from typing import Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from .errors import CosimError


class CompareError(CosimError):
    """A file cannot be read as claimed, or the comparison cannot be made."""


@dataclass(frozen=True)
class Tolerance:
    rtol_t: float = 0.002
    atol_t: float = 0.0
    rtol_y: float = 0.002
    atol_y: float = 0.0
    nominal: float = 0.001

    def __post_init__(self):
        for k, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise CompareError(f"tolerance `{k}` must be a non-negative number, got {v!r}")

    def widened(self, factor: float) -> "Tolerance":
        return Tolerance(self.rtol_t * factor, self.atol_t * factor, self.rtol_y * factor,
                         self.atol_y * factor, self.nominal * factor)


# ------------------------------------------------------------------------------ the tube

def tube_size(t_ref: np.ndarray, y_ref: np.ndarray, tol: Tolerance) -> Tuple[float, float]:
    dt = max(tol.atol_t, tol.rtol_t * float(t_ref[-1] - t_ref[0]))
    rmin, rmax = float(np.min(y_ref)), float(np.max(y_ref))
    dy = max(tol.atol_y, tol.rtol_y * max(rmax - rmin, abs(rmin), tol.nominal))
    return dt, dy


class _RangeExtremum:
    """O(1) max/min of y[i0:i1] (sparse table), vectorised over many (i0, i1)."""

    def __init__(self, y: np.ndarray):
        n = len(y)
        levels = max(1, int(math.floor(math.log2(n))) + 1) if n else 1
        self.mx = np.full((levels, n), -np.inf)
        self.mn = np.full((levels, n), np.inf)
        self.mx[0], self.mn[0] = y, y
        k = 1
        for j in range(1, levels):
            self.mx[j, :n - 2 * k + 1] = np.maximum(self.mx[j - 1, :n - 2 * k + 1], self.mx[j - 1, k:n - k + 1])
            self.mn[j, :n - 2 * k + 1] = np.minimum(self.mn[j - 1, :n - 2 * k + 1], self.mn[j - 1, k:n - k + 1])
            k *= 2

    def query(self, i0: np.ndarray, i1: np.ndarray):
        length = i1 - i0
        ok = length > 0
        j = np.zeros_like(length)
        j[ok] = np.floor(np.log2(length[ok])).astype(length.dtype)
        a = np.where(ok, i0, 0)
        b = np.where(ok, i1 - (1 << j), 0)
        mx = np.where(ok, np.maximum(self.mx[j, a], self.mx[j, b]), -np.inf)
        mn = np.where(ok, np.minimum(self.mn[j, a], self.mn[j, b]), np.inf)
        return mx, mn


def _interp(t_ref, y_ref, t, side):
    """Piecewise-linear r(t); at a duplicate time (event) take the left or right value."""
    return _interp_at(t_ref, y_ref, t, _interp_index(t_ref, t, side))


def _interp_index(t_ref, t, side):
    i = np.searchsorted(t_ref, t, side="right" if side == "right" else "left")
    return np.clip(i, 1, len(t_ref) - 1)


def _interp_at(t_ref, y_ref, t, i):
    t0, t1 = t_ref[i - 1], t_ref[i]
    y0, y1 = y_ref[i - 1], y_ref[i]
    w = np.where(t1 > t0, (t - t0) / np.where(t1 > t0, t1 - t0, 1.0), 1.0)
    return y0 + np.clip(w, 0.0, 1.0) * (y1 - y0)


def envelope(t_ref: np.ndarray, y_ref: np.ndarray, t: np.ndarray, dt: float, dy: float,
             index_cache: Optional[dict] = None):
    """Lower and upper tube limits L(t), U(t) at times ``t``.

    ``index_cache``: a dict shared by calls with the same ``t_ref`` and ``t`` (the signals of one
    comparison): the time indices of the tube, which depend on the times and ``dt`` only, are
    then found once, not per signal."""
    t_ref = np.asarray(t_ref, dtype=float)
    y_ref = np.asarray(y_ref, dtype=float)
    t = np.asarray(t, dtype=float)
    if len(t_ref) == 1:
        return np.full_like(t, y_ref[0] - dy), np.full_like(t, y_ref[0] + dy)
    idx = index_cache.get(dt) if index_cache is not None else None
    if idx is None:
        a = np.clip(t - dt, t_ref[0], t_ref[-1])
        b = np.clip(t + dt, t_ref[0], t_ref[-1])
        idx = (a, b, _interp_index(t_ref, a, "left"), _interp_index(t_ref, b, "right"),
               np.searchsorted(t_ref, a, side="left"), np.searchsorted(t_ref, b, side="right"))
        if index_cache is not None:
            index_cache[dt] = idx
    a, b, ia, ib, i0, i1 = idx
    ra = _interp_at(t_ref, y_ref, a, ia)
    rb = _interp_at(t_ref, y_ref, b, ib)
    kmax, kmin = _RangeExtremum(y_ref).query(i0, i1)
    upper = np.maximum(np.maximum(ra, rb), kmax) + dy
    lower = np.minimum(np.minimum(ra, rb), kmin) - dy
    return lower, upper


# ------------------------------------------------------------------------------ results

@dataclass
class SignalResult:
    name: str
    passed: bool
    reason: str = ""
    violations: int = 0
    samples: int = 0
    fraction_outside: float = 0.0
    max_error: float = 0.0
    max_error_time: Optional[float] = None
    integrated_error: float = 0.0
    delta_t: float = 0.0
    delta_y: float = 0.0
    tolerance: Dict[str, float] = field(default_factory=dict)
    # arrays for reports (not in the JSON summary)
    time: Optional[np.ndarray] = field(default=None, repr=False)
    test: Optional[np.ndarray] = field(default=None, repr=False)
    reference: Optional[np.ndarray] = field(default=None, repr=False)
    lower: Optional[np.ndarray] = field(default=None, repr=False)
    upper: Optional[np.ndarray] = field(default=None, repr=False)
    error: Optional[np.ndarray] = field(default=None, repr=False)

    def summary(self) -> Dict[str, object]:
        d = {k: v for k, v in asdict(self).items()
             if k not in ("time", "test", "reference", "lower", "upper", "error")}
        d["verdict"] = "pass" if self.passed else "fail"
        return d


@dataclass
class Comparison:
    test_path: str
    reference_path: str
    signals: List[SignalResult]
    window: Tuple[Optional[float], Optional[float]] = (None, None)

    @property
    def passed(self) -> bool:
        return all(s.passed for s in self.signals)

    @property
    def failed(self) -> List[SignalResult]:
        return [s for s in self.signals if not s.passed]

    def summary(self) -> Dict[str, object]:
        return {"test": self.test_path, "reference": self.reference_path,
                "window": list(self.window), "passed": self.passed,
                "signals": [s.summary() for s in self.signals]}


def compare_strings(name: str, t_test, y_test, t_ref, y_ref, tol: Tolerance = Tolerance(),
                    window: Tuple[Optional[float], Optional[float]] = (None, None)) -> SignalResult:
    """A String (or Binary) signal: every test sample in the reference's time range must equal
    a reference value held within dt of its time (the value before the window included)."""
    t_test, t_ref = np.asarray(t_test, dtype=float), np.asarray(t_ref, dtype=float)
    y_test, y_ref = np.asarray(y_test, dtype=object), np.asarray(y_ref, dtype=object)
    res = SignalResult(name=name, passed=False, tolerance=asdict(tol))
    lo = -np.inf if window[0] is None else window[0]
    hi = np.inf if window[1] is None else window[1]
    m = (t_test >= max(lo, t_ref[0])) & (t_test <= min(hi, t_ref[-1]))
    t, y = t_test[m], y_test[m]
    if len(t) == 0:
        res.reason = "no samples in the time window"
        return res
    dt = max(tol.atol_t, tol.rtol_t * float(t_ref[-1] - t_ref[0]))
    res.delta_t, res.samples = dt, int(len(t))
    i0 = np.maximum(np.searchsorted(t_ref, t - dt, "left") - 1, 0)
    i1 = np.searchsorted(t_ref, t + dt, "right")
    bad = [k for k in range(len(t)) if str(y[k]) not in {str(v) for v in y_ref[i0[k]:i1[k]]}]
    res.violations = len(bad)
    res.fraction_outside = len(bad) / len(t)
    res.passed = not bad
    if bad:
        k = bad[0]
        res.max_error_time = float(t[k])
        res.max_error = 1.0
        res.reason = (f"{len(bad)} sample(s) differ, the first at t={float(t[k])!r}: "
                      f"{str(y[k])!r}, the reference has {str(y_ref[min(i0[k] + 1, len(y_ref) - 1)])!r}")
    return res


def compare_signal(name: str, t_test, y_test, t_ref, y_ref, tol: Tolerance = Tolerance(),
                   window: Tuple[Optional[float], Optional[float]] = (None, None),
                   keep_arrays: bool = False, index_cache: Optional[dict] = None) -> SignalResult:
    t_test = np.asarray(t_test, dtype=float)
    y_test = np.asarray(y_test, dtype=float)
    t_ref = np.asarray(t_ref, dtype=float)
    y_ref = np.asarray(y_ref, dtype=float)
    res = SignalResult(name=name, passed=False, tolerance=asdict(tol))
    lo_w, hi_w = window
    if lo_w is not None or hi_w is not None:
        lo = -np.inf if lo_w is None else lo_w
        hi = np.inf if hi_w is None else hi_w
        m = (t_ref >= lo) & (t_ref <= hi)
        t_ref, y_ref = t_ref[m], y_ref[m]
        m = (t_test >= lo) & (t_test <= hi)
        t_test, y_test = t_test[m], y_test[m]
    if len(t_ref) == 0 or len(t_test) == 0:
        res.reason = "no samples in the time window"
        return res
    if not np.all(np.isfinite(y_ref)):
        k = int(np.argmax(~np.isfinite(y_ref)))
        res.reason = f"the reference has a non-finite value at t={float(t_ref[k])!r}"
        return res
    dt, dy = tube_size(t_ref, y_ref, tol)
    res.delta_t, res.delta_y = dt, dy
    if t_test[0] > t_ref[0] + dt or t_test[-1] < t_ref[-1] - dt:
        res.reason = (f"the test covers [{float(t_test[0])!r}, {float(t_test[-1])!r}] but the "
                      f"reference spans [{float(t_ref[0])!r}, {float(t_ref[-1])!r}]")
        return res
    m = (t_test >= t_ref[0]) & (t_test <= t_ref[-1])
    t, y = t_test[m], y_test[m]
    res.samples = int(len(t))
    if not np.all(np.isfinite(y)):
        k = int(np.argmax(~np.isfinite(y)))
        res.reason = f"the test has a non-finite value at t={float(t[k])!r}"
        res.max_error_time = float(t[k])
        res.max_error = math.inf
        res.violations = int(np.sum(~np.isfinite(y)))
        return res
    lower, upper = envelope(t_ref, y_ref, t, dt, dy, index_cache)
    err = np.maximum(0.0, y - upper) + np.maximum(0.0, lower - y)
    res.violations = int(np.count_nonzero(err > 0))
    res.fraction_outside = res.violations / len(t) if len(t) else 0.0
    k = int(np.argmax(err)) if len(err) else 0
    res.max_error = float(err[k]) if len(err) else 0.0
    res.max_error_time = float(t[k]) if res.violations else None
    res.integrated_error = float(np.sum(0.5 * (err[1:] + err[:-1]) * np.diff(t))) if len(t) > 1 else 0.0
    res.passed = res.violations == 0
    if not res.passed:
        res.reason = (f"{res.violations} sample(s) outside the tube, the worst by {res.max_error:.3g} "
                      f"at t={float(t[k])!r}")
    if keep_arrays:
        res.time, res.test, res.lower, res.upper, res.error = t, y, lower, upper, err
        res.reference = _interp(t_ref, y_ref, t, "left")
    return res


def _tolerance_for(name: str, default: Tolerance, per_signal: Sequence[Tuple[str, Tolerance]]) -> Tolerance:
    tol = default
    for pattern, t in per_signal:       # the last matching pattern wins
        if fnmatch.fnmatchcase(name, pattern):
            tol = t
    return tol


def compare_frames(test, ref, *, tolerance: Tolerance = Tolerance(),
                   per_signal: Sequence[Tuple[str, Tolerance]] = (),
                   signals: Optional[Iterable[str]] = None,
                   window: Tuple[Optional[float], Optional[float]] = (None, None),
                   nominals: Optional[Mapping[str, float]] = None,
                   keep_arrays: bool = False, test_path: str = "test",
                   reference_path: str = "reference") -> Comparison:
    """Compare every reference signal (or those matching ``signals`` globs) with the test."""
    ref_cols = [c for c in ref.columns if c != "time"]
    if signals:
        pats = list(signals)
        ref_cols = [c for c in ref_cols if any(fnmatch.fnmatchcase(c, p) for p in pats)]
        if not ref_cols:
            raise CompareError(f"no reference signal matches {', '.join(pats)}")
    common = [c for c in ref_cols if c in test.columns]
    if not common:
        raise CompareError(f"{test_path} and {reference_path} have no signal in common "
                           f"(reference has {', '.join(ref_cols[:5])}...)")
    t_test = test["time"].to_numpy(dtype=float)
    t_ref = ref["time"].to_numpy(dtype=float)
    out = []
    cache: dict = {}      # the tube's time indices, found once for all signals (same times)
    for name in ref_cols:
        tol = _tolerance_for(name, tolerance, per_signal)
        if nominals and name in nominals:
            tol = Tolerance(tol.rtol_t, tol.atol_t, tol.rtol_y, tol.atol_y, max(tol.nominal, abs(nominals[name])))
        if name not in test.columns:
            out.append(SignalResult(name=name, passed=False, reason="missing in the test result",
                                    tolerance=asdict(tol)))
            continue
        strings = set(ref.attrs.get("strings", ())) | set(test.attrs.get("strings", ()))
        if name in strings:
            out.append(compare_strings(name, t_test, test[name].astype(str).to_numpy(), t_ref,
                                       ref[name].astype(str).to_numpy(), tol, window))
            continue
        out.append(compare_signal(name, t_test, test[name].to_numpy(dtype=float), t_ref,
                                  ref[name].to_numpy(dtype=float), tol, window, keep_arrays, cache))
    return Comparison(test_path, reference_path, out, window)
