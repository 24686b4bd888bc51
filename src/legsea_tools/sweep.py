"""Parameter sweeps and Monte Carlo studies of any SSP system on Dask (``cosim sweep``).

The engine (docs/studies.md):

- a *design* is a list of cases: the product of every ``--grid`` and, if
  ``--sample`` is given, ``--samples`` draws (random or Latin hypercube, from
  ``--seed``) at every grid point; ``--set`` values are fixed in every case.
  A name with a dot (``plant.D``) is an FMU parameter or input start value; a
  name without one is a run setting (``step``, ``stop``, ``start``,
  ``algorithm``, ``output_interval``);
- each case runs in a worker *process* of a Dask cluster (a ``LocalCluster``
  with one single-threaded worker process per core, or ``--scheduler``), in
  its own FMU instances, one run at a time per process (every FMI call of a
  pythonfmu FMU takes the GIL, so threads would only queue);
- a run that fails (an FMU error, divergence, a bad value) is a row with
  status ``failed`` and the message; a worker process that dies while running
  a case is replaced by its nanny and the case retried once, then recorded as
  ``failed`` (the scheduler's ``allowed-failures`` is set to 1);
- every finished row is appended to ``DIR/done.jsonl`` at once; a case is keyed
  by a hash of the system (the .ssd and FMU bytes), its settings, overrides and
  metrics, so the same command into the same folder skips what is done
  (after an interrupt too), and the same seed gives the same table;
- the table: ``DIR/runs.parquet`` and ``DIR/runs.csv``, plus ``sweep.json``,
  ``summary.md`` and PNGs (metric vs parameter, heat maps, histograms, scatter
  matrix).

Metrics (``--metrics``): ``walking`` = whatever ``legsea_tools.analysis.metrics``
returns (the default when the result has the walking columns), or generic
``FUNC:SIGNAL[-SIGNAL][@T0:T1]`` with FUNC one of :data:`FUNCS`, e.g.
``max_abs:plant.phi``, ``rms:controller.e1@2:`` (t >= 2 s),
``max_abs:plant.phi-controller.xm1@2:5``. Times are absolute simulation times.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import re
import shutil
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

from cosim.errors import ConfigError

SETTINGS = ("start", "stop", "step", "algorithm", "output_interval")
FUNCS = ("max_abs", "max", "min", "mean", "mean_abs", "rms", "std", "range", "final", "initial")
TIMING_COLUMNS = ("wall_time", "task_time", "worker")
FORMAT = 1          # bump when the meaning of a key or a row changes


class SweepError(ConfigError):
    """Bad sweep input (a grid, a distribution, a metric, an option); exit 2."""

    def __init__(self, message: str):
        super().__init__([message])


# ----------------------------------------------------------------------------- values

def _value(text: str):
    """A number if it parses as one, else the stripped string."""
    s = text.strip()
    try:
        v = float(s)
    except ValueError:
        return s
    return v


def _name_value(text: str, option: str) -> Tuple[str, str]:
    name, sep, rest = text.partition("=")
    name = name.strip()
    if not sep or not name or not rest.strip():
        raise SweepError(f"{option} {text!r}: expected NAME=VALUES")
    if "." not in name and name not in SETTINGS:
        raise SweepError(f"{option} {text!r}: {name!r} is neither INSTANCE.VARIABLE nor a run "
                         f"setting ({', '.join(SETTINGS)})")
    return name, rest.strip()


def parse_grid(text: str) -> Tuple[str, List[Any]]:
    """``NAME=START:STOP:COUNT[:log]`` (inclusive, evenly or log spaced) or ``NAME=V1,V2,...``."""
    name, spec = _name_value(text, "--grid")
    if ":" in spec and "," not in spec:
        parts = spec.split(":")
        log = len(parts) == 4 and parts[3].strip() == "log"
        if len(parts) not in (3, 4) or (len(parts) == 4 and not log):
            raise SweepError(f"--grid {text!r}: expected START:STOP:COUNT or START:STOP:COUNT:log")
        try:
            a, b = float(parts[0]), float(parts[1])
            n = int(parts[2])
        except ValueError:
            raise SweepError(f"--grid {text!r}: START and STOP must be numbers and COUNT an integer") from None
        if n < 1 or not (math.isfinite(a) and math.isfinite(b)):
            raise SweepError(f"--grid {text!r}: COUNT must be at least 1 and START, STOP finite")
        if log and not (a > 0 and b > 0):
            raise SweepError(f"--grid {text!r}: a log grid needs START and STOP > 0")
        if n == 1:
            return name, [a]
        if log:
            la, lb = math.log(a), math.log(b)
            vals = [math.exp(la + (lb - la) * i / (n - 1)) for i in range(n)]
            vals[0], vals[-1] = a, b
        else:
            vals = [a + (b - a) * i / (n - 1) for i in range(n)]
            vals[-1] = b
        return name, vals
    items = [s for s in (x.strip() for x in spec.split(",")) if s]
    if not items:
        raise SweepError(f"--grid {text!r}: no values")
    vals = [_value(s) for s in items]
    if any(isinstance(v, float) for v in vals) and not all(isinstance(v, float) for v in vals):
        vals = items                                    # mixed: all strings
    if len(set(map(repr, vals))) != len(vals):
        raise SweepError(f"--grid {text!r}: repeated values")
    return name, vals


@dataclass(frozen=True)
class Distribution:
    """A one-dimensional distribution sampled by its inverse CDF from u in (0, 1)."""
    kind: str
    args: Tuple[float, ...]

    KINDS = {"uniform": ("a", "b"), "normal": ("mu", "sd"), "loguniform": ("a", "b"),
             "lognormal": ("mu", "sigma"), "triangular": ("a", "c", "b")}

    def ppf(self, u: float) -> float:
        k, p = self.kind, self.args
        if k == "uniform":
            return p[0] + (p[1] - p[0]) * u
        if k == "normal":
            return statistics.NormalDist(p[0], p[1]).inv_cdf(u)
        if k == "loguniform":
            return math.exp(math.log(p[0]) + (math.log(p[1]) - math.log(p[0])) * u)
        if k == "lognormal":
            return math.exp(statistics.NormalDist(p[0], p[1]).inv_cdf(u))
        a, c, b = p                                     # triangular
        fc = (c - a) / (b - a)
        return a + math.sqrt(u * (b - a) * (c - a)) if u < fc else b - math.sqrt((1 - u) * (b - a) * (b - c))

    def __str__(self) -> str:
        return f"{self.kind}({', '.join(repr(a) for a in self.args)})"


def parse_sample(text: str) -> Tuple[str, Distribution]:
    """``NAME=normal(MU,SD)`` | ``uniform(A,B)`` | ``loguniform(A,B)`` | ``lognormal(MU,SIGMA)``
    | ``triangular(A,MODE,B)``."""
    name, spec = _name_value(text, "--sample")
    m = re.fullmatch(r"\s*([a-z]+)\s*\((.*)\)\s*", spec)
    kinds = ", ".join(f"{k}({','.join(v)})" for k, v in Distribution.KINDS.items())
    if not m or m.group(1) not in Distribution.KINDS:
        raise SweepError(f"--sample {text!r}: expected one of {kinds}")
    kind = m.group(1)
    try:
        args = tuple(float(x) for x in m.group(2).split(","))
    except ValueError:
        raise SweepError(f"--sample {text!r}: the arguments must be numbers") from None
    want = Distribution.KINDS[kind]
    if len(args) != len(want) or not all(math.isfinite(a) for a in args):
        raise SweepError(f"--sample {text!r}: {kind} takes {len(want)} finite numbers ({', '.join(want)})")
    if kind in ("uniform", "loguniform") and not args[1] > args[0]:
        raise SweepError(f"--sample {text!r}: needs B > A")
    if kind == "loguniform" and not args[0] > 0:
        raise SweepError(f"--sample {text!r}: loguniform needs A > 0")
    if kind in ("normal", "lognormal") and not args[1] > 0:
        raise SweepError(f"--sample {text!r}: the standard deviation must be positive")
    if kind == "triangular" and not (args[0] <= args[1] <= args[2] and args[2] > args[0]):
        raise SweepError(f"--sample {text!r}: needs A <= MODE <= B and B > A")
    return name, Distribution(kind, args)


def design(grids: Sequence[Tuple[str, List[Any]]] = (), samples: Sequence[Tuple[str, Distribution]] = (),
           n: int = 0, seed: int = 0, method: str = "random") -> List[Dict[str, Any]]:
    """The cases' swept values: product of the grids x (n draws if any samples).

    Draws: one uniform matrix U (n x len(samples)) from numpy's PCG64(seed),
    plain (``random``) or stratified per column (``lhs``: one draw in each of n
    equal strata, strata permuted independently per column), mapped through each
    distribution's inverse CDF. The same n draws are used at every grid point.
    """
    import numpy as np
    names = [g[0] for g in grids] + [s[0] for s in samples]
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:
        raise SweepError(f"{', '.join(dup)} given more than once (in --grid/--sample)")
    if method not in ("random", "lhs"):
        raise SweepError(f"--design must be 'random' or 'lhs', got {method!r}")
    draws: List[Dict[str, Any]] = [{}]
    if samples:
        if n < 1:
            raise SweepError(f"--samples must be at least 1 with --sample, got {n}")
        rng = np.random.Generator(np.random.PCG64(seed))
        d = len(samples)
        if method == "random":
            u = rng.random((n, d))
        else:
            u = np.empty((n, d))
            for j in range(d):
                u[:, j] = (rng.permutation(n) + rng.random(n)) / n
        u = np.clip(u, 1e-12, 1.0 - 1e-12)          # inv_cdf needs the open interval
        draws = [{name: float(dist.ppf(float(u[i, j]))) for j, (name, dist) in enumerate(samples)}
                 for i in range(n)]
    elif n:
        raise SweepError("--samples needs at least one --sample")
    out = []
    for combo in product(*[vals for _, vals in grids]):
        point = dict(zip([g[0] for g in grids], combo))
        for dr in draws:
            out.append({**point, **dr})
    return out


# ----------------------------------------------------------------------------- metrics

@dataclass(frozen=True)
class Metric:
    """``FUNC:SIGNAL[-SIGNAL][@T0:T1]`` (see the module docstring)."""
    text: str
    func: str
    signal: str
    minus: Optional[str]
    t0: Optional[float]
    t1: Optional[float]

    def signals(self) -> List[str]:
        return [self.signal] + ([self.minus] if self.minus else [])

    def compute(self, df) -> float:
        import numpy as np
        t = df["time"].to_numpy()
        v = df[self.signal].to_numpy(dtype=float)
        if self.minus:
            v = v - df[self.minus].to_numpy(dtype=float)
        sel = np.ones(t.shape, bool)
        if self.t0 is not None:
            sel &= t >= self.t0 - 1e-12
        if self.t1 is not None:
            sel &= t <= self.t1 + 1e-12
        v = v[sel]
        if not v.size:
            return math.nan
        f = self.func
        if f == "max_abs":
            return float(np.max(np.abs(v)))
        if f == "max":
            return float(np.max(v))
        if f == "min":
            return float(np.min(v))
        if f == "mean":
            return float(np.mean(v))
        if f == "mean_abs":
            return float(np.mean(np.abs(v)))
        if f == "rms":
            return float(np.sqrt(np.mean(v * v)))
        if f == "std":
            return float(np.std(v))
        if f == "range":
            return float(np.max(v) - np.min(v))
        if f == "final":
            return float(v[-1])
        return float(v[0])                              # initial


def parse_metric(text: str) -> Metric:
    t = text.strip()
    m = re.fullmatch(r"([a-z_]+):([^@\s]+?)(?:@([^:]*):([^:]*))?", t)
    if not m or m.group(1) not in FUNCS:
        raise SweepError(f"--metrics {text!r}: expected 'walking' or FUNC:SIGNAL[-SIGNAL][@T0:T1] "
                         f"with FUNC one of {', '.join(FUNCS)}")
    sig, _, minus = m.group(2).partition("-")
    if not sig or (_ and not minus):
        raise SweepError(f"--metrics {text!r}: SIGNAL must be INSTANCE.VARIABLE or A-B of two")

    def num(s):
        if s is None or not s.strip():
            return None
        try:
            return float(s)
        except ValueError:
            raise SweepError(f"--metrics {text!r}: window times must be numbers, got {s!r}") from None
    t0, t1 = num(m.group(3)), num(m.group(4))
    if t0 is not None and t1 is not None and t1 < t0:
        raise SweepError(f"--metrics {text!r}: the window's end is before its start")
    return Metric(t, m.group(1), sig, minus or None, t0, t1)


def walking_columns_present(columns: Iterable[str]) -> bool:
    from .analysis import REQUIRED
    cols = set(columns)
    return all(c in cols for c in REQUIRED)


def compute_metrics(df, metrics: Sequence[str], transient: float) -> Dict[str, float]:
    """Every requested metric of one result; ``walking`` expands to analysis.metrics()."""
    out: Dict[str, float] = {}
    for spec in metrics:
        if spec == "walking":
            if walking_columns_present(df.columns):
                from .analysis import metrics as walking
                out.update({k: float(v) for k, v in walking(df, transient).items()})
        else:
            out[spec] = parse_metric(spec).compute(df)
    return out


# ----------------------------------------------------------------------------- cases

def _canon(v):
    if isinstance(v, float):
        return repr(v)
    return v


def case_key(fingerprint: str, settings: Mapping[str, Any], overrides: Mapping[str, Any],
             metrics: Sequence[str], transient: float, series: bool, runner: str = "fmu") -> str:
    """16 hex digits of sha256 over everything that determines a row (timings aside)."""
    blob = json.dumps({"format": FORMAT, "runner": runner, "system": fingerprint,
                       "settings": {k: _canon(v) for k, v in sorted(settings.items())},
                       "overrides": {k: _canon(v) for k, v in sorted(overrides.items())},
                       "metrics": list(metrics), "transient": repr(float(transient)),
                       "series": bool(series)}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass
class Case:
    index: int
    key: str
    system: str                      # key of the runner's systems (or a label)
    params: Dict[str, Any]           # the swept values (table columns)
    settings: Dict[str, Any]         # start, stop, step, algorithm, output_interval (None = system's)
    overrides: Dict[str, Any]        # fixed + swept FMU values


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def system_fingerprint(spec) -> str:
    """sha256 over the .ssd file and every FMU it references."""
    h = hashlib.sha256()
    try:
        h.update(Path(spec.path).read_bytes())
    except OSError:
        h.update(str(spec.path).encode())
    for c in spec.components:
        h.update(c.name.encode() + b"\0" + _sha256(c.source).encode() + b"\0")
    return h.hexdigest()


def snap_stop(settings: Dict[str, Any], spec) -> Dict[str, Any]:
    """Round ``stop`` to a whole number of steps (used when the step is swept)."""
    s = dict(settings)
    step = s.get("step") if s.get("step") is not None else spec.step_size
    stop = s.get("stop") if s.get("stop") is not None else spec.stop_time
    start = s.get("start") if s.get("start") is not None else (spec.start_time or 0.0)
    if step and stop is not None and step > 0:
        n = max(1, int(round((stop - start) / step)))
        s["stop"] = start + n * step
    return s


# ----------------------------------------------------------------------------- runners (in the worker)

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


# ----------------------------------------------------------------------------- cluster

class Cluster:
    """A Dask client: a LocalCluster of single-threaded worker processes, or an existing scheduler."""

    def __init__(self, workers: Optional[int] = None, scheduler: Optional[str] = None, log=None):
        import logging
        import dask
        from distributed import Client, LocalCluster
        self.cluster = None
        self.log = log or (lambda m: None)
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise SweepError(f"--scheduler {scheduler!r}: cannot connect: {exc}") from None
            # retry a case once when its worker dies, then KilledWorker (recorded as failed)
            self.client.run_on_scheduler(_set_allowed_failures, 1)
        else:
            if workers is not None and workers < 1:
                raise SweepError(f"--workers must be at least 1, got {workers}")
            n = workers or os.cpu_count() or 1
            with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
                # every server on the loopback only; the HTTP servers on free ports
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                            host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                            worker_dashboard_address="127.0.0.1:0",
                                            silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
        self.client.wait_for_workers(1, timeout=60)

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def close(self) -> None:
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _set_allowed_failures(n: int, dask_scheduler=None) -> int:
    dask_scheduler.allowed_failures = n
    return n


# ----------------------------------------------------------------------------- the engine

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
    import pandas as pd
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
    out.mkdir(parents=True, exist_ok=True)
    df.to_parquet(out / "runs.parquet", index=False)
    df.to_csv(out / "runs.csv", index=False)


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
    from distributed import as_completed
    log = log or (lambda m: print(m, file=sys.stderr))
    outp = Path(out) if out is not None else None
    if workers is not None and workers < 1 and cluster is None and not scheduler:
        raise SweepError(f"--workers must be at least 1, got {workers}")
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
        client = cl.client
        meta["workers"] = cl.n_workers
        if outp is not None:
            outp.mkdir(parents=True, exist_ok=True)
        jsonl = open(outp / "done.jsonl", "a") if outp is not None else None
        bar = _Progress(len(todo), enabled=progress, log=log)
        try:
            blob_futs, names = None, None
            if upload and isinstance(runner, FmuRunner):
                names, data = {}, {}
                for spec in runner.systems.values():
                    for c in spec.components:
                        sha = _sha256(c.source)
                        names[c.source] = sha
                        if sha not in data:
                            data[sha] = Path(c.source).read_bytes()
                blob_futs = client.scatter(data, broadcast=True)
            fut_case = {}
            t0 = time.perf_counter()
            for c in todo:
                f = client.submit(run_case, runner, c, list(metrics), transient, series,
                                  blob_futs, names, key=f"cosim-run-{c.key}", pure=False)
                fut_case[f] = c
            for fut, res in as_completed(list(fut_case), with_results=True, raise_errors=False):
                c = fut_case.pop(fut)
                if fut.status == "error" or isinstance(res, BaseException):
                    if not isinstance(res, BaseException):
                        res = fut.exception()
                    kind = type(res).__name__
                    msg = (f"worker process died running this case, retried once, died again ({kind}: {res})"
                           if kind == "KilledWorker"
                           else f"task error: {kind}: {res}")
                    row = {"status": "failed", "message": msg, "steps": 0, "t_last": math.nan,
                           "wall_time": math.nan, "task_time": math.nan, "worker": "", "metrics": {}}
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
            t_busy = time.perf_counter() - t0
        except KeyboardInterrupt:
            if outp is not None:
                write_table(table_of(cases, rows, seed, metric_order(metrics)), outp)
            raise
        finally:
            bar.close()
            if jsonl is not None:
                jsonl.close()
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


def metric_order(metrics: Sequence[str]) -> List[str]:
    return [m for m in metrics if m != "walking"]


class _Progress:
    """tqdm bar with ETA on a terminal; otherwise a line every ~10 %."""

    def __init__(self, total: int, enabled: bool, log):
        self.total, self.n, self.log = total, 0, log
        self.t0 = time.perf_counter()
        self.bar = None
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        if enabled and self.tty:
            from tqdm import tqdm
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


# ----------------------------------------------------------------------------- building a sweep of one system

def check_names(spec, names: Iterable[str], signals: Iterable[str]) -> None:
    """Every INSTANCE.VARIABLE to set exists (parameter or input), every metric signal is an output."""
    from fmpy import read_model_description
    problems = []
    md = {}
    for c in spec.components:
        try:
            md[c.name] = {v.name: v for v in read_model_description(c.source).modelVariables}
        except Exception as exc:  # noqa: BLE001 - the master reports unreadable FMUs itself
            problems.append(f"component {c.name!r}: cannot read {c.source!r}: {exc}")
    for n in names:
        if "." not in n:
            continue
        inst, _, var = n.partition(".")
        if inst not in md:
            problems.append(f"{n}: no component {inst!r} (have {', '.join(md)})")
        elif var not in md[inst]:
            problems.append(f"{n}: component {inst!r} has no variable {var!r}")
        elif md[inst][var].causality not in ("parameter", "input"):
            problems.append(f"{n}: {inst}.{var} is an {md[inst][var].causality}, not a parameter or input")
    for s in signals:
        inst, _, var = s.partition(".")
        v = md.get(inst, {}).get(var)
        if v is None or v.causality != "output":
            problems.append(f"metric signal {s!r} is not an output of the system")
    if problems:
        raise SweepError("; ".join(problems))


def system_outputs(spec) -> List[str]:
    from fmpy import read_model_description
    out = []
    for c in spec.components:
        out += [f"{c.name}.{v.name}" for v in read_model_description(c.source).modelVariables
                if v.causality == "output" and v.type == "Real"]
    return out


def build_cases(spec, points: Sequence[Mapping[str, Any]], fixed: Mapping[str, Any],
                settings: Mapping[str, Any], metrics: Sequence[str], transient: float,
                series: bool = False, system: str = "system", fingerprint: Optional[str] = None,
                start_index: int = 0) -> List[Case]:
    fp = fingerprint or system_fingerprint(spec)
    swept_step = any("step" in p for p in points)
    cases = []
    for i, p in enumerate(points):
        st = {k: settings.get(k) for k in SETTINGS}
        ov = dict(fixed)
        for k, v in p.items():
            if "." in k:
                ov[k] = v
            else:
                st[k] = v
        if swept_step:
            st = snap_stop(st, spec)
        key = case_key(fp, st, ov, metrics, transient, series)
        cases.append(Case(start_index + i, key, system, dict(p), st, ov))
    return cases


def default_out(system_path: str) -> Path:
    return Path("results") / "sweep" / Path(system_path).stem


# ----------------------------------------------------------------------------- plots and summary

def headline_metrics(df, limit: int = 4) -> List[str]:
    prefer = ("max_abs_e1_after", "peak_abs_tau_sea", "max_abs_tau_sea_after", "rms_e1_after",
              "max_abs_x1_minus_r_after")
    cols = [c for c in metric_columns(df)]
    picked = [c for c in prefer if c in cols]
    picked += [c for c in cols if c not in picked and ":" in c]
    return picked[:limit] if picked else cols[:limit]


def metric_columns(df) -> List[str]:
    skip = {"index", "key", "status", "message", "steps", "t_last", "seed", *TIMING_COLUMNS}
    import pandas as pd
    return [c for c in df.columns if c not in skip and (":" in c or ("." not in c and c not in SETTINGS))
            and pd.api.types.is_float_dtype(df[c]) and c not in ("all_finite", "transient_s", "t_end")]


def plots(df, out: Path, grid_names: Sequence[str], sample_names: Sequence[str],
          metrics: Optional[Sequence[str]] = None, prefix: str = "") -> List[Path]:
    """Metric vs parameter (grids), heat map (two grid parameters), histograms and a
    scatter matrix (samples). Returns the PNGs written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    import pandas as pd
    out.mkdir(parents=True, exist_ok=True)
    ok = df[df["status"] == "ok"]
    mets = list(metrics or headline_metrics(df))
    paths: List[Path] = []
    numeric_grid = [g for g in grid_names if pd.api.types.is_numeric_dtype(df[g])]

    def save(fig, name):
        p = out / f"{prefix}{name}.png"
        fig.tight_layout()
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)

    if grid_names and not sample_names and len(ok):
        x = numeric_grid[0] if numeric_grid else grid_names[0]
        others = [g for g in grid_names if g != x]
        for m in mets:
            fig, ax = plt.subplots(figsize=(7, 4))
            groups = ok.groupby(others) if others else [((), ok)]
            for label, g in groups:
                g = g.sort_values(x)
                lab = ", ".join(f"{o}={_fmt(v)}" for o, v in zip(others, label if isinstance(label, tuple)
                                                                 else (label,))) if others else None
                ax.plot(g[x].to_numpy() if x in numeric_grid else g[x].astype(str), g[m], "o-", ms=3, label=lab)
            failed = df[df["status"] != "ok"]
            if len(failed) and x in numeric_grid:
                ax.plot(failed[x], np.full(len(failed), np.nanmax(ok[m]) if len(ok) else 0), "rx",
                        label="failed")
            ax.set(xlabel=x, ylabel=m, title=f"{m} vs {x}")
            if x in numeric_grid and len(ok) and (ok[x] > 0).all() and ok[x].max() / max(ok[x].min(), 1e-300) > 50:
                ax.set_xscale("log")
            ax.grid(alpha=0.3)
            if others and len(ax.get_lines()) <= 12:
                ax.legend(fontsize=7)
            save(fig, f"{_slug(m)}_vs_{_slug(x)}")
        if len(grid_names) == 2:
            a, b = grid_names
            for m in mets:
                pv = df.assign(v=np.where(df["status"] == "ok", df[m], np.nan)).pivot_table(
                    index=b, columns=a, values="v", aggfunc="mean", dropna=False)
                fig, ax = plt.subplots(figsize=(7, 4.5))
                im = ax.imshow(pv.to_numpy(dtype=float), origin="lower", aspect="auto", cmap="viridis")
                ax.set_xticks(range(len(pv.columns)), [_fmt(v) for v in pv.columns], rotation=45, fontsize=7)
                ax.set_yticks(range(len(pv.index)), [_fmt(v) for v in pv.index], fontsize=7)
                ax.set(xlabel=a, ylabel=b, title=f"{m} (blank: failed)")
                fig.colorbar(im, ax=ax)
                save(fig, f"heatmap_{_slug(m)}")
    if sample_names and len(ok):
        for m in mets:
            v = ok[m].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            if not v.size:
                continue
            fig, ax = plt.subplots(figsize=(6, 3.5))
            ax.hist(v, bins=min(40, max(5, int(np.sqrt(v.size)))), color="C0", alpha=0.8)
            ax.axvline(np.median(v), color="k", ls="--", lw=1, label=f"median {np.median(v):.4g}")
            ax.set(xlabel=m, ylabel="runs", title=f"{m}: {v.size} ok runs of {len(df)}")
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
            save(fig, f"hist_{_slug(m)}")
        cols = [s for s in sample_names if pd.api.types.is_numeric_dtype(df[s])] + mets[:2]
        if len(cols) >= 2:
            from pandas.plotting import scatter_matrix
            axes = scatter_matrix(ok[cols].astype(float), figsize=(2 + 1.6 * len(cols),) * 2, s=6,
                                  alpha=0.5, diagonal="hist")
            for a in np.ravel(axes):
                a.xaxis.label.set_size(7)
                a.yaxis.label.set_size(7)
                a.tick_params(labelsize=6)
            fig = np.ravel(axes)[0].figure
            fig.suptitle("Monte Carlo: sampled parameters and metrics (ok runs)")
            save(fig, "scatter_matrix")
    return paths


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", s).strip("_")


