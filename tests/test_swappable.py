"""Swappable components: the Python-free C plant and the PID controller."""
import ctypes
import math
import random

import numpy as np
import pytest

from cosim import load_system, simulate
from cosim.compare import Tolerance, compare_frames
from legsea_core import pid
from legsea_core import plant as pl
from legsea_core.params import PlantParams
from legsea_core.pid import PidParams

from conftest import native_plant

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def native_lib(built_fmus, tmp_path_factory):
    return native_plant(built_fmus, tmp_path_factory.mktemp("native"))


PARAMS = ["m", "D", "k", "d1", "d2", "d3", "d4", "d5", "zeta", "g", "m_C", "d6", "d7", "alpha", "sigma",
          "phi0", "phi_dot0", "tau0", "tau_dot0", "max_internal_step", "U_v_max", "U_v_scale", "U_eq", "tau_D",
          "phi", "phi_dot", "tau_sea", "tau_sea_dot", "delta", "L_sea", "F_sea", "U_v"]


def _vars_derived():
    """All variables 0, the derived plant parameters NaN (= derive them, docs/model.md)."""
    vars_ = [0.0] * len(PARAMS)
    for k in ("m_C", "d6", "d7", "alpha", "sigma"):
        vars_[PARAMS.index(k)] = math.nan
    return vars_


def _arr(values):
    return (ctypes.c_double * len(values))(*values)


def test_native_and_python_right_hand_sides_agree_on_random_cases(native_lib):
    rng = random.Random(7)
    worst = 0.0
    for _ in range(500):
        p = dict(m=rng.uniform(0.5, 5), D=rng.uniform(0, 2), k=rng.uniform(5e3, 5e4), d1=rng.uniform(0.01, 0.05),
                 d2=rng.uniform(0.03, 0.08), d3=rng.uniform(0.03, 0.08), d4=rng.uniform(0.02, 0.06),
                 d5=rng.uniform(0.08, 0.15), zeta=rng.uniform(10, 80), g=9.81)
        if rng.random() < 0.3:
            p["m_C"] = rng.uniform(0.5, 5)
        c = PlantParams(**p).derived()
        lo = c.sigma - c.alpha - math.pi / 2
        x = [rng.uniform(lo + 0.2, lo + 2.5), rng.uniform(-5, 5), rng.uniform(-1e-3, 1e-3), rng.uniform(-0.1, 0.1)]
        u = [rng.uniform(-50, 50), rng.uniform(-1, 1)]
        vars_ = _vars_derived()
        for k, v in p.items():
            vars_[PARAMS.index(k)] = v
        vars_[PARAMS.index("max_internal_step")] = 1e-3
        vars_[PARAMS.index("U_v_scale")] = 5.68
        dx = _arr([0.0] * 4)
        assert native_lib.legsea_plant_rhs(_arr(vars_), _arr(x), _arr(u), dx) == 0
        ref = pl.rhs(0.0, x, u, c)
        for a, b in zip(dx, ref):
            worst = max(worst, abs(a - b) / max(abs(b), 1e-300))
        y = _arr([0.0] * 7)
        assert native_lib.legsea_plant_outputs(_arr(vars_), _arr(x), y) == 0
        for a, b in zip(y, pl.outputs(x, c)):
            assert a == pytest.approx(b, rel=1e-12, abs=1e-300)
    assert worst < 1e-12


