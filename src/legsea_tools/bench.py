"""Benchmark of the walking co-simulation (``cosim bench``): measures and prints, asserts nothing.

Every figure is a median of interleaved repeats with its min-max, printed with the machine's
core count and load average; every target is a ratio measured in the same run, printed as
"met" / "missed" from the spread of the per-repeat ratios (met: every repeat meets it; missed:
none does; otherwise the median decides and the line says that the spread straddles the target).
What runs (docs/performance.md says how to reproduce each figure):

- the default system (four pythonfmu FMUs, scenarios/walking.ssd) and the same loop in-process
  without FMI (legsea_core.closed_loop);
- the floor: four do-nothing pythonfmu FMUs of the same input/output widths in the same master
  (legsea_tools.bench_floor builds them), and four do-nothing C FMUs;
- the all-native system (scenarios/walking_native.ssd: C gait, C controller, C plant);
- per-FMU cost from timers around each FMU's own FMI calls (profiled runs, repeated), and the
  master's loop (the loop time, from a full run minus a one-step run, less the FMUs' own time);
- CSV and Parquet writing per row, start-up of ``cosim run --stop 0.001``, peak memory of a long run;
- our master against libcosim on the same FMUs, with and without file output;
- isolation's cost (``cosim bench --only isolation``): the default system in process and
  with each FMU in a worker process, loop times and start-up;
- our master against an earlier revision of itself (``cosim bench --only master``): the
  default system run by each in child processes, interleaved, and the ratio of their loop
  times (the algorithm interface must cost nothing: target <= 1.05).
"""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Dict, List, Sequence


def _load() -> str:
    la = os.getloadavg()
    return f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}"


def _spread(v: Sequence[float], scale: float = 1.0, fmt: str = ".3f") -> str:
    return (f"{statistics.median(v) * scale:{fmt}} ({min(v) * scale:{fmt}}-{max(v) * scale:{fmt}})")


def verdict(ratios: Sequence[float], target: float, at_most: bool) -> str:
    """'met' / 'missed' from the spread of per-repeat ratios against ``target``."""
    ok = [(r <= target) if at_most else (r >= target) for r in ratios]
    med = statistics.median(ratios)
    rel = "<=" if at_most else ">="
    head = f"target {rel} {target:g}: ratio {med:.2f} (per-repeat {min(ratios):.2f}-{max(ratios):.2f})"
    if all(ok):
        return f"{head}: met"
    if not any(ok):
        return f"{head}: missed"
    m = (med <= target) if at_most else (med >= target)
    return f"{head}: {'met' if m else 'missed'} by the median only (the spread straddles the target)"


def _interleaved(runs: Dict[str, Callable[[], float]], repeats: int) -> Dict[str, List[float]]:
    out = {k: [] for k in runs}
    for _ in range(repeats):
        for k, f in runs.items():
            out[k].append(f())
    return out


def _timed_sim(spec, stop, step, **kw) -> Callable[[], float]:
    from cosim import simulate

    def run():
        t0 = time.perf_counter()
        r = simulate(spec, stop=stop, step=step, **kw)
        dt = time.perf_counter() - t0
        if not r.ok:
            raise RuntimeError(f"{spec.path}: {r.message}")
        return dt
    return run


