"""Benchmark of the walking co-simulation (``cosim bench``): measures and prints, asserts nothing.

Runs, interleaved ``repeats`` times, (a) the three FMUs in the master and
(b) the same loop in-process without FMI, and prints medians, the real-time
factor, their ratio, and the cost per communication step of each FMU
(set inputs + doStep + get outputs, from one extra profiled run); then the
same .ssd in our master (Jacobi) and in libcosim, if libcosimpy is installed.
"""
from __future__ import annotations

import statistics
import time


def main(repeats: int = 5, stop: float = 10.0, step: float = 1e-3) -> int:
    from cosim import load_system, simulate
    from legsea_core.closed_loop import simulate as in_process
    from .scenario import WALKING_SSD, ensure_fmus

    if repeats < 1:
        raise ValueError(f"`repeats` must be at least 1, got {repeats!r}")
    ensure_fmus()
    spec = load_system(str(WALKING_SSD))
    n = int(round(stop / step))
    fmu_t, ip_t = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = simulate(spec, stop=stop, step=step)
        fmu_t.append(time.perf_counter() - t0)
        if not r.ok:
            print(f"co-simulation failed: {r.message}")
            return 1
        t0 = time.perf_counter()
        in_process(step=step, stop=stop)
        ip_t.append(time.perf_counter() - t0)
    prof = simulate(spec, stop=stop, step=step, profile=True)
    mf, mi = statistics.median(fmu_t), statistics.median(ip_t)
    print(f"walking scenario: {stop:g} s simulated, step {step * 1e3:g} ms, {n} steps, "
          f"{repeats} interleaved repeats (median; min-max)")
    print(f"  FMU co-simulation (fmpy master): {mf:.3f} s  ({min(fmu_t):.3f}-{max(fmu_t):.3f})  "
          f"real-time factor {stop / mf:.1f}x")
    print(f"  in-process, no FMI:              {mi:.3f} s  ({min(ip_t):.3f}-{max(ip_t):.3f})  "
          f"real-time factor {stop / mi:.1f}x")
    print(f"  ratio FMU / in-process:          {mf / mi:.2f}")
    print("  cost per communication step (profiled run, includes timer overhead):")
    total = 0.0
    for name, c in prof.step_cost.items():
        total += c
        print(f"    {name:<12} {c * 1e6:7.1f} us")
    prof_step = prof.wall_time / n
    print(f"    master and recording {(prof_step - total) * 1e6:7.1f} us "
          f"(of {prof_step * 1e6:.1f} us per step in that run; median unprofiled {mf / n * 1e6:.1f} us)")
    target = 20.0
    print(f"  target >= {target:g}x real time at 1 ms: {'met' if stop / mf >= target else 'NOT met'}")
    _native(repeats, stop, step)
    _libcosim(spec, repeats, stop, step)
    return 0


def _native(repeats: int, stop: float, step: float) -> None:
    """The walking scenario with the Python plant and with the C plant, interleaved."""
    from cosim import load_system, simulate
    from . import ROOT
    specs = {k: load_system(str(ROOT / "scenarios" / f)) for k, f in
             (("python plant", "walking.ssd"), ("native plant", "walking_native.ssd"))}
    times = {k: [] for k in specs}
    for _ in range(repeats):
        for k, sp in specs.items():
            t0 = time.perf_counter()
            r = simulate(sp, stop=stop, step=step)
            times[k].append(time.perf_counter() - t0)
            if not r.ok:
                print(f"{k}: failed: {r.message}")
                return
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"walking scenario with the Python plant and with the C plant ({repeats} interleaved repeats, median):")
    for k in specs:
        prof = simulate(specs[k], stop=stop, step=step, profile=True).step_cost
        costs = ", ".join(f"{n} {c * 1e6:.1f} us" for n, c in prof.items())
        print(f"  {k}: {med[k]:.3f} s, real-time factor {stop / med[k]:.1f}x; per step: {costs}")
    print(f"  ratio native / python: {med['native plant'] / med['python plant']:.2f}")


def _libcosim(spec, repeats: int, stop: float, step: float) -> None:
    """Our master against libcosim on the same .ssd, FMUs and step, interleaved."""
    import tempfile
    from cosim import simulate
    from cosim.errors import CosimError
    from cosim.libcosim import run
    try:
        import libcosimpy  # noqa: F401  (only: is it installed?)
    except ImportError:
        print("libcosim: libcosimpy not installed, skipped")
        return
    ours, lc_rec, lc_bare = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = simulate(spec, stop=stop, step=step, algorithm="jacobi")
        ours.append(time.perf_counter() - t0)
        if not r.ok:
            print(f"co-simulation (jacobi) failed: {r.message}")
            return
        try:
            with tempfile.TemporaryDirectory() as d:
                lc_rec.append(run(spec.path, stop, d, step))
            lc_bare.append(run(spec.path, stop, None, step))
        except CosimError as exc:
            print(f"libcosim: {exc}")
            return
    mo, mr, mb = (statistics.median(x) for x in (ours, lc_rec, lc_bare))
    print(f"walking scenario in our master and in libcosim (same FMUs, Jacobi, step {step * 1e3:g} ms, "
          f"{repeats} interleaved repeats, median):")
    print(f"  cosim (fmpy), rows kept in memory:        {mo:.3f} s")
    print(f"  libcosim, file observer (every variable): {mr:.3f} s   ratio libcosim/cosim {mr / mo:.2f}")
    print(f"  libcosim, no observer:                    {mb:.3f} s   ratio libcosim/cosim {mb / mo:.2f}")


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
