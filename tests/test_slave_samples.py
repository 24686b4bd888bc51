"""Slaves over several samples, against the core (direct instantiation, no binary).

The controller latches the previous sample when the first input of a new one
is set (its x2 feeds the backward difference of phi''), and the plant refuses
the first step that leaves the SEA's working range (sin delta <= 1e-3).
"""
import math

import pytest

from conftest import load_slave
from legsea_core import controller as ctl
from legsea_core import geometry
from legsea_core.params import ControllerParams, PlantParams

ctrl_mod = load_slave("src/controller_fmu/legsea_mrac_slave.py")
plant_mod = load_slave("src/plant_fmu/legsea_plant_slave.py")
NAMES = ["r", "r_dot", "r_ddot", "x1", "x2", "z1", "z2"]


def _make(cls):
    s = cls(instance_name="test", resources=".")
    return s, {v.name: v.value_reference for v in s.vars.values()}


def test_controller_latches_each_sample_for_the_difference_of_x2():
    s, vr = _make(ctrl_mod.MracBacksteppingController)
    s.exit_initialization_mode()
    cc = ctl.constants(ControllerParams())          # derivative_mode = "difference"
    st = ctl.initial_state(cc.params)
    prev = [0.0] * 7
    h = 1e-3
    for k in range(4):
        u = [0.3 + 0.01 * k, 0.1, 0.0, 0.2 + 0.002 * k, 0.05 + 0.03 * k * k, 0.3, 0.1 * k]
        s.set_real([vr[n] for n in NAMES], u)
        st = ctl.latch(st, prev)
        want = ctl.outputs(cc, st, u)
        got = s.get_real([vr["U_eq"], vr["v_1"], vr["xm2"]])
        assert got == pytest.approx([want.U_eq, want.v_1, want.xm2], rel=1e-14, abs=1e-300), k
        assert s.do_step(k * h, h)
        st = ctl.step(cc, st, u, h)
        prev = u
    # from the second sample on the difference of x2 is in use: the model mode gives another U
    cm = ctl.constants(ControllerParams(derivative_mode="model"))
    assert ctl.outputs(cm, st, prev).U_eq != pytest.approx(ctl.outputs(cc, st, prev).U_eq, rel=1e-6)


def test_plant_refuses_the_first_step_out_of_the_working_range():
    s, vr = _make(plant_mod.LegSeaPlant)
    s.set_real([vr["phi0"], vr["phi_dot0"]], [-0.52, -20.0])
    s.exit_initialization_mode()
    c = PlantParams().derived()
    h = 1e-5
    accepted = []
    for k in range(2000):
        if not s.do_step(k * h, h):
            break
        accepted.append(s.get_real([vr["phi"]])[0])
    else:
        pytest.fail("the plant never left the working range")
    assert len(accepted) > 5
    assert all(math.sin(geometry.delta(c, phi)) > 1e-3 for phi in accepted)
    # the last accepted angle is within one step's travel of the limit
    assert math.sin(geometry.delta(c, accepted[-1])) < 1e-3 + 5 * 20.0 * h
    assert any("left the SEA's working range" in m.msg for m in s.log_queue)