def main(repeats: int = 5, stop: float = 10.0, step: float = 1e-3) -> int:
    from cosim import load_system
    from legsea_core.closed_loop import simulate as in_process
    from . import ROOT
    from .bench_floor import build_c_floor, build_python_floor, floor_ssd
    from .scenario import WALKING_SSD, ensure_fmus

    if repeats < 1:
        raise ValueError(f"`repeats` must be at least 1, got {repeats!r}")
    ensure_fmus()
    n = int(round(stop / step))
    print(f"cosim bench: {stop:g} s simulated at {step * 1e3:g} ms ({n} steps), {repeats} interleaved repeats, "
          f"median (min-max); {os.cpu_count()} cores, {_load()}")
    with tempfile.TemporaryDirectory(prefix="cosim_bench_") as tmp:
        tmp = Path(tmp)
        specs = {"default (pythonfmu)": load_system(str(WALKING_SSD)),
                 "floor: 4 do-nothing pythonfmu": load_system(str(floor_ssd(build_python_floor(tmp), tmp / "py.ssd"))),
                 "all-native (C)": load_system(str(ROOT / "scenarios" / "walking_native.ssd")),
                 "floor: 4 do-nothing C": load_system(str(floor_ssd(build_c_floor(tmp), tmp / "c.ssd")))}
        runs = {k: _timed_sim(sp, stop, step) for k, sp in specs.items()}

        def ip():
            t0 = time.perf_counter()
            in_process(step=step, stop=stop)
            return time.perf_counter() - t0
        runs["in-process, no FMI"] = ip
        t = _interleaved(runs, repeats)
        print(f"  after the runs: {_load()}")
        for k, v in t.items():
            print(f"  {k:<32} {_spread(v)} s   {stop / statistics.median(v):6.1f}x real time, "
                  f"{statistics.median(v) / n * 1e6:6.1f} us/step")
        ratio = lambda a, b: [x / y for x, y in zip(t[a], t[b])]
        d, pf, nat, cf = "default (pythonfmu)", "floor: 4 do-nothing pythonfmu", "all-native (C)", "floor: 4 do-nothing C"
        print("  targets (ratios of the same repeat):")
        print(f"    default / pythonfmu floor            {verdict(ratio(d, pf), 1.5, True)}")
        print(f"    default / in-process                 {verdict(ratio(d, 'in-process, no FMI'), 1.6, True)}")
        print(f"    default / all-native                 {verdict(ratio(d, nat), 5.0, False)}")
        print(f"    all-native / C floor                 {verdict(ratio(nat, cf), 1.3, True)}")
        _breakdown({d: specs[d], nat: specs[nat]}, repeats, stop, step, n)
    _recording(repeats)
    _startup(repeats)
    _memory()
    _libcosim(load_system(str(WALKING_SSD)), repeats, stop, step)
    master_against(repeats=repeats, stop=stop, step=step)
    isolation(repeats=repeats, stop=stop, step=step)
    return 0


# the last revision whose master was one module (cosim/master.py), before the algorithm interface
MONOLITHIC_MASTER = "44fcf81"

_CHILD = """
import json, sys
sys.path.insert(0, sys.argv[1])
import cosim
assert cosim.__file__.startswith(sys.argv[1]), cosim.__file__
from cosim import load_system, simulate
r = simulate(load_system(sys.argv[2]), stop=float(sys.argv[3]), step=float(sys.argv[4]))
assert r.ok, r.message
print(json.dumps({"wall": r.wall_time, "loop": r.loop_time, "rows": len(r.rows), "last": list(r.rows[-1])}))
"""


