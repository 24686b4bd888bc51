"""Compare CSV results with a tube (csv-compare / funnel style), on numpy and pandas.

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
import json
import math
import os
import re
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


# ------------------------------------------------------------------------------ reading

_LIBCOSIM_STAMP = re.compile(r"_\d{8}_\d{6}_\d+$")


def read_result(path: str, mapping: Optional[Mapping[str, str]] = None):
    """Read a result into a pandas DataFrame with a first column ``time``.

    Accepted: FMPy-style CSV (``"time","a.b",...``), csv-compare's ``;``-separated
    files, a libcosim per-instance CSV (``Time,StepCount,name [..],...``; columns
    become ``instance.name`` with the instance from the file name), or a folder of
    libcosim files (merged on time). ``mapping`` renames columns {old: new}.
    """
    import pandas as pd
    if os.path.isdir(path):
        files = sorted(f for f in os.listdir(path) if f.endswith(".csv"))
        if not files:
            raise CompareError(f"{path}: folder has no .csv files")
        frames = [read_result(os.path.join(path, f)) for f in files]
        df = frames[0]
        for other in frames[1:]:
            if len(other) != len(df) or not np.allclose(other["time"].to_numpy(), df["time"].to_numpy(),
                                                        rtol=0, atol=1e-9):
                raise CompareError(f"{path}: the files do not share one time column")
            df = pd.concat([df, other.drop(columns=["time"])], axis=1)
        return _rename(df, mapping, path)
    if not os.path.exists(path):
        raise CompareError(f"{path}: no such file")
    if not os.path.isfile(path):
        import stat
        if stat.S_ISFIFO(os.stat(path).st_mode):
            raise CompareError(f"{path}: a pipe, not a file; expected a CSV or Parquet file")
        with open(path, "rb") as f:       # a device: /dev/null reads nothing
            if not f.read(1):
                raise CompareError(f"{path}: empty file, expected a CSV with a header row")
        raise CompareError(f"{path}: not a regular file (a device); expected a CSV or Parquet file")
    with open(path, "rb") as f:
        magic = f.read(4)
    if magic == b"PAR1":      # Parquet (cosim run --out x.parquet)
        try:
            import pyarrow.parquet as pq
            df = pq.read_table(path).to_pandas()
        except Exception as exc:  # noqa: BLE001 - pyarrow's errors name the problem
            raise CompareError(f"{path}: not a readable Parquet file: {exc}") from None
        return _checked(df, path, mapping)
    try:
        with open(path, "r", newline="") as f:
            first = f.readline()
    except UnicodeDecodeError as exc:
        raise CompareError(f"{path}: not a text CSV (byte {exc.start} is not UTF-8) nor a Parquet file") from None
    if not first.strip():
        raise CompareError(f"{path}: empty file, expected a CSV with a header row")
    head = first.strip()
    try:
        if head.startswith("Time,StepCount"):
            df = pd.read_csv(path)
            inst = _LIBCOSIM_STAMP.sub("", os.path.splitext(os.path.basename(path))[0])
            cols = {"Time": "time"}
            for c in df.columns[2:]:
                cols[c] = f"{inst}.{c.split(' [')[0].strip()}"
            df = df.rename(columns=cols).drop(columns=["StepCount"])
            # libcosim logs String variables too (parameters such as modes): not signals
            df = df[[c for c in df.columns if pd.api.types.is_numeric_dtype(df[c])]]
        else:
            sep = ";" if head.count(";") > head.count(",") else ","
            df = pd.read_csv(path, sep=sep)
    except UnicodeDecodeError as exc:       # past the header
        raise CompareError(f"{path}: not a text CSV (byte {exc.start} after the header is not UTF-8)") from None
    except (ValueError, pd.errors.ParserError) as exc:
        raise CompareError(f"{path}: not a readable CSV: {exc}") from None
    return _checked(df, path, mapping)


def _checked(df, path, mapping):
    """``df`` with its first column named ``time``, numeric, time finite and not decreasing."""
    import pandas as pd
    df.columns = [str(c).strip() for c in df.columns]
    first_col = df.columns[0]
    if first_col.lower() != "time":
        raise CompareError(f"{path}: the first column is {first_col!r}, expected 'time'")
    df = df.rename(columns={first_col: "time"})
    df = _typed_columns(df)
    bad = [c for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])
           and c not in df.attrs.get("strings", ())]
    if bad:
        raise CompareError(f"{path}: non-numeric column(s) {', '.join(bad[:5])}")
    t = df["time"].to_numpy(dtype=float)
    if len(t) < 1 or not np.all(np.isfinite(t)):
        raise CompareError(f"{path}: the time column is empty or not finite")
    if np.any(np.diff(t) < 0):
        i = int(np.argmax(np.diff(t) < 0)) + 1
        raise CompareError(f"{path}: time decreases at row {i + 2} ({t[i - 1]!r} -> {t[i]!r})")
    return _rename(df, mapping, path)


def _typed_columns(df):
    """Columns of other FMI types as FMPy (and fmusim) write them: Booleans
    (``True``/``False``, ``true``/``false``) become 1.0/0.0; an array column (its values
    separated by spaces, ``"1 2 3"``) becomes ``name[1]``, ``name[2]``, ... (1-based, as
    FMI indexes arrays); a column none of whose values is a number is a String (or hex
    Binary) signal, compared for equality (:func:`compare_strings`), listed in
    ``df.attrs["strings"]``. A column mixing numbers and text is left to be refused."""
    import pandas as pd
    strings = []
    out = {}
    for c in df.columns:
        col = df[c]
        if pd.api.types.is_bool_dtype(col):
            out[c] = col.astype(float)
            continue
        if pd.api.types.is_numeric_dtype(col) or c == "time":
            out[c] = col
            continue
        if len(col) and isinstance(col.iloc[0], (list, tuple, np.ndarray)):   # a Parquet list column
            arr = np.array([np.asarray(v, dtype=float) for v in col])
            if arr.ndim == 2:
                for i in range(arr.shape[1]):
                    out[f"{c}[{i + 1}]"] = arr[:, i]
                continue
        text = col.astype(str).str.strip()
        low = text.str.lower()
        if len(low) and low.isin(["true", "false"]).all():
            out[c] = (low == "true").astype(float)
            continue
        parts = text.str.split()
        n = parts.map(len)
        if len(n) and n.min() == n.max() and n.iloc[0] > 1:
            try:
                arr = np.array([[float(v) for v in p] for p in parts])
            except ValueError:
                arr = None
            if arr is not None:
                for i in range(arr.shape[1]):
                    out[f"{c}[{i + 1}]"] = arr[:, i]
                continue
        if not pd.to_numeric(text, errors="coerce").notna().any():
            out[c] = text
            strings.append(c)
            continue
        out[c] = col
    res = pd.DataFrame(out, index=df.index)
    res.attrs["strings"] = strings
    return res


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


def _rename(df, mapping, path):
    if not mapping:
        return df
    mapping = dict(mapping)
    for k, v in list(mapping.items()):    # an array column maps its elements k[i] -> v[i]
        if k not in df.columns:
            elems = [c for c in df.columns if c.startswith(k + "[") and c.endswith("]")]
            if elems:
                del mapping[k]
                mapping.update({c: v + c[len(k):] for c in elems})
    missing = [k for k in mapping if k not in df.columns]
    if missing:
        raise CompareError(f"{path}: --map names column(s) not in the file: {', '.join(missing)}")
    strings = [mapping.get(c, c) for c in df.attrs.get("strings", ())]
    df = df.rename(columns=dict(mapping))
    df.attrs["strings"] = strings
    return df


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


def compare_files(test_path: str, reference_path: str, *, mapping: Optional[Mapping[str, str]] = None,
                  **kw) -> Comparison:
    """Read both files (see :func:`read_result`) and compare them; ``mapping`` renames test columns."""
    test = read_result(test_path, mapping)
    ref = read_result(reference_path)
    return compare_frames(test, ref, test_path=test_path, reference_path=reference_path, **kw)


def nominals_from_fmus(sidecar_json: str) -> Dict[str, float]:
    """``nominal`` attributes of the FMUs named in a run's JSON sidecar, as {instance.var: nominal}."""
    from fmpy import read_model_description
    what = f"--nominals-from {sidecar_json!r}"
    if not os.path.isfile(sidecar_json):
        raise CompareError(f"{what}: no such file" if not os.path.exists(sidecar_json)
                           else f"{what}: not a file")
    try:
        with open(sidecar_json, "rb") as f:
            side = json.loads(f.read().decode("utf-8"))
    except (ValueError, OSError) as exc:
        raise CompareError(f"{what}: not a JSON sidecar of `cosim run`: {' '.join(str(exc).split())}") from None
    comps = side.get("components") if isinstance(side, dict) else None
    if not isinstance(comps, dict):
        got = type(side).__name__ if not isinstance(side, dict) else "an object without \"components\""
        raise CompareError(f"{what}: expected the JSON sidecar of a `cosim run` (an object with "
                           f"\"components\"), got {got}")
    out = {}
    for inst, info in comps.items():
        try:
            md = read_model_description(info["source"])
        except Exception:
            continue
        for v in md.modelVariables:
            if getattr(v, "nominal", None) is not None:
                out[f"{inst}.{v.name}"] = float(v.nominal)
    return out


