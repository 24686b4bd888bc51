"""The motor's supply limit (legsea_core.supply): hand-computed voltages, the clipping and its sign,
off = the plant without a limit, the C plant against the Python one."""
import ctypes
import math

import pytest

from legsea_core import plant as pl
from legsea_core.closed_loop import simulate
from legsea_core.errors import ParameterError
from legsea_core.params import PlantParams
from legsea_core.supply import MotorSupply, applied_voltage, motor_voltage, supplied_input

from conftest import native_plant

C = PlantParams().derived()
PHI, W = 0.2, 0.5


def _L_prime_by_hand(phi):
    """dL/dphi of Eq. (10) by the law of cosines, L^2 = d6^2 + d7^2 - 2 d6 d7 cos(delta):
    L' = d6 d7 sin(delta) / L, with Table I's reconstructed d6, d7, alpha, sigma written out."""
    d6, d7 = math.hypot(0.028, 0.105), math.hypot(0.035, 0.118)
    delta = phi + math.atan2(0.028, 0.105) + math.pi / 2 - math.atan2(0.118, 0.035)
    L = math.sqrt(d6 * d6 + d7 * d7 - 2 * d6 * d7 * math.cos(delta))
    return d6 * d7 * math.sin(delta) / L


def test_the_voltage_is_eq19_to_22_by_hand():
    # U_v* = 5.68 (zeta x_C' - U_eq), x_C' = L' phi'; zeta = 47.535 (Table I)
    want = 5.68 * (47.535 * _L_prime_by_hand(PHI) * W - 2.0)
    assert motor_voltage(C, PHI, W, 2.0) == pytest.approx(want, rel=1e-12)
    # at rest the voltage is -5.68 U_eq: 5.68 V per m/s^2
    assert motor_voltage(C, PHI, 0.0, 1.0) == pytest.approx(-5.68, rel=1e-15)


def test_below_the_limit_the_plant_sees_u_eq_itself():
    lim = MotorSupply(U_v_max=48.0).limit()
    u = 2.0   # |U_v*| = |5.68 (zeta L' 0.5 - 2)| < 48
    assert abs(motor_voltage(C, PHI, W, u)) < 48.0
    assert supplied_input(C, PHI, W, u, lim) == u
    x = [PHI, W, 1e-4, 0.01]
    assert pl.rhs(0.0, x, (u, 0.0), C, lim) == pl.rhs(0.0, x, (u, 0.0), C)


@pytest.mark.parametrize("u, sign", [(-20.0, +1.0), (20.0, -1.0)])
def test_beyond_the_limit_the_voltage_is_clipped_with_its_sign(u, sign):
    vmax = 12.0
    lim = MotorSupply(U_v_max=vmax).limit()
    zx = 47.535 * _L_prime_by_hand(PHI) * W
    # U_eq = -20 asks for 5.68 (zx + 20) > 12 V: clipped at +12 V, the SEA gets zx - 12/5.68
    assert sign * motor_voltage(C, PHI, W, u) > vmax
    assert applied_voltage(C, PHI, W, u, lim) == sign * vmax
    got = supplied_input(C, PHI, W, u, lim)
    assert got == pytest.approx(zx - sign * vmax / 5.68, rel=1e-12)
    assert 5.68 * (zx - got) == pytest.approx(sign * vmax, rel=1e-12)
    # the right-hand side is the unlimited one at that input: only Delta'' changes
    x = [PHI, W, 1e-4, 0.01]
    assert pl.rhs(0.0, x, (u, 0.0), C, lim) == pytest.approx(pl.rhs(0.0, x, (got, 0.0), C), rel=1e-13)
    assert pl.rhs(0.0, x, (u, 0.0), C, lim)[3] != pl.rhs(0.0, x, (u, 0.0), C)[3]


def test_off_is_zero_and_bad_values_are_refused():
    assert MotorSupply().U_v_max == 0.0 and MotorSupply().limit() is None
    for bad in (dict(U_v_max=-1.0), dict(U_v_max=math.inf), dict(U_v_scale=0.0)):
        with pytest.raises(ParameterError, match=f"`{next(iter(bad))}`"):
            MotorSupply(**bad)


def test_a_limit_in_the_loop_caps_the_voltage_and_changes_the_walk():
    free = simulate(stop=1.0)
    capped = simulate(stop=1.0, supply=MotorSupply(U_v_max=5.0))
    assert max(abs(v) for v in free["plant.U_v"]) > 10.0      # the default walk's start asks for ~16 V
    assert max(abs(v) for v in capped["plant.U_v"]) <= 5.0
    assert capped["plant.phi"][-1] != free["plant.phi"][-1]
    # a limit above every demand changes nothing, bit for bit
    high = simulate(stop=1.0, supply=MotorSupply(U_v_max=1e6))
    assert high["plant.phi"] == free["plant.phi"] and high["controller.U_eq"] == free["controller.U_eq"]


# ------------------------------------------------------------------ the C plant

