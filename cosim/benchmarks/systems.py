"""The coupling benchmarks as systems: write their ``.ssd``, run them, measure the error.

``BENCHMARKS`` names each system: its components (instance name, benchmark FMU, parameter
bindings), connections, default stop time and step, and the analytic solution it is checked
against (``cosim.benchmarks.analytic``). In one call:

    from cosim.benchmarks import systems
    r = systems.run("dualmass", algorithm="jacobi", step=0.0125)
    r.error, r.do_steps          # max-norm error over the whole trajectory, doStep calls

``run`` builds the FMUs (once per folder), writes the ``.ssd``, runs it with
``cosim.master.simulate`` recording every step, and compares every compared column with the
exact solution at every recorded time: ``error = max_t max_var |sim - exact|`` (the whole
trajectory, not the end point: end points at a common period super-converge);
``error_positions`` the same over the positions alone (the issue's figures are those). ``do_steps`` is
the sum over the FMUs of their ``n_doStep`` output at the end (every doStep call, discarded and
rolled-back ones included). ``sweep`` runs a list of steps and gives the observed orders
``log(e_i / e_{i+1}) / log(H_i / H_{i+1})``.
"""
from __future__ import annotations

import inspect
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple
from xml.sax.saxutils import quoteattr

import numpy as np

from . import CALLS, MODELS, analytic, build
from ..errors import ConfigError


@dataclass(frozen=True)
class Benchmark:
    name: str
    description: str
    components: Tuple[Tuple[str, str, Mapping[str, float]], ...]   # (instance, model, bindings)
    connections: Tuple[Tuple[str, str, str, str], ...]             # (from inst, output, to inst, input)
    stop: float
    step: float
    reference: Optional[Callable] = None       # t -> {column: exact values}
    compared: Tuple[str, ...] = ()             # the columns the error is taken over
    positions: Tuple[str, ...] = ()            # the subset error_positions is taken over (the figures)


_DUALMASS_WIRES = (("s1", "x1", "s2", "x1"), ("s1", "v1", "s2", "v1"), ("s2", "F", "s1", "F"))
_DM_COLS = ("s1.x1", "s1.v1", "s2.x2", "s2.v2")

BENCHMARKS: Dict[str, Benchmark] = {b.name: b for b in (
    Benchmark("dualmass", "dual-mass oscillator, force-displacement split (S2 has direct feedthrough)",
              (("s1", "dualmass_s1", {}), ("s2", "dualmass_s2", {})), _DUALMASS_WIRES, 10.0, 0.0125,
              analytic.dualmass, _DM_COLS, ("s1.x1", "s2.x2")),
    Benchmark("springs", "two masses, three springs, displacement-displacement split (each FMU has the "
              "coupling spring; S2 reports its energy); total energy E1 + E2",
              (("s1", "springs_s1", {}), ("s2", "springs_s2", {})),
              (("s1", "u1", "s2", "u1"), ("s2", "u2", "s1", "u2")), 10.0, 0.01, analytic.springs,
              ("s1.u1", "s1.v1", "s2.u2", "s2.v2"), ("s1.u1", "s2.u2")),
    Benchmark("discard", "the dual-mass oscillator with an S1 that discards steps longer than "
              "h_max_accepted = 0.01 s", (("s1", "dualmass_s1_discard", {}), ("s2", "dualmass_s2", {})),
              _DUALMASS_WIRES, 10.0, 0.0125, analytic.dualmass, _DM_COLS, ("s1.x1", "s2.x2")),
    Benchmark("loop", "algebraic loop of gain alpha beta = -1.5 (S1: x' = -x + u, y = x + alpha u; S2: y = beta u)",
              (("s1", "loop_s1", {}), ("s2", "loop_s2", {})),
              (("s1", "y", "s2", "u"), ("s2", "y", "s1", "u")), 10.0, 0.01, analytic.loop, ("s1.x", "s1.y")),
    Benchmark("linloop", "linear loop x1 = 1 - x3, x3 = (1 - x1)/2 (two pure-feedthrough FMUs)",
              (("a", "linloop_a", {}), ("b", "linloop_b", {})),
              (("a", "y", "b", "u"), ("b", "y", "a", "u")), 1.0, 0.1,
              lambda t, p=None: {k: np.full_like(np.asarray(t, dtype=float), v) for k, v in analytic.linloop(p).items()},
              ("a.y", "b.y")),
    Benchmark("quartercar", "quarter car, road step 0.1 m at t = 0; the chassis outputs displacement "
              "and velocity, the wheel the suspension force (feedthrough): the slow variables are held",
              (("chassis", "quartercar_chassis_d", {}), ("wheel", "quartercar_wheel_f", {})),
              (("chassis", "x_c", "wheel", "x_c"), ("chassis", "v_c", "wheel", "v_c"),
               ("wheel", "F", "chassis", "F")), 3.0, 1e-3, analytic.quartercar,
              ("wheel.x_w", "wheel.v_w", "chassis.x_c", "chassis.v_c"), ("wheel.x_w", "chassis.x_c")),
    Benchmark("quartercar_wd", "quarter car, the other split: the wheel outputs displacement and velocity, "
              "the chassis the suspension force (feedthrough): the fast variables are held",
              (("wheel", "quartercar_wheel_d", {}), ("chassis", "quartercar_chassis_f", {})),
              (("wheel", "x_w", "chassis", "x_w"), ("wheel", "v_w", "chassis", "v_w"),
               ("chassis", "F", "wheel", "F")), 3.0, 1e-3, analytic.quartercar,
              ("wheel.x_w", "wheel.v_w", "chassis.x_c", "chassis.v_c"), ("wheel.x_w", "chassis.x_c")),
)}


