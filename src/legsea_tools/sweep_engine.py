"""The engine of a sweep: each case runs in a worker process of a Dask cluster
(:mod:`legsea_tools.sweep_cluster`), in its own FMU instances, one run at a time per process;
a run that fails (an FMU error, divergence, a bad value) is a row with status ``failed`` and
the message; every finished row goes to ``DIR/done.jsonl`` at once, so the same cases into
the same folder skip what is done (:mod:`legsea_tools.sweep_tables`).
"""
from __future__ import annotations

import copy
import json
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Sequence

from cosim.util import sha256_file

from .sweep_cases import Case
from .sweep_cluster import Cluster, quiet_dask_teardown
from .sweep_design import SweepError, check_workers
from .sweep_metrics import compute_metrics
from .sweep_tables import _read_done, metric_order, table_of, write_table


@dataclass
class RunOutput:
    status: str
    message: str
    df: Any                          # pandas DataFrame (rows so far) or None
    steps: int
    wall_time: float
    # metrics the runner computed itself (merged into the row with the requested ones)
    metrics: Optional[Dict[str, float]] = None
    # small JSON-able results that are not table columns (e.g. per-cycle arrays): kept in
    # DIR/done.jsonl with the row (so a resumed sweep has them) and in SweepResult.extras
    extra: Optional[Dict[str, Any]] = None


class FmuRunner:
    """Runs a case's system through ``cosim.simulate`` in the worker process.

    ``systems`` maps a name to a loaded SystemSpec (its FMU sources are paths
    that the workers see: a shared or identical path). With ``upload``, the
    client sends the FMU bytes instead (``blobs``) and the worker writes them
    into its local directory, once per FMU, and points the spec at them.
    """

    kind = "fmu"

    def __init__(self, systems: Mapping[str, Any], allow_unconnected: bool = False):
        self.systems = dict(systems)
        self.allow_unconnected = allow_unconnected

    def __call__(self, case: Case, blobs: Optional[Mapping[str, bytes]] = None,
                 names: Optional[Mapping[str, str]] = None) -> RunOutput:
        import cosim
        spec = self.systems[case.system]
        if blobs:
            spec = _localize(spec, blobs, names or {})
        s = case.settings
        r = cosim.simulate(spec, start=s.get("start"), stop=s.get("stop"), step=s.get("step"),
                           algorithm=s.get("algorithm"), output_interval=s.get("output_interval"),
                           overrides=case.overrides, allow_unconnected=self.allow_unconnected)
        df = r.df if r.rows else None
        status, message = ("ok", "") if r.ok else ("failed", r.message)
        return RunOutput(status, message, df, r.steps, r.wall_time)


class FunctionRunner:
    """Runs a case through a plain (picklable, top-level) function ``fn(case) -> RunOutput``."""

    kind = "function"

    def __init__(self, fn: Callable[[Case], RunOutput], label: str):
        self.fn = fn
        self.label = label

    def __call__(self, case: Case, blobs=None, names=None) -> RunOutput:
        return self.fn(case)


def _local_dir() -> str:
    try:
        from distributed import get_worker
        return get_worker().local_directory
    except (ImportError, ValueError):
        return tempfile.gettempdir()


def _localize(spec, blobs: Mapping[str, bytes], names: Mapping[str, str]):
    """A copy of ``spec`` whose FMU sources are the uploaded bytes, written once per worker.

    ``names`` maps the client's source path to the sha256 under which its bytes were sent.
    """
    spec = copy.deepcopy(spec)
    folder = os.path.join(_local_dir(), "cosim-sweep-fmus")
    os.makedirs(folder, exist_ok=True)
    for c in spec.components:
        sha = names.get(c.source)
        if sha is None or sha not in blobs:
            continue
        path = os.path.join(folder, f"{sha}.fmu")
        if not os.path.isfile(path):
            tmp = f"{path}.{os.getpid()}.part"
            with open(tmp, "wb") as f:
                f.write(blobs[sha])
            os.replace(tmp, path)
        c.source = path
    return spec


