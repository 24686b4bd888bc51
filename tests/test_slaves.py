"""Slaves instantiated directly (no binary): adapters, feedthrough, state, errors."""
import pytest

from conftest import load_slave
from legsea_core import controller as ctl
from legsea_core import plant as pl
from legsea_core.params import ControllerParams, PlantParams

plant_mod = load_slave("src/plant_fmu/legsea_plant_slave.py")
ctrl_mod = load_slave("src/controller_fmu/legsea_mrac_slave.py")
ref_mod = load_slave("src/reference_fmu/legsea_gait_slave.py")


def make(cls):
    s = cls(instance_name="test", resources=".")
    vr = {v.name: v.value_reference for v in s.vars.values()}
    return s, vr


def get(s, vr, *names):
    return s.get_real([vr[n] for n in names])


def test_plant_slave_steps_the_core_model():
    s, vr = make(plant_mod.LegSeaPlant)
    s.setup_experiment(0.0, None, None)
    s.set_real([vr["D"], vr["phi0"]], [0.8, 0.25])
    s.exit_initialization_mode()
    assert get(s, vr, "phi")[0] == 0.25
    s.set_real([vr["U_eq"], vr["tau_D"]], [0.3, 0.01])
    assert s.do_step(0.0, 2.5e-3)
    c = PlantParams(D=0.8).derived()
    x = pl.advance(pl.initial_state(c, 0.25, 0, 0, 0), (0.3, 0.01), c, 0.0, 2.5e-3, 1e-3)
    assert get(s, vr, "phi", "phi_dot", "tau_sea", "tau_sea_dot", "delta", "L_sea", "F_sea") == \
        list(pl.outputs(x, c))


def test_plant_state_rollback_is_bit_for_bit():
    s, vr = make(plant_mod.LegSeaPlant)
    s.exit_initialization_mode()
    s.set_real([vr["U_eq"]], [0.5])
    s.do_step(0.0, 1e-3)
    snap = s._get_fmu_state()
    s.do_step(1e-3, 1e-3)
    first = get(s, vr, "phi", "phi_dot", "tau_sea", "tau_sea_dot")
    s.do_step(2e-3, 1e-3)
    s._set_fmu_state(s._fmu_state_from_bytes(s._fmu_state_to_bytes(snap)))
    s.do_step(1e-3, 1e-3)
    assert get(s, vr, "phi", "phi_dot", "tau_sea", "tau_sea_dot") == first


def test_controller_has_direct_feedthrough_and_matches_the_core():
    s, vr = make(ctrl_mod.MracBacksteppingController)
    s.exit_initialization_mode()
    names = ["r", "r_dot", "r_ddot", "x1", "x2", "z1", "z2"]
    u = [0.5, 0.1, 0.0, 0.2, 0.05, 0.3, 0.0]
    s.set_real([vr[n] for n in names], u)
    cc = ctl.constants(ControllerParams())
    st = ctl.latch(ctl.initial_state(cc.params), [0.0] * 7)
    assert get(s, vr, "U_eq")[0] == ctl.outputs(cc, st, u).U_eq      # no doStep needed
    u2 = list(u)
    u2[3] = 0.21
    s.set_real([vr["x1"]], [0.21])
    assert get(s, vr, "U_eq")[0] == ctl.outputs(cc, st, u2).U_eq
    assert s.do_step(0.0, 1e-3)
    st = ctl.step(cc, st, u2, 1e-3)
    assert get(s, vr, "Kx1", "Kr", "xm2") == [st[ctl.KX1], st[ctl.KR], st[ctl.XM2]]


def test_controller_state_rollback_includes_the_adaptive_gains():
    s, vr = make(ctrl_mod.MracBacksteppingController)
    s.set_string([vr["derivative_mode"]], ["filtered"])
    s.exit_initialization_mode()
    names = [vr[n] for n in ("r", "x1", "x2", "z1")]
    s.set_real(names, [0.5, 0.2, 0.1, 0.3])
    s.do_step(0.0, 1e-3)
    snap = s._get_fmu_state()
    s.set_real(names, [0.5, 0.21, 0.11, 0.31])
    s.do_step(1e-3, 1e-3)
    first = get(s, vr, "U_eq", "Kx1", "Kx2", "Kr", "Theta1", "Theta2", "xm1")
    s.set_real(names, [0.4, 0.0, 0.0, 0.0])
    s.do_step(2e-3, 1e-3)
    s._set_fmu_state(snap)
    s.set_real(names, [0.5, 0.21, 0.11, 0.31])
    s.do_step(1e-3, 1e-3)
    assert get(s, vr, "U_eq", "Kx1", "Kx2", "Kr", "Theta1", "Theta2", "xm1") == first


def test_a_bad_parameter_is_logged_and_refuses_to_step():
    s, vr = make(plant_mod.LegSeaPlant)
    s.set_real([vr["m"]], [-2.0])
    s.exit_initialization_mode()
    assert s.do_step(0.0, 1e-3) is False
    msgs = [m.msg for m in s.log_queue]
    assert any("`m` must be positive, got -2.0" in m for m in msgs)


def test_singularity_stops_the_plant_with_a_message():
    s, vr = make(plant_mod.LegSeaPlant)
    s.set_real([vr["phi0"], vr["phi_dot0"]], [-0.5, -30.0])
    s.exit_initialization_mode()
    ok = all(s.do_step(k * 1e-3, 1e-3) for k in range(20))
    assert not ok
    assert any("left the SEA's working range (-0.5489, 2.5926) rad" in m.msg for m in s.log_queue)


def test_reference_slave_fourier_and_table(tmp_path):
    s, vr = make(ref_mod.GaitReference)
    s.set_real([vr["period"]], [2.0])
    s.exit_initialization_mode()
    s.do_step(0.0, 0.5)
    from legsea_core.params import ReferenceParams
    from legsea_core.reference import fourier
    assert get(s, vr, "r", "r_dot", "r_ddot") == list(fourier(ReferenceParams(period=2.0), 0.5))
    f = tmp_path / "gait.csv"
    f.write_text("t,angle\n0,0\n1,0.5\n2,0\n")
    s2, vr2 = make(ref_mod.GaitReference)
    s2.set_string([vr2["table_file"]], [str(f)])
    s2.set_real([vr2["scale"]], [2.0])
    s2.exit_initialization_mode()
    s2.do_step(0.0, 1.0)
    assert get(s2, vr2, "r")[0] == pytest.approx(1.0)


def test_model_description_declares_dependencies_and_units():
    s, vr = make(ctrl_mod.MracBacksteppingController)
    root = s.to_xml()
    names = [sv.get("name") for sv in root.find("ModelVariables")]
    outs = {names[int(u.get("index")) - 1]: u.get("dependencies")
            for u in root.find("ModelStructure/Outputs")}
    assert outs["Kx1"] == ""
    assert {names[int(i) - 1] for i in outs["U_eq"].split()} == {"r", "r_dot", "r_ddot", "x1", "x2", "z1", "z2", "r_dddot"}
    assert {names[int(i) - 1] for i in outs["e1"].split()} == {"x1"}
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    assert {"rad", "N.m", "m/s2"} <= units