def _fmt(v: float) -> str:
    return repr(float(v))


def ssd_text(b: Benchmark, fmu_dir, step: Optional[float] = None, stop: Optional[float] = None,
             algorithm: str = "gauss-seidel", params: Optional[Mapping[str, Mapping[str, float]]] = None) -> str:
    """The SSP 1.0 SystemStructureDescription of ``b`` with FMU sources ``fmu_dir/<model>.fmu``
    (absolute) and ``params`` ({instance: {parameter: value}}) bound over the benchmark's own."""
    q = quoteattr
    step = b.step if step is None else step
    stop = b.stop if stop is None else stop
    L = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<!-- Written by cosim.benchmarks.systems ({b.name}): {b.description}. -->',
         f'<ssd:SystemStructureDescription version="1.0" name={q(b.name)}',
         '    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"',
         '    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"',
         '    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"',
         '    xmlns:cosim="urn:cosim">',
         f'  <ssd:System name={q(b.name)}>', '    <ssd:Elements>']
    for inst, model, bound in b.components:
        m = MODELS[model]
        src = os.path.abspath(os.path.join(str(fmu_dir), model + ".fmu"))
        L.append(f'      <ssd:Component name={q(inst)} type="application/x-fmu-sharedlibrary" source={q(src)}>')
        L.append('        <ssd:Connectors>')
        for u in m.inputs:
            L.append(f'          <ssd:Connector name={q(u.name)} kind="input"><ssc:Real/></ssd:Connector>')
        for o in [s.name for s in m.states] + [o.var.name for o in m.outputs] + [e.var.name for e in m.energies]:
            L.append(f'          <ssd:Connector name={q(o)} kind="output"><ssc:Real/></ssd:Connector>')
        L.append('        </ssd:Connectors>')
        values = dict(bound)
        values.update((params or {}).get(inst, {}))
        if values:
            L += ['        <ssd:ParameterBindings>', '          <ssd:ParameterBinding>',
                  '            <ssd:ParameterValues>',
                  f'              <ssv:ParameterSet version="1.0" name={q(inst)}>', '                <ssv:Parameters>']
            L += [f'                  <ssv:Parameter name={q(k)}><ssv:Real value="{_fmt(v)}"/></ssv:Parameter>'
                  for k, v in values.items()]
            L += ['                </ssv:Parameters>', '              </ssv:ParameterSet>',
                  '            </ssd:ParameterValues>', '          </ssd:ParameterBinding>',
                  '        </ssd:ParameterBindings>']
        L.append('      </ssd:Component>')
    L += ['    </ssd:Elements>', '    <ssd:Connections>']
    L += [f'      <ssd:Connection startElement={q(a)} startConnector={q(o)} endElement={q(c)} endConnector={q(i)}/>'
          for a, o, c, i in b.connections]
    L += ['    </ssd:Connections>', '  </ssd:System>',
          f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{_fmt(stop)}">',
          '    <ssd:Annotations>', '      <ssc:Annotation type="org.cosim.master">',
          f'        <cosim:Settings stepSize="{_fmt(step)}" algorithm={q(algorithm)}/>',
          '      </ssc:Annotation>', '    </ssd:Annotations>', '  </ssd:DefaultExperiment>',
          '</ssd:SystemStructureDescription>', '']
    return "\n".join(L)