def summary_md(df, title: str, info: Mapping[str, Any], grid_names: Sequence[str],
               sample_names: Sequence[str], pngs: Sequence[Path] = (), metrics: Optional[Sequence[str]] = None) -> str:
    import numpy as np
    ok = df[df["status"] == "ok"]
    n, nf = len(df), int((df["status"] != "ok").sum())
    mets = list(metrics or headline_metrics(df))
    lines = [f"# {title}", ""]
    for k, v in info.items():
        lines.append(f"- {k}: {v}")
    lines += [f"- runs: {n}, ok: {n - nf}, failed: {nf} ({100.0 * nf / max(1, n):.1f} %)", ""]
    if len(ok) and mets:
        lines += ["| metric | min | 5 % | median | 95 % | max |", "|---|---|---|---|---|---|"]
        for m in mets:
            v = ok[m].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            if v.size:
                q = np.percentile(v, [5, 50, 95])
                lines.append(f"| {m} | {v.min():.4g} | {q[0]:.4g} | {q[1]:.4g} | {q[2]:.4g} | {v.max():.4g} |")
        lines.append("")
    if grid_names and not sample_names and n <= 200:
        lines += ["| " + " | ".join(list(grid_names) + ["status"] + mets) + " |",
                  "|" + "---|" * (len(grid_names) + 1 + len(mets))]
        for _, r in df.iterrows():
            lines.append("| " + " | ".join([_fmt(r[g]) for g in grid_names] + [r["status"]] +
                                           [f"{r[m]:.4g}" if r["status"] == "ok" else "–" for m in mets]) + " |")
        lines.append("")
    if nf:
        lines.append("Failed runs (first 10):")
        lines.append("")
        for _, r in df[df["status"] != "ok"].head(10).iterrows():
            ps = ", ".join(f"{g}={_fmt(r[g])}" for g in list(grid_names) + list(sample_names))
            lines.append(f"- #{r['index']} {ps}: {r['message']}")
        lines.append("")
    for p in pngs:
        lines.append(f"![{p.stem}]({p.name})")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- CLI

