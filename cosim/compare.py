"""Compare CSV results with a tube (csv-compare / funnel style), on numpy and pandas.

Generic analysis (layer 4): it reads result files and knows nothing of the master or of SEAs.
The tube's algorithm is in :mod:`cosim.compare_tube` (and docs/compare.md).

The comparison's parts, one concept a module (this one re-exports their public names):
:mod:`cosim.compare_read` (reading result files), :mod:`cosim.compare_tube` (the tube, a
signal's and a frame's comparison, :class:`Tolerance`, :class:`CompareError`),
:mod:`cosim.compare_report` (the table, the report folder, the plots); here the entry point
:func:`compare_files`, :func:`nominals_from_fmus` (FMUs' nominals as floors) and
:func:`benchmark`.
"""
from __future__ import annotations

import json
import os
from typing import Dict, Mapping, Optional

import numpy as np

from .compare_read import read_result
from .compare_report import check_report_dir, failing_span, format_table, write_report
from .compare_tube import (CompareError, Comparison, SignalResult, Tolerance, compare_frames, compare_signal,
                           compare_strings, envelope, tube_size)
# the parts' private names too, importable from here too (code that imported them from here)
from .compare_read import _LIBCOSIM_STAMP, _checked, _rename, _typed_columns  # noqa: F401
from .compare_report import _esc, _plot_signal, _sidecar_units, _write_report_files  # noqa: F401
from .compare_tube import _interp, _interp_at, _interp_index, _RangeExtremum, _tolerance_for  # noqa: F401

__all__ = ["CompareError", "Tolerance", "read_result", "compare_strings", "tube_size", "envelope", "SignalResult",
           "Comparison", "compare_signal", "compare_frames", "compare_files", "nominals_from_fmus", "format_table",
           "check_report_dir", "write_report", "failing_span", "benchmark"]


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
