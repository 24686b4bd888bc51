"""`cosim pack SYSTEM.ssd -o SYSTEM.ssp`: the archive other SSP tools
import, with every source rewritten to resources/<file>; loading it back gives the same
system."""
import os
import zipfile

import pytest

from cosim import ConfigError
from cosim.cli import _main
from cosim.pack import pack
from cosim.ssp import load_system

HEAD = '''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="{name}"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping">
  <ssd:System name="{name}">{body}</ssd:System>
</ssd:SystemStructureDescription>'''


def _same_system(a, b):
    assert [(c.name, c.kind, c.implementation, c.parameters) for c in a.components] == \
           [(c.name, c.kind, c.implementation, c.parameters) for c in b.components]
    assert [(str(c), c.factor, c.offset) for c in a.connections] == \
           [(str(c), c.factor, c.offset) for c in b.connections]
    assert (a.start_time, a.stop_time, a.step_size, a.algorithm) == \
           (b.start_time, b.stop_time, b.step_size, b.algorithm)


@pytest.mark.fmu
def test_walking_round_trip(built_fmus, tmp_path):
    """scenarios/walking.ssd as shipped (sources ../fmus/...) next to a built fmus/ folder."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "fmus").symlink_to(built_fmus, target_is_directory=True)
    ssd = tmp_path / "scenarios" / "walking.ssd"
    ssd.write_text(open(os.path.join(root, "scenarios", "walking.ssd")).read())
    out = tmp_path / "walking.ssp"
    assert _main(["pack", str(ssd), "-o", str(out)]) == 0
    with zipfile.ZipFile(out) as zf:
        names = sorted(zf.namelist())
        text = zf.read("SystemStructure.ssd").decode()
    assert names == sorted(["SystemStructure.ssd", "resources/GaitReference.fmu",
                            "resources/MracBacksteppingController.fmu", "resources/LegSeaPlant.fmu",
                            "resources/SignalSource.fmu"])
    assert 'source="resources/LegSeaPlant.fmu"' in text and "../fmus" not in text
    loose, packed = load_system(str(ssd)), load_system(str(out))
    _same_system(loose, packed)
    assert all("/resources/" in c.source for c in packed.components)
    from cosim.master import simulate
    r = simulate(packed, stop=0.02)
    assert r.status == "ok" and len(r.rows) == 21


def test_every_kind_of_source_is_carried_and_names_do_not_collide(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "a" / "m.fmu").write_bytes(b"one")
    (tmp_path / "b" / "m.fmu").write_bytes(b"two")
    (tmp_path / "tab.csv").write_text("time,y\n0,1\n1,2\n")
    (tmp_path / "p.ssv").write_text(
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="A.k"><ssv:Real value="2"/>'
        '</ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')
    (tmp_path / "p.ssm").write_text(
        '<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
        'version="1.0"><ssm:MappingEntry source="A.k" target="A.gain"/></ssm:ParameterMapping>')
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "inner.fmu").write_bytes(b"three")
    (tmp_path / "sub" / "inner.ssd").write_text(HEAD.format(name="inner", body=(
        '<ssd:Elements><ssd:Component name="I" source="inner.fmu"/></ssd:Elements>')))
    body = ('<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv">'
            '<ssd:ParameterMapping source="p.ssm"/></ssd:ParameterBinding></ssd:ParameterBindings>'
            '<ssd:Elements>'
            '<ssd:Component name="A" source="a/m.fmu" implementation="CoSimulation"/>'
            '<ssd:Component name="B" source="b/m.fmu"/>'
            '<ssd:Component name="T" type="text/csv" source="tab.csv"/>'
            '<ssd:Component name="S" type="application/x-ssp-definition" source="sub/inner.ssd"/>'
            '</ssd:Elements>'
            '<ssd:Connections><ssd:Connection startElement="T" startConnector="y" endElement="A" '
            'endConnector="u"><ssc:LinearTransformation factor="2" offset="1"/></ssd:Connection>'
            '</ssd:Connections>')
    ssd = tmp_path / "sys.ssd"
    ssd.write_text(HEAD.format(name="sys", body=body))
    out = tmp_path / "out" / "sys.ssp"
    out.parent.mkdir()
    names = pack(str(ssd), str(out))
    assert names == ["SystemStructure.ssd", "resources/inner.ssp", "resources/m.fmu",
                     "resources/m_2.fmu", "resources/p.ssm", "resources/p.ssv", "resources/tab.csv"]
    with zipfile.ZipFile(out) as zf:
        assert zf.read("resources/m.fmu") == b"one" and zf.read("resources/m_2.fmu") == b"two"
    loose, packed = load_system(str(ssd)), load_system(str(out))
    _same_system(loose, packed)
    assert packed.component("A").parameters == {"gain": 2.0}
    assert packed.component("S.I").source.endswith("inner.fmu")


def test_refuses_to_overwrite_an_input(tmp_path):
    (tmp_path / "m.fmu").write_bytes(b"x")
    ssd = tmp_path / "s.ssd"
    ssd.write_text(HEAD.format(name="s", body='<ssd:Elements><ssd:Component name="A" source="m.fmu"/></ssd:Elements>'))
    for target in (ssd, tmp_path / "m.fmu"):
        with pytest.raises(ConfigError, match="is an input|is the input"):
            pack(str(ssd), str(target))
    assert (tmp_path / "m.fmu").read_bytes() == b"x"
    assert _main(["pack", str(ssd), "-o", str(ssd)]) == 2
    assert "SystemStructureDescription" in ssd.read_text()


def test_a_missing_file_is_named_and_nothing_is_written(tmp_path):
    ssd = tmp_path / "s.ssd"
    ssd.write_text(HEAD.format(name="s", body='<ssd:Elements><ssd:Component name="A" source="gone.fmu"/></ssd:Elements>'))
    with pytest.raises(ConfigError, match=r"component 'A': 'gone.fmu' .* does not exist \(run `cosim build`\?\)"):
        pack(str(ssd), str(tmp_path / "s.ssp"))
    assert sorted(os.listdir(tmp_path)) == ["s.ssd"]
