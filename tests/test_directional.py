"""Directional derivatives of our C FMUs (fmi2GetDirectionalDerivative, fmi3GetDirectionalDerivative)
against central finite differences through fmpy, and the implicit coupling's Jacobian from them.

The controller's are exact by complex step (src/controller_fmu/legsea_mrac_eval.h), the plant's are
zero (no feedthrough); both are compared with what the FMU's outputs do when an input moves."""
from __future__ import annotations

import math
import shutil

import pytest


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
