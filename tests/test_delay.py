"""SampleDelay: the plant's outputs one communication step late (docs/hil.md, "The exact
simulated counterpart"), its slave, and walking_delayed.ssd."""
import numpy as np
import pytest

from conftest import load_slave
from cosim import load_system, simulate
from legsea_core.components import DELAY, PLANT

delay_mod = load_slave("src/delay_fmu/legsea_delay_slave.py")
NAMES = PLANT.output_names()
IN = [f"{n}_in" for n in NAMES]


def make():
    s = delay_mod.SampleDelay(instance_name="delay", resources=".")
    vr = {v.name: v.value_reference for v in s.vars.values()}
    return s, vr


def put(s, vr, values):
    s.set_real([vr[n] for n in IN], list(values))


def out(s, vr):
    return s.get_real([vr[n] for n in NAMES])


def u(k):
    """Distinct inputs for step k (every signal different, every step different)."""
    return [float(100 * k + j + 0.5) for j in range(len(NAMES))]


def test_declared_from_the_plant_outputs_without_feedthrough():
    assert [s.name for s in DELAY.outputs] == list(NAMES)
    assert [s.name for s in DELAY.inputs] == IN
    assert [s.unit for s in DELAY.inputs] == [s.unit for s in DELAY.outputs] == [s.unit for s in PLANT.outputs]
    assert DELAY.feedthrough == {}
    s, _ = make()
    root = s.to_xml()
    names = [sv.get("name") for sv in root.find("ModelVariables")]
    deps = {names[int(x.get("index")) - 1]: x.get("dependencies") for x in root.find("ModelStructure/Outputs")}
    assert deps == {n: "" for n in NAMES}                 # after initialization: state only
    # in initialization mode the outputs are the inputs: InitialUnknowns depend on all knowns
    assert all(x.get("dependencies") is None for x in root.find("ModelStructure/InitialUnknowns"))


def test_initial_outputs_are_the_inputs_then_one_step_shift():
    """Gauss-Seidel after the plant: inputs set, doStep, outputs read. After doStep k the
    outputs are the inputs of step k-1; after doStep 0 those of initialization (y_0)."""
    s, vr = make()
    s.setup_experiment(0.0, None, None)
    put(s, vr, [9.0] * len(NAMES))
    assert out(s, vr) == [9.0] * len(NAMES)
    put(s, vr, u(-1))                      # changed after a read, still in initialization mode
    assert out(s, vr) == u(-1)
    s.exit_initialization_mode()
    assert out(s, vr) == u(-1)             # y_0
    for k in range(6):
        put(s, vr, u(k))
        assert out(s, vr) == (u(-1) if k == 0 else u(k - 2))   # outputs are state: not the new inputs
        assert s.do_step(k * 1e-3, 1e-3)
        assert out(s, vr) == u(k - 1), k


def test_a_host_that_sets_no_input_before_the_first_step():
    """fmi2host.c / fmpy order at step 0: inputs set in initialization mode, none after: the
    first step outputs them (they are still the initial inputs)."""
    s, vr = make()
    s.setup_experiment(0.0, None, None)
    put(s, vr, u(0))
    s.exit_initialization_mode()
    assert s.do_step(0.0, 1e-3)
    assert out(s, vr) == u(0)
    put(s, vr, u(1))
    assert s.do_step(1e-3, 1e-3)
    assert out(s, vr) == u(0)
    put(s, vr, u(2))
    assert s.do_step(2e-3, 1e-3)
    assert out(s, vr) == u(1)


def test_state_rollback_is_bit_for_bit():
    s, vr = make()
    put(s, vr, u(0))
    s.exit_initialization_mode()
    put(s, vr, u(1))
    s.do_step(0.0, 1e-3)
    snap = s._get_fmu_state()
    put(s, vr, u(2))
    s.do_step(1e-3, 1e-3)
    put(s, vr, u(3))
    s.do_step(2e-3, 1e-3)
    first = out(s, vr)
    s._set_fmu_state(s._fmu_state_from_bytes(s._fmu_state_to_bytes(snap)))
    put(s, vr, u(2))
    s.do_step(1e-3, 1e-3)
    put(s, vr, u(3))
    s.do_step(2e-3, 1e-3)
    assert out(s, vr) == first == u(2)


@pytest.mark.fmu
def test_fmpy_validate_and_the_binary(built_fmus):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.validation import validate_fmu
    path = str(built_fmus / "SampleDelay.fmu")
    assert validate_fmu(path) == []
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="SampleDelay", instanceName="d")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal([vr[n] for n in IN], u(-1))
    assert f.getReal([vr[n] for n in NAMES]) == u(-1)
    f.exitInitializationMode()
    for k in range(3):
        f.setReal([vr[n] for n in IN], u(k))
        f.doStep(k * 1e-3, 1e-3)
        assert f.getReal([vr[n] for n in NAMES]) == u(k - 1)
    f.terminate()
    f.freeInstance()


@pytest.mark.fmu
def test_walking_delayed_is_walking_with_the_plant_one_row_late(scenario_ssd):
    """In walking_delayed.ssd's order (the delay right after the plant) the delay's outputs at
    row k+1 are the plant's at row k, and at row 0 the plant's start values, bit for bit."""
    from legsea_tools.ssd import DELAY_ORDER
    spec = load_system(str(scenario_ssd("walking_delayed")))
    assert spec.order == list(DELAY_ORDER)
    df = simulate(spec, stop=0.3).df
    assert len(df) == 301
    for n in NAMES:
        p, d = df[f"plant.{n}"].to_numpy(), df[f"delay.{n}"].to_numpy()
        assert d[0] == p[0], n
        np.testing.assert_array_equal(d[1:], p[:-1], err_msg=n)
    assert np.ptp(df["plant.phi"]) > 1e-3
    # stepped before the plant, the same component is two steps late (docs/hil.md)
    before = simulate(spec, stop=0.3, order=["reference", "disturbance", "delay", "plant", "controller"]).df
    p, d = before["plant.phi"].to_numpy(), before["delay.phi"].to_numpy()
    np.testing.assert_array_equal(d[2:], p[:-2])