def master_against(revision: str = MONOLITHIC_MASTER, repeats: int = 5, stop: float = 10.0,
                   step: float = 1e-3) -> int:
    """The default system under this checkout's master and under ``revision``'s (its
    ``cosim/`` taken from git into a temporary folder), each run in a child process,
    interleaved; prints the loop times, the ratio and whether the two agree bit for bit."""
    import json
    from . import ROOT
    from .scenario import WALKING_SSD, ensure_fmus
    ensure_fmus()
    with tempfile.TemporaryDirectory(prefix="cosim_bench_master_") as tmp:
        old = Path(tmp) / "old"
        old.mkdir()
        try:
            arch = subprocess.run(["git", "-C", str(ROOT), "archive", revision, "cosim"],
                                  capture_output=True, check=True).stdout
            subprocess.run(["tar", "-x", "-C", str(old)], input=arch, check=True, capture_output=True)
        except (OSError, subprocess.CalledProcessError) as exc:
            err = getattr(exc, "stderr", b"") or b""
            print(f"cosim bench --only master: cannot take cosim/ at {revision!r} from git "
                  f"({err.decode(errors='replace').strip() or exc}); comparison skipped")
            return 0
        new = Path(tmp) / "new"
        new.mkdir()
        import shutil
        shutil.copytree(ROOT / "cosim", new / "cosim")
        print(f"cosim bench --only master: the default system ({stop:g} s at {step * 1e3:g} ms), this master "
              f"against {revision}'s, {repeats} interleaved repeats in child processes; {os.cpu_count()} cores, {_load()}")
        out = {"this": [], revision: []}
        lasts = {}
        for k in range(repeats):
            pair = [("this", new), (revision, old)]
            for name, path in (pair if k % 2 == 0 else pair[::-1]):
                p = subprocess.run([sys.executable, "-c", _CHILD, str(path), str(WALKING_SSD), str(stop), str(step)],
                                   capture_output=True, text=True)
                if p.returncode != 0:
                    print(f"  {name}: the run failed: {(p.stderr.strip().splitlines() or ['?'])[-1]}")
                    return 1
                d = json.loads(p.stdout.strip().splitlines()[-1])
                out[name].append(d["loop"])
                lasts[name] = (d["rows"], d["last"])
        for name, v in out.items():
            print(f"  {name:<10} loop {_spread(v)} s, {statistics.median(v) / (stop / step) * 1e6:.1f} us/step")
        ratios = [a / b for a, b in zip(out["this"], out[revision])]
        print(f"  this / {revision}: {verdict(ratios, 1.05, True)}")
        same = lasts["this"] == lasts[revision]
        print(f"  same rows and last row, bit for bit: {'yes' if same else 'NO'}")
    return 0


def isolation(repeats: int = 5, stop: float = 10.0, step: float = 1e-3) -> int:
    """The cost of isolation (every FMU in a worker process, cosim.isolation): the default
    system in process and isolated, interleaved; their loop times, start-up and the ratio;
    the rows must be the same bit for bit."""
    from cosim import load_system, simulate
    from .scenario import WALKING_SSD, ensure_fmus
    ensure_fmus()
    spec = load_system(str(WALKING_SSD))
    print(f"cosim bench --only isolation: the default system ({stop:g} s at {step * 1e3:g} ms) in process and "
          f"with each FMU in a worker process, {repeats} interleaved repeats; {os.cpu_count()} cores, {_load()}")
    loops = {"in process": [], "isolated": []}
    walls = {"in process": [], "isolated": []}
    rows = {}
    for _ in range(repeats):
        for name, iso in (("in process", False), ("isolated", True)):
            r = simulate(spec, stop=stop, step=step, isolate=iso)
            if not r.ok:
                print(f"  {name}: {r.message}")
                return 1
            loops[name].append(r.loop_time)
            walls[name].append(r.wall_time)
            rows[name] = r.rows[-1]
    for name in loops:
        print(f"  {name:<11} loop {_spread(loops[name])} s ({statistics.median(loops[name]) / (stop / step) * 1e6:.1f} "
              f"us/step), whole run {_spread(walls[name])} s")
    ratios = [a / b for a, b in zip(loops["isolated"], loops["in process"])]
    print(f"  isolated / in process (loop): ratio {statistics.median(ratios):.2f} (per-repeat "
          f"{min(ratios):.2f}-{max(ratios):.2f}); extra start-up "
          f"{statistics.median([a - b - (c - d) for a, b, c, d in zip(walls['isolated'], loops['isolated'], walls['in process'], loops['in process'])]):.2f} s")
    print(f"  same last row, bit for bit: {'yes' if rows['isolated'] == rows['in process'] else 'NO'}")
    return 0