# ------------------------------------------------------------------------------ reports

def format_table(c: Comparison) -> str:
    rows = [("signal", "verdict", "violations", "outside", "max error", "at t")]
    for s in c.signals:
        rows.append((s.name, "pass" if s.passed else "FAIL", str(s.violations),
                     f"{100 * s.fraction_outside:.2f} %", f"{s.max_error:.3g}",
                     "" if s.max_error_time is None else f"{s.max_error_time:.6g}"))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(r[i].ljust(widths[i]) for i in range(len(r))) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    for s in c.signals:
        if not s.passed and s.reason:
            lines.append(f"{s.name}: {s.reason}")
    n_fail = len(c.failed)
    lines.append(f"{len(c.signals) - n_fail} of {len(c.signals)} signals pass")
    return "\n".join(lines)


def check_report_dir(outdir: str, inputs: Sequence[str] = ()) -> None:
    """A report folder is a new name, an empty folder or an earlier report (it has index.html
    and summary.json): anything else (a file, a device such as /dev/full, a folder of other
    files) is refused before the comparison, CompareError. ``inputs`` (the compared files,
    the nominals' sidecar) must not lie in it: the report replaces the folder whole."""
    what = f"--report {outdir!r}"
    if not str(outdir).strip():
        raise CompareError("--report: the folder name is empty")
    top = os.path.realpath(outdir)
    for f in inputs:
        if f and os.path.commonpath([top, os.path.realpath(f)]) == top:
            raise CompareError(f"{what} holds {f!r}, an input of the comparison; the report replaces "
                               "the folder whole: give another folder")
    if os.path.lexists(outdir) and not os.path.isdir(outdir):
        raise CompareError(f"{what} exists and is not a folder; give a new folder name")
    if os.path.isdir(outdir):
        names = set(os.listdir(outdir))
        if names and not {"index.html", "summary.json"} <= names:
            raise CompareError(f"{what} is a folder that is not an earlier report (no index.html and "
                               "summary.json); give a new or empty folder, the report replaces it whole")
    parent = os.path.dirname(os.path.abspath(outdir))
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent) or not os.access(parent, os.W_OK | os.X_OK):
        raise CompareError(f"{what}: cannot write in {parent!r}")