# the command line (kept in sweep_cli, which imports nothing heavy: every `cosim` command
# line builds every plugin subcommand's parser, `cosim run` too)
from .sweep_cli import add_cluster_arguments, add_parser  # noqa: E402,F401


def handle(a) -> int:
    """``cosim sweep``: exit 0 when the sweep completed (some runs may have failed), 1 if all failed."""
    import cosim
    from . import ROOT
    spec = cosim.load_system(a.system)
    fmus = os.path.abspath(ROOT / "fmus")
    if any(os.path.abspath(c.source).startswith(fmus + os.sep) for c in spec.components):
        from .scenario import ensure_fmus
        ensure_fmus(log=lambda m: print(m, file=sys.stderr))
    grids = [parse_grid(g) for g in a.grid]
    samples = [parse_sample(s) for s in a.sample]
    fixed = {}
    for it in a.overrides:
        k, v = _name_value(it, "--set")
        if "." not in k:
            raise SweepError(f"--set {it!r}: run settings have their own options (--{k.replace('_', '-')})")
        fixed[k] = _value(v)
    points = design(grids, samples, a.samples, a.seed, a.design)
    metrics = list(a.metrics)
    for m in metrics:
        if m != "walking":
            parse_metric(m)
    outputs = system_outputs(spec)
    if not metrics:
        metrics = ["walking"] if walking_columns_present(["time"] + outputs) else [f"max_abs:{o}" for o in outputs]
    elif "walking" in metrics and not walking_columns_present(["time"] + outputs):
        raise SweepError("--metrics walking: the system has no walking columns (reference.r, plant.phi, ...)")
    signals = [s for m in metrics if m != "walking" for s in parse_metric(m).signals()]
    check_names(spec, list(fixed) + [n for n, _ in grids] + [n for n, _ in samples], signals)
    try:
        from cosim.master import check_system     # the master's own check of the values
        check_system(spec, {**fixed, **{k: v for k, v in (points[0] if points else {}).items() if "." in k}},
                     a.allow_unconnected)
    except (ImportError, TypeError):     # the master's internals may move; simulate checks again
        pass
    settings = dict(start=a.start, stop=a.stop, step=a.step, algorithm=a.algorithm,
                    output_interval=a.output_interval)
    cases = build_cases(spec, points, fixed, settings, metrics, a.transient, a.series)
    out = Path(a.out) if a.out else default_out(a.system)
    print(f"sweep: {len(cases)} runs of {a.system} "
          f"({' x '.join(f'{n}[{len(v)}]' for n, v in grids) or 'no grid'}"
          + (f"; {a.samples} {a.design} draws, seed {a.seed}" if samples else "") + f") -> {out}",
          file=sys.stderr)
    info = {"system": os.path.abspath(a.system),
            "options": {k: v for k, v in vars(a).items() if k not in ("handler", "command")},
            "grid": {n: v for n, v in grids}, "sample": {n: str(d) for n, d in samples},
            "samples": a.samples, "design": a.design, "fixed": fixed, "settings": settings}
    res = run_sweep(cases, FmuRunner({"system": spec}, a.allow_unconnected), metrics=metrics,
                    transient=a.transient, out=out, workers=a.workers, scheduler=a.scheduler,
                    series=a.series, upload=a.upload, seed=a.seed if samples else None,
                    verbose=a.verbose, retry_failed=a.retry_failed, info=info)
    df = res.table
    pngs = [] if a.no_plots else plots(df, out, [n for n, _ in grids], [n for n, _ in samples])
    show = {"system": a.system, "seed": a.seed if samples else "-", "workers": res.info.get("workers", "-"),
            "ran now / resumed": f"{res.ran} / {res.skipped}", "wall time": f"{res.wall_time:.1f} s"}
    (out / "summary.md").write_text(summary_md(df, f"Sweep of {Path(a.system).name}", show,
                                               [n for n, _ in grids], [n for n, _ in samples], pngs))
    print(f"{len(df)} runs ({res.ran} now, {res.skipped} resumed), {res.failed} failed, "
          f"in {res.wall_time:.1f} s on {res.info.get('workers', 0)} workers; wrote {out / 'runs.parquet'}, "
          f"{out / 'runs.csv'}, {out / 'summary.md'}" + (f" and {len(pngs)} PNGs" if pngs else ""))
    return 1 if len(df) and res.failed == len(df) else 0