def _breakdown(specs, repeats: int, stop: float, step: float, n: int) -> None:
    """Per-FMU cost (timers around each FMU's own calls) and the master's loop, from profiled runs."""
    from cosim import simulate
    print(f"  where the time goes per step (profiled runs, {repeats} interleaved repeats, median (min-max) us):")
    rows: Dict[str, Dict[str, List[float]]] = {k: {} for k in specs}
    for _ in range(repeats):
        for name, spec in specs.items():
            full = simulate(spec, stop=stop, step=step, profile=True)
            loop = full.loop_time / max(1, full.steps)   # the stepping loop alone, timed by the master
            own = sum(full.step_cost.values())
            for fmu, c in full.step_cost.items():
                rows[name].setdefault(fmu, []).append(c)
            rows[name].setdefault("master loop + recording", []).append(loop - own)
            rows[name].setdefault("(whole loop)", []).append(loop)
    for name, r in rows.items():
        print("    " + name + ": " + ", ".join(f"{k} {_spread(v, 1e6, '.1f')}" for k, v in r.items()))


def _recording(repeats: int, rows: int = 100_000) -> None:
    """CSV and Parquet writing per row, the walking system's width (24 columns), in the recorder alone;
    the CSV also without its fast path (cosim.csvtext without orjson: the pure-Python repr per value)."""
    import random
    from cosim import csvtext
    from cosim.results import CsvRecorder, ParquetRecorder
    rng = random.Random(1)
    cols = ["time"] + [f"c.v{i}" for i in range(23)]
    data = [tuple(rng.uniform(-1, 1) for _ in cols) for _ in range(rows)]
    fast = csvtext._orjson if csvtext.fast_available() else None
    res: Dict[str, List[float]] = {"CSV": [], "CSV, pure Python": [], "Parquet": []}
    with tempfile.TemporaryDirectory(prefix="cosim_bench_rec_") as d:
        for _ in range(repeats):
            for k, cls in (("CSV", CsvRecorder), ("CSV, pure Python", CsvRecorder), ("Parquet", ParquetRecorder)):
                csvtext._orjson = None if k == "CSV, pure Python" else fast
                rec = cls(os.path.join(d, f"x{cls.SUFFIX}"))
                rec.open(cols)
                record = rec.record
                t0 = time.perf_counter()
                for row in data:
                    record(row)
                rec.close()
                res[k].append((time.perf_counter() - t0) / rows)
                rec.abort()
    csvtext._orjson = fast
    print(f"recording {rows} rows x {len(cols)} columns in the recorder ({repeats} interleaved repeats; {_load()}):")
    if fast is None:
        print("  (orjson is not installed: the CSV's fast path is off, both CSV lines are the pure-Python path)")
    for k, v in res.items():
        print(f"  {k:<17} {_spread(v, 1e6, '.2f')} us/row")
    speedup = [b / a for a, b in zip(res["CSV"], res["CSV, pure Python"])]
    print(f"  CSV speed-up over the pure-Python path: {_spread(speedup, 1, '.1f')}x")
    ok = [x <= 3e-6 for x in res["CSV"]]
    print(f"  target CSV <= 3 us/row: {'met' if all(ok) else 'missed' if not any(ok) else 'median decides: ' + ('met' if statistics.median(res['CSV']) <= 3e-6 else 'missed')}")


def _cosim_cmd() -> List[str]:
    return [sys.executable, "-m", "cosim"]


def _startup(repeats: int) -> None:
    """`cosim run --stop 0.001 --quiet --no-plots` against the interpreter with fmpy imported (the floor)
    and against the same run with pandas imported first (what the run path imported when pandas was on it)."""
    with tempfile.TemporaryDirectory(prefix="cosim_bench_start_") as d:
        args = ["run", "--stop", "0.001", "--quiet", "--no-plots", "--out", os.path.join(d, "s.csv")]
        cmds = {"cosim run --stop 0.001": _cosim_cmd() + args,
                "same, pandas imported first": [sys.executable, "-c",
                    "import pandas, sys, cosim.cli; sys.exit(cosim.cli.main(sys.argv[1:]))"] + args,
                "python -c 'import fmpy.fmi2' (floor)": [sys.executable, "-c", "import fmpy.fmi2"]}
        t: Dict[str, List[float]] = {k: [] for k in cmds}
        for _ in range(repeats):
            for k, c in cmds.items():
                t0 = time.perf_counter()
                subprocess.run(c, check=True, capture_output=True)
                t[k].append(time.perf_counter() - t0)
    print(f"start-up ({repeats} interleaved repeats; {_load()}):")
    for k, v in t.items():
        print(f"  {k:<42} {_spread(v)} s")
    r = [a / b for a, b in zip(t["cosim run --stop 0.001"], t["same, pandas imported first"])]
    print(f"  now / with pandas on the run path: {verdict(r, 0.5, True)}  (the before/after against the old "
          "checkout is in docs/performance.md)")


