"""Directional derivatives of our C FMUs (fmi2GetDirectionalDerivative, fmi3GetDirectionalDerivative)
against central finite differences through fmpy, and the implicit coupling's Jacobian from them
(the Python FMUs': tests/test_directional_python.py).

The controller's are exact by complex step (src/controller_fmu/legsea_mrac_eval.h), the plant's are
zero (no feedthrough); both are compared with what the FMU's outputs do when an input moves."""
from __future__ import annotations

import math
import shutil

import pytest

from cosim.master import simulate


INPUTS = ("r", "r_dot", "r_ddot", "x1", "x2", "z1", "z2", "r_dddot")


def _slave(path, name):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(path))
    tmp = extract(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=tmp, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    return s, vr, outs, md, tmp


def _central(s, vr, outs, name, base, e):
    s.setReal([vr[name]], [base + e])
    yp = s.getReal([vr[o] for o in outs])
    s.setReal([vr[name]], [base - e])
    ym = s.getReal([vr[o] for o in outs])
    s.setReal([vr[name]], [base])
    return [(a - b) / (2 * e) for a, b in zip(yp, ym)]


# the default, and options that take the robust, projected, tracking and filtered branches
CASES = {
    "default": ({}, {}),
    "robust": ({"dead_zone": 1e-4, "sigma_mod": 0.05, "e_mod": 0.1, "sigma_switch": 0.1,
                "sigma_switch_M0": 0.01}, {"projection": "smooth", "derivative_mode": "filtered"}),
    "model-eq30": ({}, {"derivative_mode": "model", "f2_mode": "eq30"}),
    "tracking": ({"Am11": 0.0, "Am12": 1.0, "Am21": -400.0, "Am22": -40.0, "Bm_1": 0.0, "Bm_2": 400.0},
                 {"tracking": "prefilter"}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_c_controller_derivatives_are_the_finite_differences(built_fmus, case):
    reals, strings = CASES[case]
    s, vr, outs, md, tmp = _slave(built_fmus / "MracBacksteppingControllerNative.fmu", "c")
    assert md.coSimulation.providesDirectionalDerivative
    try:
        s.setupExperiment(startTime=0.0)
        for k, v in reals.items():
            s.setReal([vr[k]], [v])
        for k, v in strings.items():
            s.setString([vr[k]], [v])
        s.enterInitializationMode()
        s.exitInitializationMode()
        h = 1e-3
        u = {}
        for n in range(1, 40):         # a trajectory: the gains, the memory and the filter move
            t = n * h
            u = {"r": 0.3 * math.sin(3 * t), "r_dot": 0.9 * math.cos(3 * t), "r_ddot": -2.7 * math.sin(3 * t),
                 "x1": 0.25 * math.sin(3 * t + 0.1), "x2": 0.8 * math.cos(3 * t + 0.2), "z1": 1.5 + t,
                 "z2": 3.0 * math.cos(5 * t), "r_dddot": -8.1 * math.cos(3 * t)}
            s.setReal([vr[k] for k in INPUTS], [u[k] for k in INPUTS])
            s.doStep(t - h, h)
        s.setReal([vr[k] for k in INPUTS], [u[k] + 1e-3 for k in INPUTS])   # a new sample, inputs off the grid
        u = {k: u[k] + 1e-3 for k in INPUTS}
        worst = 0.0
        for name in INPUTS:
            dd = s.getDirectionalDerivative([vr[o] for o in outs], [vr[name]], [1.0])
            fd = _central(s, vr, outs, name, u[name], 1e-6 * max(1.0, abs(u[name])))
            for o, a, b in zip(outs, dd, fd):
                assert a == pytest.approx(b, rel=1e-5, abs=1e-6 * (1 + abs(b))), (case, o, name, a, b)
                worst = max(worst, abs(a))
        assert worst > 1.0      # not all zero: U_eq depends on x1, x2, z1, z2
        # a direction is the sum of its partials (linearity in the seed)
        seed = [0.3, -1.0, 2.0, 0.5, -0.7, 1.1, 0.2, 0.4]
        dd = s.getDirectionalDerivative([vr[o] for o in outs], [vr[k] for k in INPUTS], seed)
        cols = [s.getDirectionalDerivative([vr[o] for o in outs], [vr[k]], [1.0]) for k in INPUTS]
        for i in range(len(outs)):
            assert dd[i] == pytest.approx(sum(w * c[i] for w, c in zip(seed, cols)), rel=1e-12, abs=1e-12)
        # knowns must be inputs, unknowns outputs
        with pytest.raises(Exception):
            s.getDirectionalDerivative([vr["U_eq"]], [vr["k1"]], [1.0])
        with pytest.raises(Exception):
            s.getDirectionalDerivative([vr["x1"]], [vr["x2"]], [1.0])
    finally:
        s.terminate()
        s.freeInstance()
        shutil.rmtree(tmp, ignore_errors=True)


def test_c_plant_derivatives_are_zero_and_so_are_the_differences(built_fmus):
    s, vr, outs, md, tmp = _slave(built_fmus / "LegSeaPlantNative.fmu", "p")
    assert md.coSimulation.providesDirectionalDerivative
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        dd0 = s.getDirectionalDerivative([vr[o] for o in outs], [vr["U_eq"], vr["tau_D"]], [1.0, 1.0])
        s.exitInitializationMode()
        s.setReal([vr["U_eq"], vr["tau_D"]], [0.4, 0.1])
        s.doStep(0.0, 1e-3)
        for name, base in (("U_eq", 0.4), ("tau_D", 0.1)):
            dd = s.getDirectionalDerivative([vr[o] for o in outs], [vr[name]], [1.0])
            fd = _central(s, vr, outs, name, base, 1e-3)
            assert dd == [0.0] * len(outs) and fd == [0.0] * len(outs)
        assert dd0 == [0.0] * len(outs)
    finally:
        s.terminate()
        s.freeInstance()
        shutil.rmtree(tmp, ignore_errors=True)


def test_c_plant_fmi3_forwards_its_derivatives(built_fmus):
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave
    path = built_fmus / "fmi3" / "LegSeaPlantNative.fmu"
    md = read_model_description(str(path))
    import zipfile
    with zipfile.ZipFile(path) as zf:
        assert 'providesDirectionalDerivatives="true"' in zf.read("modelDescription.xml").decode()
    tmp = extract(str(path))
    s = FMU3Slave(guid=md.guid, unzipDirectory=tmp, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="p3")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    try:
        s.instantiate()
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        s.setFloat64([vr["U_eq"]], [0.4])
        s.doStep(0.0, 1e-3)
        dd = s.getDirectionalDerivative([vr[o] for o in outs], [vr["U_eq"], vr["tau_D"]], [1.0, 2.0])
        assert dd == [0.0] * len(outs)
        with pytest.raises(Exception):
            s.getDirectionalDerivative([vr["phi"]], [vr["m"]], [1.0])
        s.terminate()
    finally:
        s.freeInstance()
        shutil.rmtree(tmp, ignore_errors=True)


# ------------------------------------------------------------------ the implicit coupling's Jacobian


def _bench(tmp_path, name, step, params, jac):
    from cosim.benchmarks import systems as S
    from cosim.ssp import load_system
    b = S.benchmark(name)
    ssd = S.write_ssd(name, tmp_path, None, step=step, stop=b.stop, algorithm="implicit", params=params)
    r = simulate(load_system(str(ssd)), algorithm="implicit", step=step, stop=b.stop,
                 algorithm_options={"jacobian": jac})
    assert r.ok, r.message
    return r


@pytest.mark.fmu
def test_the_directional_jacobian_solves_a_linear_loop_without_the_difference_steps(tmp_path):
    """The benchmark's linear algebraic loop (two pure-feedthrough FMUs): the Jacobian
    from the FMUs' directional derivatives is exact, so Newton needs no more iterations than with
    differences and none of their extra evaluations (one rollback and step per input)."""
    fd = _bench(tmp_path, "linloop", 0.1, {"a": {"a0": 2.0}}, "differences")
    dd = _bench(tmp_path, "linloop", 0.1, {"a": {"a0": 2.0}}, "directional")
    a, b = fd.algorithm, dd.algorithm
    assert b["directional_calls"] > 0 and a["directional_calls"] == 0
    assert b["iterations"] <= a["iterations"] and b["evaluations"] < a["evaluations"], (a, b)
    assert b["evaluations"] == b["iterations"] + 1
    from cosim.benchmarks import analytic
    exact = analytic.linloop({"a0": 2.0})
    for name in ("a.y", "b.y"):
        assert dd.rows[-1][dd.columns.index(name)] == pytest.approx(exact[name], abs=1e-12)


@pytest.mark.fmu
def test_the_directional_jacobian_on_the_loop_of_gain_minus_1_5(tmp_path):
    """Newton with the FMUs' derivatives (the feedthrough part: a chord iteration during steps)
    still converges on the loop every explicit scheme diverges on, within the differences' error."""
    from cosim.benchmarks import systems as S
    r = S.run("loop", "implicit", 0.01, options={"method": "newton", "jacobian": "directional"}, folder=tmp_path)
    assert r.status == "ok" and r.error <= 1.2e-3, (r.status, r.error)


def test_the_directional_jacobian_needs_every_fmu_of_the_loop_to_provide_it(scenario_ssd):
    """walking_pid.ssd: the Python PID controller provides none (the Python plant does)."""
    from cosim.errors import ConfigError
    from cosim.ssp import load_system
    ssd = scenario_ssd("walking_pid")
    with pytest.raises(ConfigError) as e:
        simulate(load_system(str(ssd)), stop=0.01, step=0.01, algorithm="implicit",
                 algorithm_options={"jacobian": "directional"})
    assert "controller do(es) not provide them" in str(e.value) and "plant" not in str(e.value)
    with pytest.raises(ConfigError) as e:
        simulate(load_system(str(ssd)), stop=0.01, step=0.01, algorithm="implicit",
                 algorithm_options={"jacobian": "directional", "method": "aitken"})
    assert "for method newton" in str(e.value)


def test_the_c_walking_loop_at_10_ms_with_the_directional_jacobian(scenario_ssd):
    """The plant-controller loop of the all-C system: the same solution as with differences (both
    converge to tol 1e-10), and every Jacobian from directional derivatives (no doStep for it)."""
    from cosim.ssp import load_system
    spec = load_system(str(scenario_ssd("walking_native")))
    fd = simulate(spec, stop=0.5, step=0.01, algorithm="implicit")
    dd = simulate(load_system(str(scenario_ssd("walking_native"))), stop=0.5, step=0.01, algorithm="implicit",
                  algorithm_options={"jacobian": "directional", "sweep": "jacobi"})
    assert fd.ok and dd.ok, (fd.message, dd.message)
    assert dd.algorithm["directional_calls"] > 0 and dd.algorithm["jacobians"] > 0
    i = fd.columns.index("plant.phi")
    assert max(abs(a[i] - b[i]) for a, b in zip(fd.rows, dd.rows)) < 1e-8
