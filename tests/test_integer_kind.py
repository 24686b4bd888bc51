"""The Integer parameter kind of the component declarations: an int field is an FMI 2 Integer
and an FMI 3 Int32 parameter (legsea_fmi), set and read through fmpy; the NetworkBridge's
``port`` is one, and old system files that bind it as a Real still run."""
import textwrap
import xml.etree.ElementTree as ET
import zipfile

import pytest

from legsea_core.component import flatten, values_of
from legsea_tools.build import BUNDLED, _bundled

# a component with an Integer parameter `n` (and a Real `k`): y = n * k
DECL = '''
from dataclasses import dataclass, field
from legsea_core.component import Component, ParameterGroup, Signal
from legsea_core.errors import ParameterError
from legsea_core.params import _Validated, _meta


@dataclass(frozen=True)
class CountParams(_Validated):
    n: int = field(default=7, metadata=_meta("", "a count", variability="fixed"))
    k: float = field(default=0.5, metadata=_meta("1", "a gain"))

    def __post_init__(self):
        if not isinstance(self.n, int) or isinstance(self.n, bool):
            raise ParameterError(f"`n` must be an int, got {self.n!r}")


COUNT = Component(name="{name}", description="n * k", parameters=(ParameterGroup(CountParams),),
                  inputs=(), outputs=(Signal("y", "1", "n * k"),), feedthrough={},
                  constants=lambda p: p, initial_state=lambda p, t0: [t0],
                  evaluate=lambda p, s, u, h: ((p.n * p.k,), None), step=lambda p, s, u, t, h, aux: [t + h])
'''


def _build(tmp_path, fmi):
    name = f"CountProbe{fmi}"
    src = tmp_path / f"src{fmi}"
    src.mkdir()
    (src / f"countdecl{fmi}.py").write_text(DECL.replace("{name}", name))
    if fmi == 2:
        from pythonfmu import FmuBuilder
        body = f"from legsea_fmi import ComponentSlave\nfrom countdecl2 import COUNT\n\n\nclass {name}(ComponentSlave):\n    component = COUNT\n"
    else:
        from pythonfmu3 import FmuBuilder
        body = (f"from pythonfmu3 import Fmi3Slave\nfrom legsea_fmi.fmi3 import ComponentSlave3\nfrom countdecl3 import COUNT\n\n\n"
                f"class {name}(ComponentSlave3, Fmi3Slave):\n    component = COUNT\n")
    script = src / f"countslave{fmi}.py"
    script.write_text(textwrap.dedent(body))
    out = tmp_path / f"out{fmi}"
    out.mkdir()
    path = FmuBuilder.build_FMU(script, dest=out, project_files=[_bundled(p) for p in BUNDLED]
                                + [src / f"countdecl{fmi}.py"])
    return str(path)


def _md(path):
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_an_int_field_flattens_to_an_integer_variable():
    from legsea_core.bridge import BridgeParams
    v = {x.name: x for x in flatten(BridgeParams)}
    assert (v["port"].kind, v["port"].start, type(v["port"].start)) == ("Integer", 50510, int)
    assert v["timeout"].kind == "Real"
    vals = values_of(BridgeParams(), flatten(BridgeParams))
    assert type(vals[("port",)]) is int


@pytest.mark.parametrize("fmi", [2, 3])
def test_an_integer_parameter_in_both_fmi_versions(tmp_path, fmi):
    from fmpy import read_model_description, simulate_fmu
    path = _build(tmp_path, fmi)
    root = _md(path)
    if fmi == 2:
        sv = next(s for s in root.iter("ScalarVariable") if s.get("name") == "n")
        typ = sv.find("Integer")
        assert typ is not None and typ.get("start") == "7", ET.tostring(sv)
        assert sv.find("Real") is None
    else:
        sv = next(s for s in root.find("ModelVariables") if s.get("name") == "n")
        assert sv.tag == "Int32" and sv.get("start") == "7", ET.tostring(sv)
        assert sv.get("unit") is None
    assert sv.get("causality") == "parameter" and sv.get("variability") == "fixed"
    md = read_model_description(path)
    var = next(v for v in md.modelVariables if v.name == "n")
    assert var.type == ("Integer" if fmi == 2 else "Int32")
    # set through fmpy's typed setter: the output sees the integer
    r = simulate_fmu(path, stop_time=0.002, output_interval=0.001, start_values={"n": 3, "k": 2.0},
                     output=["y"])
    assert list(r["y"]) == [6.0, 6.0, 6.0]
    r = simulate_fmu(path, stop_time=0.001, output_interval=0.001, output=["y"])
    assert r["y"][-1] == 3.5