def benchmark(name: str) -> Benchmark:
    if name not in BENCHMARKS:
        raise ConfigError([f"no benchmark named {name!r} (expected one of {', '.join(BENCHMARKS)})"])
    return BENCHMARKS[name]


def build_fmus(name: str, fmu_dir) -> Dict[str, Path]:
    """Build the FMUs benchmark ``name`` needs into ``fmu_dir`` (those not there yet)."""
    out = {}
    for _, model, _ in benchmark(name).components:
        p = Path(fmu_dir) / f"{model}.fmu"
        out[model] = p if p.exists() else build(model, fmu_dir)
    return out


def write_ssd(name: str, folder, fmu_dir=None, **kw) -> Path:
    """Write ``folder/<name>.ssd`` (building its FMUs into ``fmu_dir``, default ``folder``);
    keyword arguments as :func:`ssd_text`."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fmu_dir = folder if fmu_dir is None else Path(fmu_dir)
    build_fmus(name, fmu_dir)
    path = folder / f"{name}.ssd"
    path.write_text(ssd_text(benchmark(name), fmu_dir, **kw))
    return path


def write_all(folder, fmu_dir=None) -> Dict[str, Path]:
    return {n: write_ssd(n, folder, fmu_dir) for n in BENCHMARKS}


@dataclass
class BenchResult:
    name: str
    algorithm: str
    step: float
    options: Dict[str, object]
    status: str
    message: str
    error: float                       # max over the recorded rows and compared columns of |sim - exact| (a failed run: the rows it has)
    errors: Dict[str, float]           # per column
    error_positions: float             # max over the benchmark's positions (NaN if it has none)
    do_steps: int                      # doStep calls of all FMUs (n_doStep at the end)
    macro_steps: int                   # communication steps the master reports
    time: np.ndarray = field(repr=False, default=None)
    columns: Dict[str, np.ndarray] = field(repr=False, default_factory=dict)


_FOLDER: Dict[str, str] = {}


def _default_folder() -> str:
    if "d" not in _FOLDER:
        import atexit
        import shutil
        _FOLDER["d"] = tempfile.mkdtemp(prefix="cosim_benchmarks_")
        atexit.register(shutil.rmtree, _FOLDER["d"], True)     # the process's folder, not left behind
    return _FOLDER["d"]


def run(name: str, algorithm: str = "gauss-seidel", step: Optional[float] = None,
        stop: Optional[float] = None, options: Optional[Mapping[str, object]] = None,
        params: Optional[Mapping[str, Mapping[str, float]]] = None, folder=None,
        fmu_dir=None) -> BenchResult:
    """Build benchmark ``name``, run it with ``algorithm`` at ``step`` (default: the
    benchmark's), return the error against the analytic solution and the doStep count.

    ``options``: the algorithm's options, passed to ``cosim.master.simulate`` as
    ``algorithm_options`` (a master whose simulate() has no such argument refuses them with a
    ConfigError). ``params``: {instance: {parameter: value}} bound in the .ssd; the analytic
    solution gets the same values (instance prefixes dropped). ``folder``: where the .ssd
    (and, unless ``fmu_dir``, the FMUs) go; default a temporary folder shared by the process."""
    from ..master import simulate
    from ..ssp import load_system
    b = benchmark(name)
    step = b.step if step is None else float(step)
    stop = b.stop if stop is None else float(stop)
    if not (step > 0 and math.isfinite(step)):
        raise ConfigError([f"step must be a positive number, got {step!r}"])
    folder = Path(folder or _default_folder())
    ssd = write_ssd(name, folder, fmu_dir, step=step, stop=stop, algorithm=algorithm, params=params)
    kw = {}
    if options:
        if "algorithm_options" not in inspect.signature(simulate).parameters:
            raise ConfigError([f"options {dict(options)!r}: this master's simulate() takes no algorithm options"])
        kw["algorithm_options"] = dict(options)
    from ..algorithms import ALGORITHMS
    fixed = getattr(ALGORITHMS.get(algorithm), "fixed_step", True)
    # a fixed-step scheme records every step; a variable-step one every step it accepts
    res = simulate(load_system(str(ssd)), algorithm=algorithm, step=step, stop=stop,
                   output_interval=step if fixed else None, **kw)
    cols = list(res.columns)
    data = np.array(res.rows, dtype=float) if res.rows else np.zeros((0, len(cols)))
    t = data[:, 0] if len(data) else np.zeros(0)
    columns = {c: data[:, i] for i, c in enumerate(cols)}
    calls = sum(int(columns[f"{inst}.{CALLS}"][-1]) for inst, _, _ in b.components
                if f"{inst}.{CALLS}" in columns and len(t))
    errors: Dict[str, float] = {}
    if b.reference is not None and len(t):
        ref_params = {}
        for inst_params in (params or {}).values():
            ref_params.update(inst_params)
        exact = b.reference(t, ref_params) if ref_params else b.reference(t)
        for c in b.compared:
            d = np.abs(columns[c] - exact[c])
            errors[c] = float(np.max(d)) if np.all(np.isfinite(d)) else math.inf
    err = max(errors.values()) if errors else math.nan
    pos = max(errors[c] for c in b.positions) if errors and b.positions else math.nan
    return BenchResult(name, algorithm, step, dict(options or {}), res.status, res.message, err, errors,
                       pos, calls, res.steps, t, columns)


def observed_orders(steps: Sequence[float], errors: Sequence[float]) -> List[float]:
    """p_i = log(e_i / e_{i+1}) / log(H_i / H_{i+1}) for consecutive steps of a sweep."""
    return [math.log(errors[i] / errors[i + 1]) / math.log(steps[i] / steps[i + 1])
            for i in range(len(steps) - 1)]


def sweep(name: str, algorithm: str, steps: Sequence[float], **kw) -> Tuple[List[BenchResult], List[float]]:
    """Run ``name`` at each step; return the results and the observed orders between them."""
    results = [run(name, algorithm, h, **kw) for h in steps]
    return results, observed_orders(list(steps), [r.error for r in results])


def energy_drift(r: BenchResult, instances: Sequence[str] = ("s1", "s2")) -> float:
    """max_t |E(t) - E(0)| of the total energy (the FMUs' E outputs summed), for ``springs``."""
    E = sum(v for c, v in r.columns.items() if c.split(".")[0] in instances and c.split(".")[1].startswith("E"))
    return float(np.max(np.abs(E - E[0])))


# the current master's table (docs/benchmarks.md): python -m cosim.benchmarks.systems
TABLE = (("dualmass", (0.025, 0.0125, 0.00625, 0.003125)), ("springs", (0.01, 0.001)),
         ("quartercar", (5e-3, 2.5e-3, 1e-3)), ("quartercar_wd", (1e-3, 5e-4)), ("loop", (0.01,)), ("linloop", (0.1,)), ("discard", (0.0125, 0.01)))


def table(algorithms: Sequence[str] = ("jacobi", "gauss-seidel"), rows=TABLE, folder=None,
          out=print) -> List[BenchResult]:
    """Run every benchmark of ``rows`` under each algorithm and print one line per run:
    the max-norm error over the compared columns, the doStep calls, the status; for
    springs the total energy drift; observed orders between consecutive steps."""
    results = []
    out(f"{'benchmark':<11} {'algorithm':<13} {'H':>9} {'error':>10} {'doSteps':>8}  notes")
    for name, steps in rows:
        for alg in algorithms:
            errs = []
            for h in steps:
                r = run(name, alg, h, folder=folder)
                results.append(r)
                errs.append(r.error)
                note = r.status if r.status != "ok" else ""
                if r.status != "ok":
                    note += ": " + r.message[:90]
                if name == "springs" and r.status == "ok":
                    note += f"energy drift {energy_drift(r):.3g} J"
                if name in ("dualmass", "quartercar", "quartercar_wd") and r.status == "ok":
                    note += f"positions {r.error_positions:.4g}"
                err = f"{r.error:>10.4g}" if r.status == "ok" else f"{'-':>10}"
                out(f"{name:<11} {alg:<13} {h:>9g} {err} {r.do_steps:>8d}  {note}")
            good = [e for e, r in zip(errs, results[-len(errs):]) if r.status == "ok" and math.isfinite(e) and e > 0]
            if len(good) == len(errs) > 1:
                out(f"{'':<11} {alg:<13} observed orders {', '.join('%.3f' % p for p in observed_orders(list(steps), errs))}")
    return results


if __name__ == "__main__":
    table()
