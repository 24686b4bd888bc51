"""The all-native system: the C MRAC controller and the C gait reference against the Python core.

Random cases through the C functions themselves (ctypes on the FMUs' binaries, test hooks
legsea_mrac_evaluate/legsea_mrac_step/legsea_gait_eval) against legsea_core to 1e-12, every
option of the controller; the closed loop through the FMUs to 1e-9 (it is in fact bit-identical
with the default settings); variables, validation, state roll-back and refusals.
"""
import ctypes
import math
import random
import zipfile

import numpy as np
import pytest

from cosim import load_system, simulate
from cosim.compare import Tolerance, compare_frames
from legsea_core import controller as ctl
from legsea_core import reference as ref
from legsea_core.component import values_of
from legsea_core.components import GAIT, MRAC, SIGNAL
from legsea_core.params import ControllerParams, PlantParams, ReferenceParams

pytestmark = pytest.mark.fmu

DP = ctypes.POINTER(ctypes.c_double)


def _lib(built_fmus, tmp_path_factory, name):
    folder = tmp_path_factory.mktemp(name)
    with zipfile.ZipFile(built_fmus / f"{name}.fmu") as zf:
        zf.extractall(folder)
    return ctypes.CDLL(str(folder / "binaries" / "linux64" / f"{name}.so"))


@pytest.fixture(scope="module")
def mrac_lib(built_fmus, tmp_path_factory):
    lib = _lib(built_fmus, tmp_path_factory, "MracBacksteppingControllerNative")
    modes = ctypes.POINTER(ctypes.c_char_p)
    lib.legsea_mrac_evaluate.argtypes = [DP, modes, DP, DP, ctypes.c_double, DP, ctypes.c_char_p, ctypes.c_size_t]
    lib.legsea_mrac_step.argtypes = [DP, modes, DP, DP, ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t]
    return lib


@pytest.fixture(scope="module")
def gait_lib(built_fmus, tmp_path_factory):
    lib = _lib(built_fmus, tmp_path_factory, "GaitReferenceNative")
    lib.legsea_gait_eval.argtypes = [DP, ctypes.c_double, DP]
    return lib


def _arr(values):
    return (ctypes.c_double * len(values))(*values)


def _fmu_vars(component, params):
    """The FMU's Real variables by value reference (parameters from ``params``, inputs/outputs 0)."""
    vals = values_of(params, component.variables()) if params is not None else None
    out = []
    for v in component.variables():
        x = vals[v.path] if vals is not None else v.start
        out.append(0.0 if v.kind == "String" else (math.nan if x is None else float(x)))
    return out + [0.0] * (len(component.inputs) + len(component.outputs))


MODES = [dict(), dict(f2_mode="eq55"), dict(derivative_mode="model"), dict(derivative_mode="filtered"),
         dict(sigma_mod=0.05, e_mod=0.2, dead_zone=1e-4), dict(projection="box", dead_zone=1e-3),
         dict(tracking="prefilter", sigma_mod=0.1), dict(P=((2.125, 0.25), (0.25, 0.1875)))]


def _random_params(rng, extra):
    nominal = PlantParams(m=rng.uniform(1.5, 2.5), D=rng.uniform(0.2, 0.8), k=rng.uniform(1.5e4, 2.5e4),
                          zeta=rng.uniform(30, 60))
    return ControllerParams(gamma_x=((rng.uniform(1e3, 5e3), 0.0), (0.0, rng.uniform(10, 80))),
                            gamma_r=rng.uniform(500, 3000), k1=rng.uniform(10, 50), k2=rng.uniform(5, 20),
                            Kr0=rng.uniform(-0.5, 0.5), nominal=nominal, **extra)


def _close(a, b, rtol=1e-12):
    return all(abs(x - y) <= rtol * max(1.0, abs(y)) for x, y in zip(a, b))