def test_native_geometry_kernel_is_the_python_kernel(native_lib):
    # the one C mirror of legsea_core.geometry.kernel: L, L', L'', sin/cos delta, G, G', G''
    from legsea_core import geometry
    rng = random.Random(11)
    vars_ = _vars_derived()
    p = PlantParams()
    for k in ("m", "D", "k", "d1", "d2", "d3", "d4", "d5", "zeta", "g"):
        vars_[PARAMS.index(k)] = getattr(p, k)
    vars_[PARAMS.index("max_internal_step")] = 1e-3
    vars_[PARAMS.index("U_v_scale")] = 5.68
    c = p.derived()
    lo = geometry.singular_angle(c)
    for _ in range(300):
        phi = rng.uniform(lo + 0.05, lo + 3.0)
        out = _arr([0.0] * 8)
        assert native_lib.legsea_plant_kernel(_arr(vars_), phi, out) == 0
        for a, b in zip(out, geometry.kernel(c, phi)):
            assert a == pytest.approx(b, rel=1e-12, abs=1e-300)


def test_native_plant_in_closed_loop_matches_the_python_plant(scenario_ssd):
    a = simulate(load_system(str(scenario_ssd("walking"))), stop=10.0)
    b = simulate(load_system(str(scenario_ssd("walking_native_plant"))), stop=10.0)
    assert a.ok and b.ok, (a.message, b.message)
    # tight tube: 1e-9 relative in value, no time slack (documented in docs/swappable.md)
    c = compare_frames(b.df, a.df, tolerance=Tolerance(rtol_t=0.0, rtol_y=1e-9, nominal=1e-9))
    assert c.passed, [(s.name, s.reason) for s in c.failed]


def test_native_fmu_validates_and_rolls_back(built_fmus):
    from conftest import fmu_rollback
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    path = str(built_fmus / "LegSeaPlantNative.fmu")
    assert validate_fmu(path) == []
    md = read_model_description(path)
    py = read_model_description(str(built_fmus / "LegSeaPlant.fmu"))
    same = lambda m: [(v.name, v.valueReference, v.causality, v.variability, v.unit, v.start) for v in m.modelVariables]
    assert same(md) == same(py)
    first, restored, deserialized = fmu_rollback(path)
    assert restored == first
    assert deserialized == first


def test_native_plant_refuses_a_bad_mass_with_the_same_message(scenario_ssd):
    r = simulate(load_system(str(scenario_ssd("walking_native"))), stop=0.1, overrides={"plant.m": "-1"})
    assert r.status == "failed" and "`m` must be positive, got -1" in r.message


def test_pid_system_runs_and_tracks(scenario_ssd):
    r = simulate(load_system(str(scenario_ssd("walking_pid"))), stop=10.0)
    assert r.ok, r.message
    df = r.df
    t = df["time"].to_numpy()
    e1 = (df["plant.phi"] - df["controller.xm1"]).to_numpy()[t >= 2]
    assert np.max(np.abs(e1)) < 0.03 and np.all(np.abs(df["controller.tau_ref"]) <= 5.0 + 1e-12)


@pytest.mark.parametrize("name", ["PidController", "SignalSource"])
def test_new_fmus_validate(built_fmus, name):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(built_fmus / f"{name}.fmu")) == []


def test_shipped_system_files_are_what_the_generator_writes():
    from legsea_tools import ROOT
    from legsea_tools.ssd import SHIPPED, walking_ssd
    from pathlib import Path
    for fname, kw in SHIPPED.items():
        assert (ROOT / "scenarios" / fname).read_text() == walking_ssd(name=Path(fname).stem, **kw), fname


# ------------------------------------------------------------------------------ PID core

def test_pid_holds_still_at_a_static_equilibrium():
    pc = pid.constants(PidParams(track="reference"))
    c = pc.nominal
    phi = 0.3
    u = [phi, 0.0, 0.0, phi, 0.0, c.m * c.g * c.d3 * math.sin(phi), 0.0]
    out = pid.outputs(pc, pid.initial_state(pc.params), u)
    assert out.U_eq == pytest.approx(0.0, abs=1e-12)
    assert out.tau_ref == pytest.approx(c.m * c.g * c.d3 * math.sin(phi))