NAMES = ["m", "D", "k", "d1", "d2", "d3", "d4", "d5", "zeta", "g", "m_C", "d6", "d7", "alpha", "sigma",
         "phi0", "phi_dot0", "tau0", "tau_dot0", "max_internal_step", "U_v_max", "U_v_scale"]


@pytest.fixture(scope="module")
def native(built_fmus, tmp_path_factory):
    return native_plant(built_fmus, tmp_path_factory.mktemp("native_supply"))


def _vars(vmax):
    p = PlantParams()
    v = [getattr(p, n) if hasattr(p, n) and getattr(p, n) is not None else math.nan for n in NAMES[:15]]
    v += [0.2, 0.0, 0.0, 0.0, 1e-3, vmax, 5.68]
    return (ctypes.c_double * (len(v) + 11))(*v)   # then the inputs and outputs (unused by the hooks)


@pytest.mark.fmu
@pytest.mark.parametrize("vmax", [0.0, 12.0, 48.0])
def test_the_c_plant_limits_the_voltage_as_the_python_plant(native, vmax):
    lim = MotorSupply(U_v_max=vmax).limit()
    vars_ = _vars(vmax)
    arr = ctypes.c_double * 4
    for u in (-40.0, -5.0, 0.0, 1.5, 7.0, 40.0):
        for w in (-0.8, 0.0, 0.6):
            x = [0.1, w, 2e-4, -0.02]
            dx = arr()
            assert native.legsea_plant_rhs(vars_, arr(*x), (ctypes.c_double * 2)(u, 0.1), dx) == 0
            ref = pl.rhs(0.0, x, (u, 0.1), C, lim)
            assert list(dx) == pytest.approx(list(ref), rel=1e-13, abs=1e-300)
            v = ctypes.c_double()
            assert native.legsea_plant_voltage(vars_, arr(*x), u, ctypes.byref(v)) == 0
            assert v.value == pytest.approx(applied_voltage(C, x[0], w, u, lim), rel=1e-13, abs=1e-12)


@pytest.mark.fmu
def test_the_c_plant_fmu_walks_as_the_python_one_under_a_limit(scenario_ssd):
    from cosim import load_system
    from cosim import simulate as run
    over = {"plant.U_v_max": "12"}
    a = run(load_system(str(scenario_ssd("walking"))), stop=2.0, overrides=over)
    b = run(load_system(str(scenario_ssd("walking_native_plant"))), stop=2.0, overrides=over)
    assert a.ok and b.ok, (a.message, b.message)
    assert a.df["plant.U_v"].abs().max() == pytest.approx(12.0, rel=1e-12)   # the start hits the limit
    for col in ("plant.phi", "plant.U_v", "controller.U_eq"):
        assert (a.df[col] - b.df[col]).abs().max() < 1e-9, col
    # and the FMUs are the in-process loop's computation
    d = simulate(stop=2.0, supply=MotorSupply(U_v_max=12.0))
    t = list(a.df["time"])
    k = [int(round(tt / 1e-3)) for tt in t]
    assert max(abs(a.df["plant.U_v"].iloc[i] - d["plant.U_v"][j]) for i, j in enumerate(k)) < 1e-9


def test_the_voltage_study_refuses_bad_input_with_exit_2(capsys):
    from legsea_tools import voltage_limit
    assert voltage_limit.main(["--limits", "12,x"]) == 2
    assert voltage_limit.main(["--limits", "-1"]) == 2
    assert voltage_limit.main(["--loops", "walking"]) == 2
    err = capsys.readouterr().err
    assert err.count("voltage_limit: error:") == 3 and "Traceback" not in err


def test_the_voltage_study_counts_the_samples_at_the_limit():
    from legsea_tools import voltage_limit
    row = voltage_limit.measure("default", 12.0, 5.0)
    assert row["status"] == "ok" and row["peak_U_v"] == pytest.approx(12.0, rel=1e-12)
    assert 0.05 < row["at_limit"] < 0.5 and row["max_e1"] > 0.02    # the start-up at 12 V


@pytest.mark.fmu
@pytest.mark.parametrize("name", ["LegSeaPlant", "fmi3/LegSeaPlant", "LegSeaPlantNative", "fmi3/LegSeaPlantNative"])
def test_every_plant_fmu_has_the_limit_and_clips_with_its_sign(built_fmus, name):
    import numpy as np
    from fmpy import simulate_fmu
    u = np.array([(0.0, -50.0, 0.0)], dtype=[("time", float), ("U_eq", float), ("tau_D", float)])
    r = simulate_fmu(str(built_fmus / f"{name}.fmu"), stop_time=0.02, output_interval=1e-3,
                     start_values={"U_v_max": 12.0}, input=u)
    # U_eq = -50 asks for 5.68 (zeta x_C' + 50) ~ +284 V: clipped at +12 V after the first step
    assert r["U_v"][0] == 0.0 and list(r["U_v"][1:]) == [12.0] * (len(r) - 1)
    free = simulate_fmu(str(built_fmus / f"{name}.fmu"), stop_time=0.02, output_interval=1e-3, input=u)
    assert free["U_v"][-1] > 250.0 and free["phi"][-1] != r["phi"][-1]
