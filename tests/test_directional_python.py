"""Directional derivatives of the Python FMUs (pythonfmu FMI 2 and pythonfmu3 FMI 3), through the
self-loading shim's GetDirectionalDerivative (src/pyshim/legsea_pyshim_slaves.h): the controller's
exact by complex step (legsea_core.complexstep), the plant's zero; checked against central
differences through fmpy, against the C controller at the same point, and in the C hosts (no Python
in the process but the shim's)."""
from __future__ import annotations

import gc
import math
import re
import shutil
import subprocess
import sys
import zipfile

import pytest

from test_directional import CASES, INPUTS

CTRL = "MracBacksteppingController"


class _Fmu:
    """An FMI 2 or FMI 3 co-simulation slave through fmpy, with one setter/getter for both."""

    def __init__(self, path, name):
        from fmpy import extract, read_model_description
        self.md = read_model_description(str(path))
        self.fmi3 = self.md.fmiVersion.startswith("3")
        self.tmp = extract(str(path))
        if self.fmi3:
            from fmpy.fmi3 import FMU3Slave as Slave
        else:
            from fmpy.fmi2 import FMU2Slave as Slave
        self.s = Slave(guid=self.md.guid, unzipDirectory=self.tmp,
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate()
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outs = [v.name for v in self.md.modelVariables if v.causality == "output"]

    def init(self, reals=(), strings=()):
        if self.fmi3:
            self.s.enterInitializationMode(startTime=0.0)
        else:
            self.s.setupExperiment(startTime=0.0)
            self.s.enterInitializationMode()
        for k, v in dict(reals).items():
            self.set({k: v})
        for k, v in dict(strings).items():
            self.s.setString([self.vr[k]], [v])

    def set(self, values):
        (self.s.setFloat64 if self.fmi3 else self.s.setReal)([self.vr[k] for k in values], list(values.values()))

    def get(self, names):
        return (self.s.getFloat64 if self.fmi3 else self.s.getReal)([self.vr[k] for k in names])

    def dd(self, unknowns, knowns, seed):
        return self.s.getDirectionalDerivative([self.vr[k] for k in unknowns], [self.vr[k] for k in knowns], seed)

    def central(self, name, base, e):
        self.set({name: base + e})
        yp = self.get(self.outs)
        self.set({name: base - e})
        ym = self.get(self.outs)
        self.set({name: base})
        return [(a - b) / (2 * e) for a, b in zip(yp, ym)]

    def close(self):
        try:
            self.s.terminate()
        finally:
            self.s.freeInstance()
            shutil.rmtree(self.tmp, ignore_errors=True)


def _fmu(built_fmus, fmi, name):
    return built_fmus / "fmi3" / f"{name}.fmu" if fmi == 3 else built_fmus / f"{name}.fmu"


def _u(t):
    return {"r": 0.3 * math.sin(3 * t), "r_dot": 0.9 * math.cos(3 * t), "r_ddot": -2.7 * math.sin(3 * t),
            "x1": 0.25 * math.sin(3 * t + 0.1), "x2": 0.8 * math.cos(3 * t + 0.2), "z1": 1.5 + t,
            "z2": 3.0 * math.cos(5 * t), "r_dddot": -8.1 * math.cos(3 * t)}


def _walk(f, n=40, h=1e-3):
    """39 steps on a trajectory (the gains, the memory and the filter move), then a new sample
    with the inputs off the grid (+1e-3): the point the derivatives are taken at, as in test_directional."""
    f.s.exitInitializationMode()
    u = {}
    for k in range(1, n):
        t = k * h
        u = _u(t)
        f.set(u)
        f.s.doStep(t - h, h)
    u = {k: v + 1e-3 for k, v in u.items()}
    f.set(u)
    return u


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("case", list(CASES))
def test_python_controller_derivatives_are_the_finite_differences(built_fmus, fmi, case):
    reals, strings = CASES[case]
    f = _Fmu(_fmu(built_fmus, fmi, CTRL), "py")
    try:
        f.init(reals, strings)
        u0 = _u(0.0137)         # in initialization mode too: the outputs' point (no sample before)
        f.set(u0)
        for name in INPUTS:
            dd = f.dd(f.outs, [name], [1.0])
            fd = f.central(name, u0[name], 1e-6 * max(1.0, abs(u0[name])))
            for o, a, b in zip(f.outs, dd, fd):
                assert a == pytest.approx(b, rel=1e-5, abs=1e-6 * (1 + abs(b))), ("init", case, o, name, a, b)
        u = _walk(f)
        worst = 0.0
        for name in INPUTS:
            dd = f.dd(f.outs, [name], [1.0])
            fd = f.central(name, u[name], 1e-6 * max(1.0, abs(u[name])))
            for o, a, b in zip(f.outs, dd, fd):
                assert a == pytest.approx(b, rel=1e-5, abs=1e-6 * (1 + abs(b))), (case, o, name, a, b)
                worst = max(worst, abs(a))
        assert worst > 1.0      # not all zero: U_eq depends on x1, x2, z1, z2
        # a direction is the weighted sum of its columns (linearity in the seed)
        seed = [0.3, -1.0, 2.0, 0.5, -0.7, 1.1, 0.2, 0.4]
        dd = f.dd(f.outs, INPUTS, seed)
        cols = [f.dd(f.outs, [k], [1.0]) for k in INPUTS]
        for i in range(len(f.outs)):
            assert dd[i] == pytest.approx(sum(w * c[i] for w, c in zip(seed, cols)), rel=1e-12, abs=1e-12)
        # knowns must be inputs, unknowns outputs; the instance goes on afterwards
        with pytest.raises(Exception):
            f.dd(["U_eq"], ["k1"], [1.0])
        with pytest.raises(Exception):
            f.dd(["x1"], ["x2"], [1.0])
        assert f.dd(["U_eq"], ["x1"], [1.0]) == [cols[INPUTS.index("x1")][0]]
    finally:
        f.close()


@pytest.mark.parametrize("case", list(CASES))
def test_the_python_and_the_c_controller_have_the_same_derivatives(built_fmus, case):
    """The same point (trajectory, parameters) in the Python FMU and in the C FMU: the two complex-step
    evaluations (legsea_core.complexstep, legsea_mrac_eval.h) agree to rounding."""
    reals, strings = CASES[case]
    py = _Fmu(built_fmus / f"{CTRL}.fmu", "py")
    c = _Fmu(built_fmus / f"{CTRL}Native.fmu", "c")
    try:
        for f in (py, c):
            f.init(reals, strings)
            _walk(f)
        for name in INPUTS:
            a, b = py.dd(py.outs, [name], [1.0]), c.dd(c.outs, [name], [1.0])
            assert py.outs == c.outs
            for o, x, y in zip(py.outs, a, b):
                assert x == pytest.approx(y, rel=1e-12, abs=1e-12 * (1 + abs(y))), (case, o, name, x, y)
    finally:
        py.close()
        c.close()


@pytest.mark.parametrize("fmi", [2, 3])
def test_python_plant_derivatives_are_zero_and_so_are_the_differences(built_fmus, fmi):
    f = _Fmu(_fmu(built_fmus, fmi, "LegSeaPlant"), "p")
    try:
        f.init()
        dd0 = f.dd(f.outs, ["U_eq", "tau_D"], [1.0, 1.0])
        f.s.exitInitializationMode()
        f.set({"U_eq": 0.4, "tau_D": 0.1})
        f.s.doStep(0.0, 1e-3)
        for name, base in (("U_eq", 0.4), ("tau_D", 0.1)):
            dd = f.dd(f.outs, [name], [1.0])
            fd = f.central(name, base, 1e-3)
            assert dd == [0.0] * len(f.outs) and fd == [0.0] * len(f.outs)
        assert dd0 == [0.0] * len(f.outs)
        with pytest.raises(Exception):
            f.dd(["phi"], ["m"], [1.0])
    finally:
        f.close()


def test_what_declares_directional_derivatives(built_fmus):
    """providesDirectionalDerivative(s)="true" on the shimmed plant and controller, FMI 2 and 3; not on
    the others (whose shim forwards the call to pythonfmu's error); the master reads it."""
    from fmpy import read_model_description
    from cosim.fmumodel import Capabilities, _raw_cs_attributes
    for fmi, names in ((2, ("LegSeaPlant", CTRL, "GaitReference", "PidController", "SignalSource", "NetworkBridge",
                            "SampleDelay", "NoisySensor")),
                       (3, ("LegSeaPlant", CTRL, "GaitReference", "PidController", "SignalSource"))):
        attr = "providesDirectionalDerivatives" if fmi == 3 else "providesDirectionalDerivative"
        for name in names:
            path = _fmu(built_fmus, fmi, name)
            with zipfile.ZipFile(path) as zf:
                xml = zf.read("modelDescription.xml").decode()
            cs = re.search(r"<CoSimulation\b[^>]*>", xml).group(0)
            want = name in ("LegSeaPlant", CTRL)
            assert (f'{attr}="true"' in cs) == want, (fmi, name, cs)
            caps = Capabilities.of(read_model_description(str(path)), _raw_cs_attributes(str(path)))
            assert caps.provides_directional_derivatives == want, (fmi, name)


def test_a_python_fmu_without_the_shim_does_not_declare_them(built_fmus, tmp_path):
    """pythonfmu's own build of the controller has no such attribute; shim.apply adds it only when told
    the slave gives them (cosim build: the declaration's ``directional``)."""
    from legsea_tools import build, shim
    script = (f"from pathlib import Path; from legsea_tools import build; "
              f"from pythonfmu import FmuBuilder; import legsea_tools.resources as r; "
              f"FmuBuilder.build_FMU(r.source(build.SLAVES[{CTRL!r}]), dest=Path({str(tmp_path)!r}), "
              f"project_files=[build._bundled(p) for p in build.BUNDLED])")
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    plain = tmp_path / f"{CTRL}.fmu"
    with zipfile.ZipFile(plain) as zf:
        assert "providesDirectionalDerivative" not in zf.read("modelDescription.xml").decode()
    assert build.provides_directional(CTRL) and build.provides_directional("LegSeaPlant")
    assert not build.provides_directional("PidController") and not build.provides_directional("NetworkBridge")
    other = tmp_path / "other" / f"{CTRL}.fmu"
    other.parent.mkdir()
    shutil.copy(plain, other)
    shim.apply(other, directional=False)
    with zipfile.ZipFile(other) as zf:
        assert "providesDirectionalDerivative" not in zf.read("modelDescription.xml").decode()
    shim.apply(plain, directional=True)
    with zipfile.ZipFile(plain) as zf:
        assert 'providesDirectionalDerivative="true"' in zf.read("modelDescription.xml").decode()
        assert "sources/legsea_pyshim_slaves.h" in zf.namelist()


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_shim_claims_each_instance_and_lets_it_go(built_fmus, fmi):
    """One slave per FMI instance: claimed at instantiation (none left in the registry), a new one at
    Reset (the derivatives at the initial point again), released at FreeInstance (no slave left alive)."""
    import legsea_fmi

    def alive():
        gc.collect()
        return sum(1 for o in gc.get_objects() if type(o).__name__ == CTRL)

    before = alive()
    f = _Fmu(_fmu(built_fmus, fmi, CTRL), "reg")
    try:
        assert alive() == before + 1
        assert legsea_fmi.claim_constructed() is None      # the shim took it
        f.init()
        first = f.dd(f.outs, INPUTS, [1.0] * len(INPUTS))
        _walk(f, n=10)
        moved = f.dd(f.outs, INPUTS, [1.0] * len(INPUTS))
        assert moved != first
        f.s.reset()
        assert alive() == before + 1                        # the old slave released, the new one held
        f.init()
        assert f.dd(f.outs, INPUTS, [1.0] * len(INPUTS)) == first
    finally:
        f.close()
    assert alive() == before


# ------------------------------------------------------------------ a host without Python: the C hosts


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    from cosim.chost import c_compiler, compile_host
    if not c_compiler():
        pytest.skip("no C compiler")
    d = tmp_path_factory.mktemp("ddhosts")
    return {2: compile_host(str(d)), 3: compile_host(str(d), fmi=3)}


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_c_host_gets_the_python_controllers_derivatives(built_fmus, hosts, fmi, tmp_path):
    """fmi2host / fmi3host --directional with an empty environment (the shim loads libpython): the
    derivatives at each communication point are those fmpy gets with the same calls, bit for bit."""
    import numpy as np
    import pandas as pd
    from fmpy import extract
    step, stop = 0.005, 0.05
    t = np.round(np.arange(0.0, stop + 1e-12, step), 12)
    ins = ["r", "r_dot", "x1", "x2", "z1", "z2"]
    table = pd.DataFrame({"time": t, **{k: [_u(x)[k] for x in t] for k in ins}})
    table.to_csv(tmp_path / "in.csv", index=False)
    folder = extract(str(_fmu(built_fmus, fmi, CTRL)), unzipdir=str(tmp_path / "fmu"))
    p = subprocess.run([str(hosts[fmi]), folder, str(tmp_path / "in.csv"), str(tmp_path / "out.csv"),
                        "--step", str(step), "--stop", str(stop), "--directional", str(tmp_path / "dd.csv")],
                       capture_output=True, text=True, env={})
    assert p.returncode == 0, p.stderr
    host = pd.read_csv(tmp_path / "dd.csv")
    f = _Fmu(_fmu(built_fmus, fmi, CTRL), "fmpy")
    rows = []
    try:
        f.init()
        for k, tk in enumerate(t):
            f.set({c: table[c][k] for c in ins})
            if k == 0:
                f.s.exitInitializationMode()
            f.get(f.outs)
            rows.append([tk] + [d for c in ins for d in f.dd(f.outs, [c], [1.0])])
            if k < len(t) - 1:
                f.s.doStep(tk, step)
    finally:
        f.close()
    ref = pd.DataFrame(rows, columns=host.columns)
    assert list(host.columns[1:4]) == ["dU_eq/dr", "dv_x/dr", "dv_1/dr"]
    assert (host.to_numpy() == ref.to_numpy()).all()
    assert abs(host["dU_eq/dx1"]).max() > 1.0
    # a component that provides none: one log line naming it, the host stops (PID: no `directional`)
    pid = extract(str(_fmu(built_fmus, fmi, "PidController")), unzipdir=str(tmp_path / "pid"))
    p = subprocess.run([str(hosts[fmi]), pid, str(tmp_path / "in.csv"), str(tmp_path / "pout.csv"),
                        "--step", str(step), "--stop", str(stop), "--directional", str(tmp_path / "pdd.csv")],
                       capture_output=True, text=True, env={})
    assert p.returncode == 1 and "host: directional derivatives are not provided" in p.stderr, p.stderr


# ------------------------------------------------------------------ the implicit coupling on walking.ssd


def test_the_python_walking_loop_with_the_directional_jacobian(walking_ssd):
    """walking.ssd (the Python FMUs) with jacobian=directional runs (it was refused) and gives the
    solution of the default (differences) run: both converge to tol 1e-10."""
    from cosim.master import simulate
    from cosim.ssp import load_system
    fd = simulate(load_system(str(walking_ssd)), stop=0.5, step=0.01, algorithm="implicit")
    dd = simulate(load_system(str(walking_ssd)), stop=0.5, step=0.01, algorithm="implicit",
                  algorithm_options={"jacobian": "directional", "sweep": "jacobi"})
    assert fd.ok and dd.ok, (fd.message, dd.message)
    assert dd.algorithm["directional_calls"] > 0 and dd.algorithm["jacobians"] > 0
    assert fd.algorithm["directional_calls"] == 0
    for name in ("plant.phi", "controller.U_eq"):
        i = fd.columns.index(name)
        scale = max(1.0, max(abs(r[i]) for r in fd.rows))
        assert max(abs(a[i] - b[i]) for a, b in zip(fd.rows, dd.rows)) < 1e-8 * scale, name


def test_the_directional_jacobian_with_every_fmu_in_a_worker_process(walking_ssd):
    """--isolate: the derivatives are asked of the worker (at the inputs as set there) and the
    run is the in-process run, bit for bit, with the same counters."""
    from cosim.master import simulate
    from cosim.ssp import load_system
    kw = dict(stop=0.2, step=0.01, algorithm="implicit", algorithm_options={"jacobian": "directional"})
    here = simulate(load_system(str(walking_ssd)), **kw)
    there = simulate(load_system(str(walking_ssd)), isolate=True, **kw)
    assert here.ok and there.ok, (here.message, there.message)
    assert there.algorithm["directional_calls"] == here.algorithm["directional_calls"] > 0
    assert list(there.rows) == list(here.rows)