@pytest.mark.parametrize("extra", MODES, ids=[",".join(m) or "paper" for m in MODES])
def test_c_controller_evaluates_and_steps_as_the_python_core(mrac_lib, extra):
    rng = random.Random(9)
    for _ in range(40):
        p = _random_params(rng, extra)
        cc = ctl.constants(p)
        s = ctl.initial_state(p)
        s[ctl.XM1:ctl.TH2 + 1] = [rng.uniform(-0.4, 0.4) for _ in range(7)]
        if p.projection == "box":
            s[ctl.KX1:ctl.TH2 + 1] = [rng.uniform(lo, hi) for lo, hi in ((-5, 5), (-1, 1), (-5, 5), (-5, 5), (-1, 1))]
        s[ctl.MEM_X2], s[ctl.MEM_VALID] = rng.uniform(-2, 2), float(rng.random() < 0.8)
        s[ctl.FILT_X2DOT], s[ctl.FILT_PENDING], s[ctl.MEM_R3] = (rng.uniform(-5, 5) for _ in range(3))
        u = [rng.uniform(-0.3, 0.6), rng.uniform(-2, 2), rng.uniform(-20, 20), rng.uniform(-0.3, 0.8),
             rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-30, 30), rng.uniform(-200, 200)]
        h = rng.choice([1e-3, 2e-3, 5e-4])
        ev = ctl.evaluate(cc, s, u, h)
        want = list(ev.out) + list(ev.dstate) + [ev.x2dot]
        modes = (ctypes.c_char_p * 4)(*(x.encode() for x in (p.f2_mode, p.derivative_mode, p.projection, p.tracking)))
        vars_ = _arr(_fmu_vars(MRAC, (p,)))
        out, err = (ctypes.c_double * 20)(), ctypes.create_string_buffer(512)
        assert mrac_lib.legsea_mrac_evaluate(vars_, modes, _arr(s), _arr(u), h, out, err, 512) == 0, err.value
        assert _close(list(out), want), (extra, list(out), want)
        cs = _arr(s)
        assert mrac_lib.legsea_mrac_step(vars_, modes, cs, _arr(u), h, err, 512) == 0, err.value
        assert _close(list(cs), ctl.step(cc, s, u, h)), extra


def test_c_controller_refuses_bad_parameters(mrac_lib):
    p = ControllerParams()
    vars_ = _fmu_vars(MRAC, (p,))
    modes = (ctypes.c_char_p * 4)(b"eq30", b"difference", b"off", b"off")
    err = ctypes.create_string_buffer(512)
    out = (ctypes.c_double * 20)()
    s, u = _arr([0.0] * 13), _arr([0.0] * 8)
    bad = list(vars_)
    bad[[v.name for v in MRAC.variables()].index("k1")] = -1.0
    assert mrac_lib.legsea_mrac_evaluate(_arr(bad), modes, s, u, 1e-3, out, err, 512) == 1
    assert err.value.decode() == "`k1` must be positive, got -1"
    wrong = (ctypes.c_char_p * 4)(b"eq30", b"spline", b"off", b"off")
    assert mrac_lib.legsea_mrac_evaluate(_arr(vars_), wrong, s, u, 1e-3, out, err, 512) == 1
    assert "`derivative_mode` must be one of" in err.value.decode() and "'spline'" in err.value.decode()


def test_c_gait_is_the_python_fourier_fit(gait_lib):
    rng = random.Random(3)
    for _ in range(200):
        p = ReferenceParams(period=rng.uniform(0.5, 2.0), scale=rng.uniform(0.5, 1.5), offset=rng.uniform(-0.1, 0.1),
                            a=tuple(rng.uniform(-20, 20) for _ in range(4)), b=tuple(rng.uniform(-5, 5) for _ in range(4)))
        t = rng.uniform(0, 600)
        vars_ = [x if i < 12 else 0.0 for i, x in enumerate(_fmu_vars(GAIT, (p, ref.TableSource())))]
        y = (ctypes.c_double * 4)()
        assert gait_lib.legsea_gait_eval(_arr(vars_), t, y) == 0
        assert _close(list(y), ref.fourier_jerk(p, t)), (list(y), ref.fourier_jerk(p, t))
    # refused, not evaluated: a period not positive, a parameter not finite (each one of the twelve Reals)
    good = [x if i < 12 else 0.0 for i, x in enumerate(_fmu_vars(GAIT, (ReferenceParams(), ref.TableSource())))]
    y = (ctypes.c_double * 4)()
    assert gait_lib.legsea_gait_eval(_arr(good), 0.3, y) == 0
    for i, bad in [(0, 0.0), (0, -1.0)] + [(i, x) for i in range(12) for x in (math.nan, math.inf)]:
        vars_ = list(good)
        vars_[i] = bad
        assert gait_lib.legsea_gait_eval(_arr(vars_), 0.3, y) == 1, (i, bad)


@pytest.fixture(scope="module")
def signal_lib(built_fmus, tmp_path_factory):
    lib = _lib(built_fmus, tmp_path_factory, "SignalSourceNative")
    lib.legsea_signal_eval.argtypes = [DP, ctypes.c_double, DP]
    return lib


def test_c_signal_source_is_the_python_signal(signal_lib):
    from legsea_core import signal as sig
    rng = random.Random(5)
    for i in range(300):
        p = sig.SignalParams(offset=rng.uniform(-1, 1), step_height=rng.uniform(-2, 2), step_time=rng.uniform(0, 5),
                             amplitude=rng.uniform(-1, 1), frequency=rng.uniform(0, 5), phase=rng.uniform(-3, 3))
        t = p.step_time if i % 10 == 0 else rng.uniform(0, 10)    # the step's own instant too (t >= step_time)
        y = (ctypes.c_double * 1)()
        assert signal_lib.legsea_signal_eval(_arr(_fmu_vars(SIGNAL, (p,))), t, y) == 0
        assert _close(list(y), [sig.value(p, t)]), (list(y), sig.value(p, t), p, t)
    bad = _fmu_vars(SIGNAL, (sig.SignalParams(),))
    bad[0] = math.nan
    assert signal_lib.legsea_signal_eval(_arr(bad), 0.0, (ctypes.c_double * 1)()) == 1