@pytest.mark.parametrize("fmi", [2, 3])
def test_an_integer_parameter_set_and_read_back(tmp_path, fmi):
    from fmpy import extract, read_model_description
    path = _build(tmp_path, fmi)
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = extract(path, unzipdir=str(tmp_path / "x"))
    if fmi == 2:
        from fmpy.fmi2 import FMU2Slave
        f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="i")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        assert f.getInteger([vr["n"]]) == [7]
        f.setInteger([vr["n"]], [41])
        f.exitInitializationMode()
        assert f.getInteger([vr["n"]]) == [41]
        assert f.getReal([vr["y"]]) == [20.5]
    else:
        from fmpy.fmi3 import FMU3Slave
        f = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="i")
        f.instantiate()
        f.enterInitializationMode()
        assert f.getInt32([vr["n"]]) == [7]
        f.setInt32([vr["n"]], [41])
        f.exitInitializationMode()
        assert f.getInt32([vr["n"]]) == [41]
        assert f.getFloat64([vr["y"]]) == [20.5]
    f.terminate()
    f.freeInstance()


def _hil(tmp_path, built_fmus, port_xml):
    from legsea_tools import ROOT
    text = (ROOT / "scenarios" / "walking_hil.ssd").read_text().replace('source="../fmus/', f'source="{built_fmus}/')
    assert '<ssv:Integer value="50510"/>' in text
    p = tmp_path / "hil.ssd"
    p.write_text(text.replace('<ssv:Integer value="50510"/>', port_xml))
    return str(p)


def test_the_bridge_port_is_an_integer_and_old_real_bindings_still_load(built_fmus, tmp_path):
    from cosim import ConfigError, load_system
    from cosim.checking import check_system
    sv = next(s for s in _md(str(built_fmus / "NetworkBridge.fmu")).iter("ScalarVariable") if s.get("name") == "port")
    assert sv.find("Integer").get("start") == "50510" and sv.find("Real") is None
    for xml in ('<ssv:Integer value="50510"/>', '<ssv:Real value="50510.0"/>'):
        cs = check_system(load_system(_hil(tmp_path, built_fmus, xml)))
        assert cs.values["plant"]["port"] == 50510 and type(cs.values["plant"]["port"]) is int, xml
    path = _hil(tmp_path, built_fmus, '<ssv:Real value="50510.5"/>')
    with pytest.raises(ConfigError) as ei:
        load_system(path)
    assert len(ei.value.problems) == 1
    msg = str(ei.value)
    assert "parameter 'port' = 50510.5 is a Real value but plant.port is Integer: give a whole number" in msg
    assert msg.count(path) == 1, msg          # the file named once


def test_an_integer_beyond_its_type_is_refused_not_wrapped(built_fmus, tmp_path):
    # 2**32 + 50510 would reach the FMU as 50510 through a 32-bit fmi2Integer
    from cosim import ConfigError, load_system
    from cosim.checking import check_system
    spec = load_system(_hil(tmp_path, built_fmus, '<ssv:Integer value="50510"/>'))
    with pytest.raises(ConfigError, match=r"--set plant.port: '4295017806' is outside the range of port, "
                                          r"of type Integer \(-2147483648..2147483647\)"):
        check_system(spec, {"plant.port": "4295017806"})
    assert check_system(spec, {"plant.port": "2147483647"}).values["plant"]["port"] == 2 ** 31 - 1


def test_the_c_fmus_generator_refuses_an_integer_parameter_by_name():
    from legsea_core.bridge import BRIDGE
    from legsea_tools.native import NativeBuildError, declared_variables
    with pytest.raises(NativeBuildError, match="variable 'port' is Integer; this C FMU handles Real and String "
                                               "parameters only"):
        declared_variables(BRIDGE, strings=True)