def run_case(runner, case: Case, metrics: Sequence[str], transient: float, series: bool,
             blobs: Optional[Mapping[str, bytes]] = None, upload_names: Optional[Mapping[str, str]] = None
             ) -> Dict[str, Any]:
    """The task a worker runs: one case -> one table row (never raises for a failing run)."""
    import io
    t0 = time.perf_counter()
    run_dir = tempfile.mkdtemp(prefix="cosim-sweep-run-", dir=_local_dir())
    saved = tempfile.tempdir
    tempfile.tempdir = run_dir          # the FMUs of this run are unzipped here, removed below
    out: Dict[str, Any] = {}
    try:
        try:
            ro = runner(case, blobs, upload_names)
        except Exception as exc:  # noqa: BLE001 - a bad case is a row, not a crash of the sweep
            ro = RunOutput("failed", f"{type(exc).__name__}: {exc}", None, 0, 0.0)
        row: Dict[str, Any] = {"status": ro.status, "message": ro.message, "steps": int(ro.steps),
                               "t_last": math.nan, "wall_time": float(ro.wall_time)}
        mvals: Dict[str, float] = {}
        if ro.df is not None and len(ro.df):
            row["t_last"] = float(ro.df["time"].iloc[-1])
            if ro.status == "ok":
                import numpy as np
                vals = ro.df.drop(columns=["time"]).to_numpy(dtype=float)
                if not np.all(np.isfinite(vals)):
                    bad = ~np.all(np.isfinite(vals), axis=1)
                    row["status"] = "failed"
                    row["message"] = (f"diverged: non-finite values from t="
                                      f"{float(ro.df['time'].to_numpy()[bad][0])!r}")
                try:
                    mvals = compute_metrics(ro.df, metrics, transient)
                except Exception as exc:  # noqa: BLE001
                    row["status"] = "failed"
                    row["message"] = f"metrics: {type(exc).__name__}: {exc}"
            if series:
                buf = io.BytesIO()
                ro.df.to_parquet(buf, index=False)
                out["series"] = buf.getvalue()
        if ro.metrics:
            mvals.update({k: float(v) for k, v in ro.metrics.items()})
        if ro.extra is not None:
            row["extra"] = ro.extra
        row["metrics"] = mvals
        try:
            from distributed import get_worker
            row["worker"] = get_worker().address
        except (ImportError, ValueError):
            row["worker"] = f"pid {os.getpid()}"
        row["task_time"] = time.perf_counter() - t0
        out["row"] = row
        return out
    finally:
        tempfile.tempdir = saved
        shutil.rmtree(run_dir, ignore_errors=True)


# ----------------------------------------------------------------------------- the sweep

@dataclass
class SweepResult:
    table: Any                       # pandas DataFrame, one row per case, in design order
    out: Optional[Path]
    ran: int                         # cases run now (not resumed)
    skipped: int                     # cases found done in DIR
    wall_time: float                 # seconds the cluster was busy with this call
    info: Dict[str, Any] = field(default_factory=dict)
    extras: Dict[str, Any] = field(default_factory=dict)   # case key -> RunOutput.extra

    @property
    def failed(self) -> int:
        return int((self.table["status"] != "ok").sum()) if len(self.table) else 0