def write_report(c: Comparison, outdir: str, failed_only: bool = False, plots: bool = True) -> str:
    """JSON summary, a CSV per signal, PNG plots and an HTML index; returns the index path.

    Written whole into a temporary folder next to ``outdir``, which then takes its place
    (an earlier report there is moved aside first and deleted after): an interrupt or a
    write error leaves the earlier report, or nothing, never half a report (issue 19)."""
    import shutil
    import uuid
    check_report_dir(outdir)
    outdir = os.path.abspath(outdir)
    parent, name = os.path.dirname(outdir), os.path.basename(outdir)
    os.makedirs(parent, exist_ok=True)
    tag = uuid.uuid4().hex[:12]
    tmp = os.path.join(parent, f".{name}.{tag}.tmp")
    old = os.path.join(parent, f".{name}.{tag}.old")
    try:
        os.mkdir(tmp)
        _write_report_files(c, tmp, failed_only, plots)
        if os.path.isdir(outdir):
            os.rename(outdir, old)
        os.rename(tmp, outdir)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if os.path.isdir(old) and not os.path.exists(outdir):
            os.rename(old, outdir)
        raise CompareError(f"--report {outdir!r}: cannot write the report: {exc.strerror or exc}; "
                           "nothing of it is left") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    shutil.rmtree(old, ignore_errors=True)
    return os.path.join(outdir, "index.html")