def test_all_native_closed_loop_matches_the_python_system(scenario_ssd):
    a = simulate(load_system(str(scenario_ssd("walking"))), stop=10.0)
    b = simulate(load_system(str(scenario_ssd("walking_native"))), stop=10.0)
    assert a.ok and b.ok, (a.message, b.message)
    assert a.columns == b.columns
    c = compare_frames(b.df, a.df, tolerance=Tolerance(rtol_t=0.0, rtol_y=1e-9, nominal=1e-9))
    assert c.passed, [(s.name, s.reason) for s in c.failed]


def test_all_native_closed_loop_with_robust_laws_and_tracking(scenario_ssd):
    from legsea_tools.longwalk_study import TRACKING, fmu_parameters
    # the shipped walking_tracking settings (robust laws + tracking mode), and the filtered phi''
    over = {f"controller.{k}": str(v) for k, v in fmu_parameters(TRACKING).items()}
    over["controller.derivative_mode"] = "filtered"
    assert over["controller.tracking"] == "prefilter"
    a = simulate(load_system(str(scenario_ssd("walking"))), stop=3.0, overrides=over)
    b = simulate(load_system(str(scenario_ssd("walking_native"))), stop=3.0, overrides=over)
    assert a.ok and b.ok, (a.message, b.message)
    A, B = np.array(a.rows), np.array(b.rows)
    assert np.max(np.abs(A - B) / np.maximum(1.0, np.abs(A))) <= 1e-9


@pytest.mark.parametrize("name,base", [("MracBacksteppingControllerNative", "MracBacksteppingController"),
                                       ("GaitReferenceNative", "GaitReference"),
                                       ("SignalSourceNative", "SignalSource")])
def test_native_fmus_validate_mirror_the_python_fmus_and_roll_back(built_fmus, name, base):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    path = str(built_fmus / f"{name}.fmu")
    assert validate_fmu(path) == []
    same = lambda m: [(v.name, v.valueReference, v.type, v.causality, v.variability, v.unit, v.start)
                      for v in m.modelVariables]
    assert same(read_model_description(path)) == same(read_model_description(str(built_fmus / f"{base}.fmu")))
    first, restored, deserialized, other = _rollback(path)
    assert restored == first and deserialized == first
    if name.startswith("Mrac"):       # the controller's state matters (the gait's output is a function of t)
        assert other != first


def _rollback(path):
    """Step, save (and serialize) the state, step on, restore, step again, through the binary; the
    outputs after the step from the saved state, after restoring, after deserializing, and after a
    step with other inputs (so that the test sees a state that matters)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(path)
    ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="rollback")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    u1 = [0.1 + 0.01 * i for i in range(len(ins))]
    u2 = [-0.2 - 0.03 * i for i in range(len(ins))]
    f.setReal(ins, u1)
    f.doStep(0.0, 1e-3)
    state = f.getFMUstate()
    blob = f.serializeFMUstate(state)
    results = []
    for restore in (None, lambda: f.setFMUstate(state), lambda: f.setFMUstate(f.deSerializeFMUstate(blob))):
        if restore is not None:
            f.setReal(ins, u2)
            f.doStep(1e-3, 1e-3)
            f.doStep(2e-3, 1e-3)
            restore()
        f.setReal(ins, u1)
        f.doStep(1e-3, 1e-3)
        f.doStep(2e-3, 1e-3)
        results.append(f.getReal(outs))
    f.setFMUstate(state)
    f.setReal(ins, u2)
    f.doStep(1e-3, 1e-3)
    f.doStep(2e-3, 1e-3)
    results.append(f.getReal(outs))
    f.freeFMUstate(state)
    f.terminate()
    f.freeInstance()
    return results


def test_native_controller_and_gait_refuse_with_one_clear_error(scenario_ssd):
    def refusal(**overrides):
        r = simulate(load_system(str(scenario_ssd("walking_native"))), stop=0.1, overrides=overrides)
        assert r.status == "failed" and r.failed_in == "initialization" and not r.rows, (r.status, r.message)
        return r.message

    assert refusal(**{"controller.k2": "0"}).endswith("controller: `k2` must be positive, got 0")
    assert refusal(**{"reference.period": "0"}) == (
        "initialization failed: component 'reference' failed in fmi2ExitInitializationMode with fmi2Error: "
        "reference: `period` must be positive, got 0")
    assert refusal(**{"reference.table_file": "gait.csv"}).endswith(
        "reference: table_file='gait.csv': GaitReferenceNative has the Fourier fit only; a reference table "
        "needs the pythonfmu FMU GaitReference")