def _memory(stop: float = 600.0) -> None:
    """Peak RSS of `cosim run --stop 600 --quiet --no-plots` (default system, 1 ms, CSV streamed),
    from ``/usr/bin/time -f %M`` (GNU time) around the child."""
    import shutil
    gtime = shutil.which("time", path="/usr/bin:/bin")
    if gtime is None:
        print("memory: /usr/bin/time not found, skipped")
        return
    with tempfile.TemporaryDirectory(prefix="cosim_bench_mem_") as d:
        t0 = time.perf_counter()
        proc = subprocess.run([gtime, "-f", "%M"] + _cosim_cmd() + ["run", "--stop", str(stop), "--quiet", "--no-plots",
                                                                 "--out", os.path.join(d, "long.csv")],
                              capture_output=True, text=True)
        wall = time.perf_counter() - t0
    if proc.returncode != 0:
        print(f"memory: the long run failed: {proc.stderr.strip()[-300:]}")
        return
    peak_kb = int(proc.stderr.strip().splitlines()[-1])
    print(f"memory: cosim run --stop {stop:g} (default system, CSV streamed, {int(round(stop * 1000)) + 1} rows): "
          f"peak RSS {peak_kb / 1024:.0f} MB (/usr/bin/time -f %M), {wall:.1f} s wall; target <= 200 MB: "
          f"{'met' if peak_kb / 1024 <= 200 else 'missed'}")


def _libcosim(spec, repeats: int, stop: float, step: float) -> None:
    """Our master against libcosim on the same .ssd, FMUs and step, interleaved; with and without files."""
    from cosim import simulate
    from cosim.errors import CosimError
    from cosim.libcosim import run
    from cosim.results import CsvRecorder
    try:
        import libcosimpy  # noqa: F401  (only: is it installed?)
    except ImportError:
        print("libcosim: libcosimpy not installed, skipped")
        return
    t: Dict[str, List[float]] = {k: [] for k in ("ours, no file", "ours, CSV", "libcosim, no observer",
                                                 "libcosim, file observer")}
    with tempfile.TemporaryDirectory(prefix="cosim_bench_lc_") as d:
        for i in range(repeats):
            # libcosim's figure is what cosim.libcosim.run times: simulate_until alone (no loading,
            # no instantiation). Ours likewise: Result.wall_time of the run less that of a one-step
            # run (instantiation, initialization, teardown), plus putting the CSV in place.
            setup = simulate(spec, stop=step, step=step, algorithm="jacobi").wall_time
            r = simulate(spec, stop=stop, step=step, algorithm="jacobi")
            t["ours, no file"].append(r.wall_time - setup)
            rec = CsvRecorder(os.path.join(d, f"ours{i}.csv"))
            r2 = simulate(spec, stop=stop, step=step, algorithm="jacobi", recorder=rec)
            t0 = time.perf_counter()
            rec.commit(r2)
            t["ours, CSV"].append(r2.wall_time - setup + time.perf_counter() - t0)
            if not (r.ok and r2.ok):
                print(f"co-simulation (jacobi) failed: {r.message or r2.message}")
                return
            try:
                t["libcosim, no observer"].append(run(spec.path, stop, None, step))
                with tempfile.TemporaryDirectory(dir=d) as o:
                    t["libcosim, file observer"].append(run(spec.path, stop, o, step))
            except CosimError as exc:
                print(f"libcosim: {exc}")
                return
    print(f"our master and libcosim on the same FMUs (Jacobi, {repeats} interleaved repeats; {_load()}):")
    for k, v in t.items():
        print(f"  {k:<26} {_spread(v)} s")
    r_bare = [b / a for a, b in zip(t["ours, no file"], t["libcosim, no observer"])]
    r_file = [b / a for a, b in zip(t["ours, CSV"], t["libcosim, file observer"])]
    print(f"  libcosim / ours, no file output:  {verdict(r_bare, 2.0, False)}")
    print(f"  libcosim / ours, with file output: {verdict(r_file, 2.0, False)}")