def _write_report_files(c: Comparison, outdir: str, failed_only: bool, plots: bool) -> str:
    with open(os.path.join(outdir, "summary.json"), "w") as f:
        json.dump(c.summary(), f, indent=2, default=float)
        f.write("\n")
    chosen = [s for s in c.signals if (not failed_only or not s.passed)]
    units = {**_sidecar_units(c.reference_path), **_sidecar_units(c.test_path)}
    entries = []
    for s in chosen:
        safe = re.sub(r"[^A-Za-z0-9_.-]", "_", s.name)
        files = {}
        if s.time is not None:
            csv_path = os.path.join(outdir, f"{safe}.csv")
            with open(csv_path, "w") as f:
                f.write("time,reference,test,lower,upper,error\n")
                for row in zip(s.time, s.reference, s.test, s.lower, s.upper, s.error):
                    f.write(",".join(map(repr, map(float, row))) + "\n")
            files["csv"] = os.path.basename(csv_path)
            if plots:
                files["png"] = _plot_signal(s, os.path.join(outdir, f"{safe}.png"), units.get(s.name, ""))
        entries.append((s, files))
    index = os.path.join(outdir, "index.html")
    with open(index, "w") as f:
        f.write("<!DOCTYPE html><html><head><meta charset='utf-8'><title>cosim compare</title>"
                "<style>body{font-family:sans-serif}td,th{padding:2px 8px}.fail{color:#b00}</style>"
                "</head><body>")
        f.write(f"<h1>{'PASS' if c.passed else 'FAIL'}: {_esc(c.test_path)} vs {_esc(c.reference_path)}</h1>")
        f.write("<p><a href='summary.json'>summary.json</a></p><table><tr><th>signal</th><th>verdict</th>"
                "<th>violations</th><th>outside</th><th>max error</th><th>at t</th><th>files</th></tr>")
        for s, files in entries:
            cls = "" if s.passed else " class='fail'"
            links = " ".join(f"<a href='{_esc(v)}'>{k}</a>" for k, v in files.items())
            f.write(f"<tr{cls}><td>{_esc(s.name)}</td><td>{'pass' if s.passed else 'FAIL'}</td>"
                    f"<td>{s.violations}</td><td>{100 * s.fraction_outside:.2f} %</td>"
                    f"<td>{s.max_error:.3g}</td><td>{'' if s.max_error_time is None else f'{s.max_error_time:.6g}'}</td>"
                    f"<td>{links}</td></tr>")
            if s.reason and not s.passed:
                f.write(f"<tr{cls}><td colspan='7'>{_esc(s.reason)}</td></tr>")
        f.write("</table>")
        for s, files in entries:
            if "png" in files:
                f.write(f"<h2>{_esc(s.name)}</h2><img src='{_esc(files['png'])}' width='800'>")
        f.write("</body></html>\n")
    return index


def _esc(text: str) -> str:
    return (str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace("'", "&#39;"))


def _sidecar_units(path: str) -> Dict[str, str]:
    """Units of a result's columns from its JSON sidecar (``columns``, as cosim run writes it),
    or {} (no sidecar, another tool's file)."""
    root, ext = os.path.splitext(str(path))
    # cosim.results.sidecar_path: x.csv -> x.json, x.parquet -> x.parquet.json (before issue 19: x.json)
    names = [root + ".json"] if ext.lower() == ".csv" else [str(path) + ".json", root + ".json"]
    side = next((n for n in names if os.path.isfile(n)), "")
    try:
        with open(side) as f:
            cols = json.load(f).get("columns") or {}
        return {k: str(v.get("unit") or "") for k, v in cols.items() if isinstance(v, dict)}
    except (OSError, ValueError, AttributeError):
        return {}


def failing_span(s: SignalResult, pad: float = 0.25) -> Optional[Tuple[float, float]]:
    """The time span holding every sample outside the tube, padded by ``pad`` of its length
    (at least 5 samples' spacing), or None (the signal passed)."""
    if s.error is None or not np.any(s.error > 0):
        return None
    tb = s.time[s.error > 0]
    dt = float(np.median(np.diff(s.time))) if s.time.size > 1 else 0.0
    width = max(float(tb[-1] - tb[0]), 10 * dt)
    extra = max(pad * width, 5 * dt)
    return (max(float(s.time[0]), float(tb[0]) - extra), min(float(s.time[-1]), float(tb[-1]) + extra))


