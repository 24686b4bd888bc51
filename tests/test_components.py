"""The component declarations (legsea_core.components) and what is derived from them."""
import math

import pytest

from conftest import load_slave
from legsea_core import components as comp
from legsea_core import closed_loop, controller, pid, plant
from legsea_core.component import assemble, flatten, values_of
from legsea_core.errors import ParameterError
from legsea_core.params import ControllerParams, PlantParams, ReferenceParams


def test_declared_outputs_are_the_core_outputs():
    # the state's outputs, then the motor voltage (legsea_core.supply; it reads the U_eq held)
    assert comp.PLANT.output_names() == plant.PlantOutputs._fields + ("U_v",)
    assert comp.MRAC.output_names() == controller.ControllerOutputs._fields
    assert comp.PID.output_names() == pid.PidOutputs._fields
    assert closed_loop.columns()[1:5] == [f"reference.{n}" for n in comp.GAIT.output_names()]


def test_flattening_rule_names_and_round_trip():
    names = [v.name for v in flatten(ControllerParams)]
    for n in ("gamma_x11", "gamma_x21", "Bm_1", "Bm_2", "P11", "P12", "P22", "nominal.D", "nominal.alpha",
              "xm0_1", "f2_mode", "derivative_mode"):
        assert n in names
    assert "P21" not in names
    assert [v.name for v in flatten(ReferenceParams)][4:8] == ["a1", "a2", "a3", "a4"]
    units = {v.name: v.unit for v in flatten(ControllerParams)}
    assert (units["xm0_1"], units["xm0_2"]) == ("rad", "rad/s")
    p = ControllerParams(gamma_x=((1.0, 0.5), (0.5, 2.0)), P=((2.0, 0.25), (0.25, 0.2)),
                         nominal=PlantParams(D=0.7, alpha=0.0))
    vs = flatten(ControllerParams)
    assert assemble(ControllerParams, values_of(p, vs)) == p
    # derived: NaN means None; 0 is a value (alpha = 0 can be set)
    d = values_of(ControllerParams(), vs)
    assert math.isnan(d[("nominal", "alpha")]) and assemble(ControllerParams, d).nominal.alpha is None
    assert assemble(ControllerParams, values_of(p, vs)).nominal.alpha == 0.0
    d[("P", 0, 0)] = 1.0
    with pytest.raises(ParameterError, match="`P`: set all of its elements"):
        assemble(ControllerParams, d)


def test_wires_are_checked_against_the_declarations():
    comp.check_wires()
    with pytest.raises(ParameterError, match="has no input 'x9'"):
        comp.check_wires(wires=(("plant", "phi", "controller", "x9"),))
    with pytest.raises(ParameterError, match="unit"):
        comp.check_wires(wires=(("plant", "phi_dot", "controller", "x1"),))


@pytest.mark.parametrize("rel,decl", [("src/plant_fmu/legsea_plant_slave.py", comp.PLANT),
                                      ("src/controller_fmu/legsea_mrac_slave.py", comp.MRAC),
                                      ("src/controller_fmu/legsea_pid_slave.py", comp.PID),
                                      ("src/reference_fmu/legsea_gait_slave.py", comp.GAIT),
                                      ("src/signal_fmu/legsea_signal_slave.py", comp.SIGNAL)])
def test_slaves_have_the_declared_variables(rel, decl):
    mod = load_slave(rel)
    s = getattr(mod, decl.name)(instance_name="t", resources=".")
    got = {v.name: (v.causality.name if v.causality else None) for v in s.vars.values()}
    want = {v.name: "parameter" for v in decl.variables()}
    want.update({x.name: "input" for x in decl.inputs})
    want.update({x.name: "output" for x in decl.outputs})
    assert got == want


def test_a_field_added_to_ControllerParams_appears_in_the_fmu_with_no_slave_edit():
    # what another engineer does: a new scalar float with _meta (here on a subclass)
    import dataclasses
    from legsea_core.params import _meta
    from legsea_fmi import ComponentSlave

    @dataclasses.dataclass(frozen=True)
    class MoreParams(ControllerParams):
        sigma_mod: float = dataclasses.field(default=0.0, metadata=_meta("1/s", "sigma-modification rate"))
        law: str = dataclasses.field(default="plain", metadata=_meta("", "adaptive law"))

    seen = []
    decl = dataclasses.replace(comp.MRAC, name="More", parameters=(comp.ParameterGroup(MoreParams),),
                               constants=lambda p: (seen.append(p), controller.constants(p))[1])

    class More(ComponentSlave):
        component = decl
    s = More(instance_name="more")
    vr = {v.name: v.value_reference for v in s.vars.values()}
    assert "sigma_mod" in vr and "law" in vr
    s.set_real([vr["sigma_mod"]], [0.25])
    s.set_string([vr["law"]], ["robust"])
    s.exit_initialization_mode()
    assert (seen[-1].sigma_mod, seen[-1].law) == (0.25, "robust")
    root = s.to_xml()
    units = {sv.get("name"): (sv.find("Real").get("unit") if sv.find("Real") is not None else None)
             for sv in root.find("ModelVariables")}
    assert units["sigma_mod"] == "1/s"


def test_a_nested_parameter_error_names_the_parameter_as_the_fmu_does():
    """--set controller.nominal.k=0 said "`k` must be positive" (which k?): the nested group's
    message carries its prefix."""
    import pytest
    from legsea_core.component import assemble, flatten
    from legsea_core.errors import ParameterError
    from legsea_core.params import ControllerParams
    variables = flatten(ControllerParams)
    values = {v.path: v.start for v in variables}
    values[("nominal", "k")] = 0.0
    with pytest.raises(ParameterError, match=r"^`nominal\.k` must be positive, got 0\.0$"):
        assemble(ControllerParams, values)