def sweep_main(runs: int = 64, stop: float = 10.0, step: float = 1e-3, worker_counts=(1, 2)) -> int:
    """``cosim bench --sweep``: the same ``runs`` walks on a local Dask cluster of 1 and of 2 workers.

    Prints the makespans, the parallel efficiency T1 / (2 T2) against the 85 % target, the spread of
    the per-run times in each configuration, the time per run spent outside the task (scheduling,
    transfer, idle: W x makespan - sum of task times, per run), the time inside the task outside
    ``simulate`` (metrics, packing the row), and the load average of the machine around each phase.
    """
    import os
    from cosim import load_system
    from .scenario import WALKING_SSD, ensure_fmus
    from .sweep import Cluster, FmuRunner, build_cases, design, Distribution, run_sweep

    ensure_fmus()
    spec = load_system(str(WALKING_SSD))
    # distinct cases (the engine refuses duplicates): the link mass within +-2 %
    points = design((), [("plant.m", Distribution("uniform", (1.96, 2.04)))], n=runs, seed=0)
    cases = build_cases(spec, points, {}, {"stop": stop, "step": step}, ["walking"], 2.0)
    warm = build_cases(spec, [{"plant.m": 2.0 + 1e-3 * i} for i in range(max(worker_counts))], {},
                       {"stop": 0.05, "step": step}, ["walking"], 0.0)
    print(f"sweep benchmark: {runs} walks of {stop:g} s at {step * 1e3:g} ms (walking metrics), "
          f"local Dask cluster, one single-threaded worker process per worker; {os.cpu_count()} cores")
    res = {}
    for w in worker_counts:
        la0 = os.getloadavg()
        with Cluster(workers=w) as cl:
            run_sweep(warm[:w], FmuRunner({"system": spec}), metrics=["walking"], transient=0.0,
                      cluster=cl, progress=False)            # imports and FMU loading, not timed
            r = run_sweep(cases, FmuRunner({"system": spec}), metrics=["walking"], cluster=cl, progress=False)
        la1 = os.getloadavg()
        t = r.table
        if (t["status"] != "ok").any():
            print(f"  {w} worker(s): {int((t['status'] != 'ok').sum())} runs failed: {t['message'].iloc[0]}")
            return 1
        res[w] = (r.wall_time, t["wall_time"].to_numpy(), t["task_time"].to_numpy(), la0, la1)
    import numpy as np
    for w, (mk, wall, task, la0, la1) in res.items():
        p10, p50, p90 = np.percentile(wall, [10, 50, 90])
        outside = (w * mk - task.sum()) / runs
        print(f"  {w} worker(s): makespan {mk:6.2f} s, {runs / mk:5.2f} runs/s; per run simulate "
              f"median {p50:.3f} s (p10-p90 {p10:.3f}-{p90:.3f}); in task, outside simulate "
              f"{np.median(task - wall) * 1e3:.0f} ms; Dask outside the task {outside * 1e3:.0f} ms/run; "
              f"load average {la0[0]:.2f} -> {la1[0]:.2f}")
    if 1 in res and 2 in res:
        t1, t2 = res[1][0], res[2][0]
        eff = t1 / (2 * t2)
        slow = np.median(res[2][1]) / np.median(res[1][1])
        print(f"  parallel efficiency T1 / (2 T2) = {eff * 100:.1f} %  (target >= 85 %: "
              f"{'met' if eff >= 0.85 else 'MISSED'}); a run on 2 workers takes {slow:.2f}x its time on 1 "
              f"(median), so the cores, not Dask, set the efficiency when that ratio is above 1")
    return 0
