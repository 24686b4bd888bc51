"""Reports of a :class:`cosim.compare_tube.Comparison`: the text table (:func:`format_table`),
the report folder (:func:`check_report_dir`, :func:`write_report`: summary.json, a CSV and a
PNG per signal, index.html, written whole into a temporary folder that then takes the
report's place), the plots (reference, tube, test, a zoom on the failures, the distance
outside the tube) with units from the results' sidecars."""
from __future__ import annotations

import json
import os
import re
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from .compare_tube import CompareError, Comparison, SignalResult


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
    write error leaves the earlier report, or nothing, never half a report."""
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
    # cosim.results.sidecar_path: x.csv -> x.json, x.parquet -> x.parquet.json (older versions: x.json)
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