def _plot_signal(s: SignalResult, path: str, unit: str = "") -> str:
    """Reference, tube and test over the whole span; for a failing signal whose failures fill
    less than half of it, a second row zoomed on them; the distance outside the tube below."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    span = failing_span(s)
    zoom = span is not None and (span[1] - span[0]) < 0.5 * (float(s.time[-1]) - float(s.time[0]))
    rows = 3 if zoom else 2
    fig, axes = plt.subplots(rows, 1, figsize=(9.5, 2.6 * rows + 0.6),
                             gridspec_kw={"height_ratios": [3, 3, 1.5][:rows - 1] + [1.5]})
    ylab = f"{s.name} [{unit}]" if unit else s.name
    views = [(axes[0], None)] + ([(axes[1], span)] if zoom else [])
    bad = s.error > 0
    for ax, window in views:
        m = (np.ones(s.time.size, bool) if window is None
             else (s.time >= window[0]) & (s.time <= window[1]))
        ax.fill_between(s.time[m], s.lower[m], s.upper[m], color="C0", alpha=0.2, label="tube")
        ax.plot(s.time[m], s.reference[m], color="C0", lw=1, label="reference")
        ax.plot(s.time[m], s.test[m], color="C1", lw=1, ls="--", label="test")
        if np.any(bad & m):
            ax.plot(s.time[bad & m], s.test[bad & m], "rx", ms=4, label="outside the tube")
        ax.set_ylabel(ylab)
        if window is not None:
            ax.set_title(f"zoom on the failures: {window[0]:.6g} .. {window[1]:.6g} s", fontsize="medium")
            axes[0].axvspan(window[0], window[1], color="r", alpha=0.08, lw=0)
    axes[0].set_title(f"{s.name}: {'pass' if s.passed else 'FAIL'}"
                      + ("" if s.passed else f" ({s.violations} sample(s) outside the tube)"))
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")
    axes[-1].plot(s.time, s.error, color="C3")
    axes[-1].set(xlabel="time [s]", ylabel=f"outside the tube{f' [{unit}]' if unit else ''}")
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return os.path.basename(path)


def benchmark(rows: int = 100_000, signals: int = 20, repeats: int = 5, folder: Optional[str] = None) -> int:
    """Time reading and comparing two ``rows`` x ``signals`` CSV files; prints, asserts nothing."""
    import statistics
    import tempfile
    import time as _time
    if folder is None:                 # its own temporary folder, removed afterwards (80 MB of CSV)
        with tempfile.TemporaryDirectory(prefix="cosim_bench_compare_") as tmp:
            return benchmark(rows, signals, repeats, tmp)
    import pandas as pd
    t = np.linspace(0.0, 100.0, rows)
    rng = np.random.default_rng(1)
    ref = {"time": t}
    test = {"time": t}
    for i in range(signals):
        y = np.sin((i + 1) * 0.37 * t) + 0.1 * i
        ref[f"inst.s{i}"] = y
        test[f"inst.s{i}"] = y + 1e-4 * rng.standard_normal(rows)
    ref_path, test_path = os.path.join(folder, "ref.csv"), os.path.join(folder, "test.csv")
    pd.DataFrame(ref).to_csv(ref_path, index=False)
    pd.DataFrame(test).to_csv(test_path, index=False)
    total, tube = [], []
    for _ in range(repeats):
        t0 = _time.perf_counter()
        a, b = read_result(test_path), read_result(ref_path)
        t1 = _time.perf_counter()
        c = compare_frames(a, b)
        t2 = _time.perf_counter()
        total.append(t2 - t0)
        tube.append(t2 - t1)
    mt = statistics.median(total)
    la = os.getloadavg()
    print(f"compare: {rows} rows x {signals} signals, {repeats} repeats (median; min-max); "
          f"{os.cpu_count()} cores, load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")
    print(f"  read both files + compare: {mt:.3f} s ({min(total):.3f}-{max(total):.3f})")
    print(f"  compare only (tube):       {statistics.median(tube):.3f} s "
          f"({min(tube):.3f}-{max(tube):.3f}); {sum(s.passed for s in c.signals)} of {signals} pass")
    # the verdict from the spread: met when even the slowest repeat is under the target,
    # missed when even the fastest is not, else the median decides and the spread is named
    lo, hi = min(total), max(total)
    verdict = ("met" if hi < 2.0 else "missed" if lo >= 2.0 else
               f"{'met' if mt < 2.0 else 'missed'} by the median only (the spread {lo:.3f}-{hi:.3f} s "
               "straddles the target: machine load)")
    print(f"  target < 2 s (read both files + compare): {verdict}")
    return 0