def run_sweep(cases: Sequence[Case], runner, *, metrics: Sequence[str] = ("walking",),
              transient: float = 2.0, out: Optional[os.PathLike] = None, workers: Optional[int] = None,
              scheduler: Optional[str] = None, cluster: Optional[Cluster] = None, series: bool = False,
              upload: bool = False, seed: Optional[int] = None, verbose: bool = False,
              retry_failed: bool = False, progress: bool = True, info: Optional[Dict[str, Any]] = None,
              log=None) -> SweepResult:
    """Run ``cases`` on a Dask cluster (the given one, or one made and closed here).

    Rows already in ``out/done.jsonl`` (same key) are not run again. Writes
    ``runs.parquet``, ``runs.csv`` and ``sweep.json`` into ``out`` (if given);
    returns the table in design order. Interrupted (Ctrl-C): the rows done so
    far are written, then KeyboardInterrupt is raised again.
    """
    log = log or (lambda m: print(m, file=sys.stderr))
    outp = Path(out) if out is not None else None
    if cluster is None and not scheduler:
        check_workers(workers)                      # refused here; the Cluster warns

    done: Dict[str, Dict[str, Any]] = {}
    if outp is not None:
        done = _read_done(outp / "done.jsonl")     # the folder is made once the runs start
        if retry_failed:
            done = {k: v for k, v in done.items() if v.get("status") == "ok"}
    keys = [c.key for c in cases]
    if len(set(keys)) != len(keys):
        raise SweepError("two cases of the design are identical (same parameters and settings)")
    todo = [c for c in cases if c.key not in done]
    rows = {c.key: done[c.key] for c in cases if c.key in done}
    skipped = len(cases) - len(todo)
    if skipped:
        log(f"sweep: {skipped} of {len(cases)} runs already done in {outp}, skipped")
    t_busy = 0.0
    own = None
    meta = dict(info or {})
    if todo:
        own = None if cluster is not None else Cluster(workers, scheduler, log=log)
        cl = cluster or own
        meta["workers"] = cl.n_workers
        try:
            t_busy = _run_todo(cl.client, todo, runner, rows, outp, metrics, transient, series, upload,
                               _Progress(len(todo), enabled=progress, log=log), verbose)
        except KeyboardInterrupt:
            # the cluster is torn down with runs in flight: the pending gathers' "Stream is closed"
            # tracebacks, logged by Dask's and tornado's IO loop, are not the user's business
            quiet_dask_teardown()
            if outp is not None:
                # the table of what done.jsonl holds: a row that arrived as the interrupt came is
                # in both or in neither, so a resume runs exactly what the table lacks
                on_disk = _read_done(outp / "done.jsonl")
                write_table(table_of(cases, {c.key: on_disk[c.key] for c in cases if c.key in on_disk},
                                     seed, metric_order(metrics)), outp)
            raise
        finally:
            if own is not None:
                own.close()
    table = table_of(cases, rows, seed, metric_order(metrics))
    res = SweepResult(table, outp, len(todo), skipped, t_busy, meta,
                      {k: r["extra"] for k, r in rows.items() if r.get("extra") is not None})
    if outp is not None:
        write_table(table, outp)
        meta.update(runs=len(cases), ran=len(todo), skipped=skipped, failed=res.failed,
                    busy_s=round(t_busy, 3), seed=seed, metrics=list(metrics), transient=transient)
        (outp / "sweep.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
    return res


def _upload(client, runner):
    """The FMU files of ``runner``'s systems sent to every worker once: (futures by sha256,
    sha256 by source path)."""
    names, data = {}, {}
    for spec in runner.systems.values():
        for c in spec.components:
            sha = sha256_file(c.source).hexdigest()
            names[c.source] = sha
            if sha not in data:
                data[sha] = Path(c.source).read_bytes()
    return client.scatter(data, broadcast=True), names


def _failed_row(fut, res) -> Dict[str, Any]:
    """The row of a task that raised (a bug in a runner) or whose worker died twice."""
    if not isinstance(res, BaseException):
        res = fut.exception()
    kind = type(res).__name__
    msg = (f"worker process died running this case, retried once, died again ({kind}: {res})"
           if kind == "KilledWorker" else f"task error: {kind}: {res}")
    return {"status": "failed", "message": msg, "steps": 0, "t_last": math.nan,
            "wall_time": math.nan, "task_time": math.nan, "worker": "", "metrics": {}}


def _run_todo(client, todo, runner, rows, outp, metrics, transient, series, upload, bar, verbose) -> float:
    """Submit every case of ``todo``, put each finished row in ``rows`` and ``done.jsonl`` as it
    comes; the seconds the cluster was busy."""
    from distributed import as_completed
    if outp is not None:
        outp.mkdir(parents=True, exist_ok=True)
    jsonl = open(outp / "done.jsonl", "a") if outp is not None else None
    try:
        blob_futs, names = _upload(client, runner) if upload and isinstance(runner, FmuRunner) else (None, None)
        t0 = time.perf_counter()
        fut_case = {client.submit(run_case, runner, c, list(metrics), transient, series, blob_futs, names,
                                  key=f"cosim-run-{c.key}", pure=False): c for c in todo}
        for fut, res in as_completed(list(fut_case), with_results=True, raise_errors=False):
            c = fut_case.pop(fut)
            if fut.status == "error" or isinstance(res, BaseException):
                row = _failed_row(fut, res)
            else:
                row = res["row"]
                if series and "series" in res and outp is not None:
                    (outp / "series").mkdir(exist_ok=True)
                    (outp / "series" / f"{c.key}.parquet").write_bytes(res["series"])
            row = {"key": c.key, **row}
            rows[c.key] = row
            if jsonl is not None:
                jsonl.write(json.dumps(row) + "\n")
                jsonl.flush()
            bar.update(c, row, verbose)
        return time.perf_counter() - t0
    finally:
        bar.close()
        if jsonl is not None:
            jsonl.close()


class _Progress:
    """tqdm bar with ETA on a terminal; otherwise a line every ~10 %."""

    def __init__(self, total: int, enabled: bool, log):
        self.total, self.n, self.log = total, 0, log
        self.t0 = time.perf_counter()
        self.bar = None
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        if enabled and self.tty:
            try:
                from tqdm import tqdm
            except ImportError:                     # the [sweep] extra brings it; lines otherwise
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(total=total, unit="run", file=sys.stderr, dynamic_ncols=True)
        self.last = -1

    def update(self, case: Case, row: Mapping[str, Any], verbose: bool) -> None:
        self.n += 1
        if verbose:
            params = " ".join(f"{k}={_fmt(v)}" for k, v in case.params.items())
            ms = row.get("metrics", {})
            first = next(((k, v) for k, v in ms.items() if k == "max_abs_e1_after"), None) or \
                next(((k, v) for k, v in ms.items() if k not in ("t_end", "transient_s")), None)
            line = (f"[{self.n}/{self.total}] {row['status']:<6} #{case.index} {params}"
                    + (f"  {first[0]}={first[1]:.4g}" if first else "")
                    + (f"  {row['wall_time']:.2f} s" if isinstance(row.get('wall_time'), float)
                       and math.isfinite(row['wall_time']) else "")
                    + (f"  ({row['message']})" if row["status"] != "ok" else ""))
            if self.bar is not None:
                self.bar.write(line, file=sys.stderr)
            else:
                self.log(line)
        if self.bar is not None:
            self.bar.update(1)
        elif self.enabled and not verbose:
            dec = (10 * self.n) // max(1, self.total)
            if dec != self.last:
                self.last = dec
                el = time.perf_counter() - self.t0
                eta = el / self.n * (self.total - self.n)
                self.log(f"  {self.n}/{self.total} runs ({100 * self.n // self.total} %), "
                         f"{el:.0f} s elapsed, ETA {eta:.0f} s")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _fmt(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)
