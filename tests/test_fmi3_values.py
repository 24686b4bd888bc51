"""FMI 3 values that are not Float64: a Float32 output that is not a whole number is read as
the float it is (a master that read Float32 through an integer accessor would record 1 for
1.75); FMI 3 input and output derivatives and FMU state through the instance API."""
import os
from pathlib import Path

import pytest

from cosim.master import simulate
from cosim.ssp import load_system

REF = Path(os.environ.get("COSIM_REFERENCE_FMUS",
                          Path(__file__).resolve().parents[1].parent / "shared" / "reference-fmus")).resolve()
pytestmark = [pytest.mark.fmu, pytest.mark.skipif(not REF.is_dir(), reason=f"no Reference FMUs at {REF}")]


@pytest.mark.parametrize("value", [1.75, -0.3125, 1e-3])
def test_a_float32_output_is_recorded_as_the_float_it_is(value):
    spec = load_system(str(REF / "fmi3" / "Feedthrough.fmu"))
    r = simulate(spec, stop=0.1, step=0.1, overrides={"Feedthrough.Float32_continuous_input": value,
                                                      "Feedthrough.Float32_discrete_input": value})
    assert r.ok, r.message
    row = dict(zip(r.columns, r.rows[-1]))
    import ctypes
    f32 = ctypes.c_float(value).value          # what a Float32 holds
    assert row["Feedthrough.Float32_continuous_output"] == f32
    assert row["Feedthrough.Float32_discrete_output"] == f32
    assert isinstance(row["Feedthrough.Float32_continuous_output"], float)


def test_fmu_state_round_trip_through_the_instance_api(tmp_path):
    """get_state / step / set_state / step again: the same outputs (FMI 3 VanDerPol)."""
    from cosim.checking import check_system
    from cosim.cosimulation import CoSimulation
    from cosim.graph import stepping_order
    spec = load_system(str(REF / "fmi3" / "VanDerPol.fmu"))
    cs = check_system(spec)
    assert cs.models["VanDerPol"].capabilities.can_get_and_set_state
    with CoSimulation(cs, stepping_order(cs), "gauss-seidel", 0.0, 1.0, 0.1) as sim:
        sim.initialize()
        inst = sim.seq[0]
        inst.step(0.0, 0.1)
        inst.read_outputs(0.1)
        s = inst.get_state(0.1)
        inst.step(0.1, 0.1)
        inst.read_outputs(0.2)
        first = list(inst.values)
        inst.set_state(s, 0.2)
        inst.read_outputs(0.1)
        inst.step(0.1, 0.1)
        inst.read_outputs(0.2)
        assert inst.values == first
        inst.free_state(s)


def test_record_takes_any_variable_and_an_fmu_without_outputs_records_its_states():
    """Dahlquist (FMI 2) has the output x only; its parameter k and the derivative der(x) can be
    recorded by name; VanDerPol.* stays with its outputs x0, x1, VanDerPol.m* adds its parameter mu."""
    spec = load_system(str(REF / "fmi2" / "Dahlquist.fmu"))
    r = simulate(spec, stop=1.0, step=0.1, record=["Dahlquist.x", "Dahlquist.k", "Dahlquist.der(x)"])
    assert r.ok and r.columns == ["time", "Dahlquist.x", "Dahlquist.der(x)", "Dahlquist.k"]   # the model's order
    t, x, dx, k = r.rows[-1]
    assert k == 1.0 and dx == pytest.approx(-k * x, rel=1e-12)
    spec = load_system(str(REF / "fmi3" / "VanDerPol.fmu"))
    r = simulate(spec, stop=0.5, step=0.1, record=["VanDerPol.*"])
    assert r.columns == ["time", "VanDerPol.x0", "VanDerPol.x1"]
    r = simulate(spec, stop=0.5, step=0.1, record=["VanDerPol.x*", "VanDerPol.m*"])
    assert r.columns == ["time", "VanDerPol.x0", "VanDerPol.x1", "VanDerPol.mu"] and r.rows[-1][-1] == 1.0


def test_an_fmu_without_outputs_records_its_continuous_states_and_says_so():
    from types import SimpleNamespace as NS
    from cosim.fmitypes import recorded_variables
    x = NS(name="x", type="Real", causality="local", dimensions=None)
    dx = NS(name="der(x)", type="Real", causality="local", derivative=x, dimensions=None)
    k = NS(name="k", type="Real", causality="parameter", dimensions=None)
    md = NS(modelVariables=[x, dx, k], derivatives=[NS(variable=dx)])
    got, note = recorded_variables(md, "hello")
    assert got == [x] and note == "component 'hello' has no outputs: its continuous state x recorded"
    got, note = recorded_variables(md, "hello", ["hello.k"])
    assert got == [k] and note == ""


def test_array_cells_read_back_exactly():
    """An FMI 3 array in a CSV cell: %.17g per element (16 digits would lose 1/3's last bit),
    whole numbers without a fraction as FMPy writes them."""
    from cosim.recording import cell
    vals = (0.1, 1 / 3, 2.0 / 7, 1.0, -2.5e-300)
    text = cell(vals)
    assert tuple(float(x) for x in text.split()) == vals
    assert cell((1.0, 2.5)) == "1 2.5"
