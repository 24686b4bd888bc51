"""What a sweep keeps in its folder: ``done.jsonl`` (every finished row, appended at once, so
that the same command into the same folder resumes), the table (``runs.parquet``,
``runs.csv``: one row per case in design order), and ``study.json``, which says which study the
folder holds (a folder holding another study is refused; the same design resumes).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence

from cosim.util import require

from .sweep_cases import Case
from .sweep_design import SweepError

TIMING_COLUMNS = ("wall_time", "task_time", "worker")
STUDY_FILE = "study.json"
# the files a study writes into its folder (a folder with none of them is free)
STUDY_FILES = ("done.jsonl", "runs.csv", "runs.parquet", "sweep.json", "summary.md", STUDY_FILE)


def _read_done(path: Path) -> Dict[str, Dict[str, Any]]:
    done: Dict[str, Dict[str, Any]] = {}
    if not path.is_file():
        return done
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue                                  # a line cut by an interrupt
        if isinstance(row, dict) and "key" in row:
            done[row["key"]] = row
    return done


def _flat(case: Case, row: Mapping[str, Any], seed: Optional[int]) -> Dict[str, Any]:
    out: Dict[str, Any] = {"index": case.index, "key": case.key}
    out.update(case.params)
    out["status"] = row["status"]
    out["message"] = row["message"]
    out.update(row.get("metrics", {}))
    for k in ("steps", "t_last", "wall_time", "task_time", "worker"):
        out[k] = row.get(k)
    out["seed"] = seed if seed is not None else -1
    return out


def table_of(cases: Sequence[Case], rows: Mapping[str, Mapping[str, Any]], seed: Optional[int],
             metric_order: Sequence[str] = ()):
    pd = require("pandas", "a sweep's table")
    recs = [_flat(c, rows[c.key], seed) for c in cases if c.key in rows]
    df = pd.DataFrame.from_records(recs)
    if not len(df):
        return df
    params = list(dict.fromkeys(k for c in cases for k in c.params))
    metrics = list(dict.fromkeys([m for m in metric_order if m in df.columns] +
                                 [k for r in rows.values() for k in r.get("metrics", {}) if k in df.columns]))
    head = ["index", "key"] + params + ["status", "message"]
    tail = ["steps", "t_last", "wall_time", "task_time", "worker", "seed"]
    rest = [c for c in df.columns if c not in head + tail + metrics]
    df = df[head + metrics + rest + tail]
    for m in metrics:
        df[m] = df[m].astype(float)
    return df.reset_index(drop=True)


def write_table(df, out: Path) -> None:
    require("pyarrow", "a sweep's runs.parquet")
    out.mkdir(parents=True, exist_ok=True)
    df.to_parquet(out / "runs.parquet", index=False)
    df.to_csv(out / "runs.csv", index=False)


def metric_order(metrics: Sequence[str]) -> List[str]:
    return [m for m in metrics if m != "walking"]


def _normal(x):
    """``x`` as JSON gives it back (tuples as lists, keys as strings): comparable with a file."""
    return json.loads(json.dumps(x, sort_keys=True, default=str))


def claim_folder(out: Path, kind: str, design: Mapping[str, Any]) -> None:
    """Make sure ``out`` holds no study other than ``design`` (a JSON-able description of what
    the runs are: system, grids, draws, fixed values, settings, metrics), then say in
    ``out/study.json`` that it holds this one. The same design resumes; another is refused
    (exit 2) naming the first difference. A folder written before study.json existed is
    compared through its sweep.json (the design is in it too)."""
    mine = _normal({"kind": kind, "design": design})
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {str(out)!r} exists and is not a folder (the results are a folder: "
                         "runs.parquet, summary.md, ...)")
    marker = out / STUDY_FILE
    theirs = None
    try:
        if marker.is_file():
            theirs = json.loads(marker.read_text())
        elif (out / "sweep.json").is_file():
            meta = json.loads((out / "sweep.json").read_text())
            theirs = {"kind": kind, "design": {k: meta.get(k) for k in design}}
    except (OSError, ValueError) as exc:
        raise SweepError(f"--out {str(out)!r}: cannot read which study it holds ({exc}); "
                         "choose another folder or remove it") from None
    if theirs is None and out.is_dir() and any((out / f).exists() for f in STUDY_FILES):
        theirs = {"kind": "unknown", "design": {}}
    if theirs is not None and _normal(theirs) != mine:
        diff = _first_difference(mine, _normal(theirs))
        raise SweepError(f"--out {str(out)!r} holds another study ({diff}); the same command "
                         "resumes it: choose another folder (--out) or remove that one")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:      # a parent that is a file, no permission, a read-only disk
        raise SweepError(f"--out {str(out)!r}: cannot create the folder ({exc.strerror or exc})") from None
    if not marker.is_file():
        tmp = out / f".{STUDY_FILE}.tmp"
        tmp.write_text(json.dumps(mine, indent=2, sort_keys=True) + "\n")
        tmp.replace(marker)


def _first_difference(mine: Mapping[str, Any], theirs: Mapping[str, Any]) -> str:
    if mine.get("kind") != theirs.get("kind"):
        return f"written by {theirs.get('kind')}, not {mine.get('kind')}"
    a, b = mine.get("design", {}), theirs.get("design", {})
    for k in sorted(set(a) | set(b)):
        if a.get(k) != b.get(k):
            return f"{k}: {json.dumps(b.get(k))} there, {json.dumps(a.get(k))} here"
    return "a different design"