def test_pid_limits_and_anti_windup():
    pc = pid.constants(PidParams(track="reference", tau_max=0.5))
    s = pid.initial_state(pc.params)
    u = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]           # a 1 rad error: the angle loop saturates
    ev = pid.evaluate(pc, s, u)
    assert ev.out.tau_ref == 0.5
    assert ev.dstate[pid.I_ANGLE] == 0.0               # integrator held while saturated
    u_small = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert pid.evaluate(pc, s, u_small).dstate[pid.I_ANGLE] == pytest.approx(0.01)
    pc2 = pid.constants(PidParams(track="reference", U_max=0.1))
    ev2 = pid.evaluate(pc2, s, [0.0, 0.0, 0.0, 0.0, 0.0, -3.0, 0.0])
    assert abs(ev2.out.U_eq) == pytest.approx(0.1)
    assert ev2.dstate[pid.I_TORQUE] == 0.0


def test_pid_closed_loop_in_process_matches_its_fmu(scenario_ssd):
    from legsea_core.closed_loop import simulate as loop
    d = loop(control=PidParams(), step=1e-3, stop=2.0)
    r = simulate(load_system(str(scenario_ssd("walking_pid"))), stop=2.0)
    for c in ("plant.phi", "controller.U_eq", "controller.tau_ref"):
        np.testing.assert_allclose(r.df[c].to_numpy(), np.asarray(d[c]), rtol=1e-12, atol=1e-14)


def test_study_writes_tables_and_plots(tmp_path):
    from legsea_tools.study import run
    rows = run(out=str(tmp_path / "study"), stop=3.0, log=lambda m: None)
    assert len(rows) == 8 and all(r["status"] == "ok" for r in rows)
    files = {p.name for p in (tmp_path / "study").iterdir()}
    assert {"study.csv", "study.md", "nominal.png", "mismatch.png", "step.png", "periodic.png"} <= files
    md = (tmp_path / "study" / "study.md").read_text().splitlines()
    assert len(md) == 10 and md[2].startswith("| nominal | MRAC |")


def _plant_steps(path, step, max_internal_step, n):
    """The plant FMU at ``path`` driven by fmpy: U_eq = 0.4 held, ``n`` steps of ``step``."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="substeps")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal([vr["max_internal_step"]], [max_internal_step])
    f.exitInitializationMode()
    outs = [vr[k] for k in ("phi", "phi_dot", "tau_sea", "tau_sea_dot", "delta")]
    rows = []
    for i in range(n):
        f.setReal([vr["U_eq"]], [0.4])
        f.doStep(i * step, step)
        rows.append(f.getReal(outs))
    f.terminate()
    f.freeInstance()
    return np.array(rows)


def test_a_step_that_is_not_a_multiple_of_max_internal_step_takes_the_substeps_rounded_up(built_fmus):
    """5 ms steps with max_internal_step 2 ms: 3 RK4 substeps of 5/3 ms (the fewest not larger
    than 2 ms), in the C plant as in the Python one. Every other run steps at exactly
    max_internal_step, where truncating the count and rounding it up agree."""
    assert pl.substeps(5e-3, 2e-3) == 3 and pl.substeps(4e-3, 2e-3) == 2 and pl.substeps(1e-3, 2e-3) == 1
    c_plant = _plant_steps(str(built_fmus / "LegSeaPlantNative.fmu"), 5e-3, 2e-3, 40)
    python = _plant_steps(str(built_fmus / "LegSeaPlant.fmu"), 5e-3, 2e-3, 40)
    assert np.all(np.isfinite(c_plant)) and np.abs(c_plant[-1, 0] - c_plant[0, 0]) > 1e-3   # it moved
    np.testing.assert_allclose(c_plant, python, rtol=1e-10, atol=1e-14)
    # and the substeps matter at this step: 2 substeps of 2.5 ms are visibly another result
    two = _plant_steps(str(built_fmus / "LegSeaPlant.fmu"), 5e-3, 2.5e-3, 40)
    assert np.max(np.abs(two - python)) > 1e-9
