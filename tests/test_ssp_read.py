"""SSP as other tools write it (and the SSP sources a user may give): SSP 1.0 and
2.0, nested and referenced systems flattened, .ssv/.ssm bindings and their precedence, unit
conversion along connections, CSV tables, URI sources, selective and bounded .ssp extraction,
ignored elements named. Parsing tests need no FMU run; the OMSimulator cases come from the
shared third-party folder (../shared/third-party beside the checkout, or COSIM_THIRD_PARTY)."""
import csv
import math
import os
import zipfile
from pathlib import Path

import pytest

from cosim import ConfigError
from cosim.ssp import load_system
from cosim.ssp_units import Unit, conversion, UnitMismatch
from cosim.table import CsvTable

ROOT = Path(__file__).resolve().parents[1]
THIRD = Path(os.environ.get("COSIM_THIRD_PARTY", ROOT.parent / "shared" / "third-party")).resolve()
needs_third = pytest.mark.skipif(not (THIRD / "dcmotor" / "dcmotor.ssp").is_file(),
                                 reason=f"no third-party cases at {THIRD} (set COSIM_THIRD_PARTY)")

HEAD = '''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="{v}" name="t"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping">
'''
TAIL = "</ssd:SystemStructureDescription>"


def _write(path: Path, body: str, version: str = "2.0") -> str:
    path.write_text(HEAD.format(v=version) + body + TAIL)
    return str(path)


def _comp(name, conns, extra="", source=None):
    """A component whose FMU need not exist: kinds and units come from its SSD connectors."""
    cs = "".join(f'<ssd:Connector name="{n}" kind="{k}"><ssc:Real{" unit=" + chr(34) + u + chr(34) if u else ""}/></ssd:Connector>'
                 for n, k, u in conns)
    return (f'<ssd:Component name="{name}" source="{source or name + ".fmu"}">'
            f'<ssd:Connectors>{cs}</ssd:Connectors>{extra}</ssd:Component>')


def _units(*defs):
    body = "".join(f'<ssc:Unit name="{n}"><ssc:BaseUnit {attrs}/></ssc:Unit>' for n, attrs in defs)
    return f"<ssd:Units>{body}</ssd:Units>"


def _con(a, ac, b, bc, extra=""):
    sa = f' startElement="{a}"' if a else ""
    sb = f' endElement="{b}"' if b else ""
    return f'<ssd:Connection{sa} startConnector="{ac}"{sb} endConnector="{bc}">{extra}</ssd:Connection>'


def _by_end(spec):
    return {(c.end_element, c.end_connector): c for c in spec.connections}


# ----------------------------------------------------------------------------- units

def test_unit_conversion_formula():
    rads = Unit("rad/s", (0, 0, -1, 0, 0, 0, 0, 1))
    rpm = Unit("rpm", (0, 0, -1, 0, 0, 0, 0, 1), 2 * math.pi / 60)
    f, o = conversion(rads, rpm)
    assert f == pytest.approx(60 / (2 * math.pi), rel=1e-15) and o == 0.0
    degc = Unit("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15)
    degf = Unit("degF", (0, 0, 0, 0, 1, 0, 0, 0), 5 / 9, 273.15 - 32 * 5 / 9)
    f, o = conversion(degc, degf)
    assert f * 100 + o == pytest.approx(212.0, abs=1e-12)       # boiling water
    assert f * -40 + o == pytest.approx(-40.0, abs=1e-12)
    with pytest.raises(UnitMismatch, match="different base units"):
        conversion(rads, Unit("N.m", (1, 2, -2, 0, 0, 0, 0, 0)))


# ----------------------------------------------------------------------------- nesting

NESTED = (_units(("rad/s", 's="-1" rad="1"'), ("rpm", 's="-1" rad="1" factor="0.10471975511965977"'),
                 ("Nm", 'kg="1" m="2" s="-2"'), ("N.m", 'kg="1" m="2" s="-2"'))
          + "")


def _nested_ssd(tmp_path, inner_unit="rpm"):
    """top: src -> S (system connector w_in, rpm) -> S.T (w, in) -> S.T.sink.w (rad/s)
    and S.T.sink.M -> S.T.M_out -> S.M_out -> top.back.M (reverse-written at the top)."""
    t_sys = ('<ssd:System name="T"><ssd:Connectors>'
             '<ssd:Connector name="w" kind="input"><ssc:Real/></ssd:Connector>'
             '<ssd:Connector name="M_out" kind="output"><ssc:Real unit="Nm"/></ssd:Connector>'
             '</ssd:Connectors><ssd:Elements>'
             + _comp("sink", [("w", "input", "rad/s"), ("M", "output", "N.m")])
             + '</ssd:Elements><ssd:Connections>'
             + _con(None, "w", "sink", "w") + _con("sink", "M", None, "M_out")
             + '</ssd:Connections></ssd:System>')
    s_sys = ('<ssd:System name="S"><ssd:Connectors>'
             f'<ssd:Connector name="w_in" kind="input"><ssc:Real unit="{inner_unit}"/></ssd:Connector>'
             '<ssd:Connector name="M_out" kind="output"><ssc:Real unit="Nm"/></ssd:Connector>'
             '</ssd:Connectors><ssd:Elements>' + t_sys + '</ssd:Elements><ssd:Connections>'
             + _con(None, "w_in", "T", "w", '<ssc:LinearTransformation factor="2" offset="1"/>')
             + _con("T", "M_out", None, "M_out")
             + '</ssd:Connections></ssd:System>')
    top = ('<ssd:System name="top"><ssd:Elements>'
           + _comp("src", [("w", "output", "rad/s")]) + s_sys
           + _comp("back", [("M", "input", "N.m")])
           + '</ssd:Elements><ssd:Connections>'
           + _con("src", "w", "S", "w_in", '<ssc:LinearTransformation factor="3" offset="0.5"/>')
           # written end-to-start, as easySSP does: S.M_out = 2 back.M + 1
           + _con("back", "M", "S", "M_out", '<ssc:LinearTransformation factor="2" offset="1"/>')
           + '</ssd:Connections></ssd:System>')
    return _write(tmp_path / "nested.ssd", top + NESTED)


def test_nested_systems_flatten_with_dotted_names_and_composed_conversions(tmp_path):
    spec = load_system(_nested_ssd(tmp_path))
    assert [c.name for c in spec.components] == ["src", "S.T.sink", "back"]
    assert spec.name == "top"
    cons = _by_end(spec)
    assert set(cons) == {("S.T.sink", "w"), ("back", "M")}
    c = cons[("S.T.sink", "w")]
    assert (c.start_element, c.start_connector) == ("src", "w")
    # src [rad/s] -> S.w_in [rpm]: x_rpm = (3 * k x + 0.5) with k = 60/(2 pi) (convert, then
    # transform); -> T.w (no unit: the value stays in rpm) -> 2 x + 1 -> sink.w [rad/s]: / k
    k = 60 / (2 * math.pi)
    x = 1.7
    y = ((3 * (k * x) + 0.5) * 2 + 1) / k
    assert c.factor * x + c.offset == pytest.approx(y, rel=1e-13)
    m = cons[("back", "M")]
    # traversed from its end: back.M = (S.M_out - 1) / 2 (Nm, N.m: the same base units)
    assert (m.start_element, m.start_connector, m.factor, m.offset) == ("S.T.sink", "M", 0.5, -0.5)


def test_base_unit_mismatch_is_an_error_naming_the_connection_and_both_units(tmp_path):
    with pytest.raises(ConfigError) as ei:
        load_system(_nested_ssd(tmp_path, inner_unit="Nm"))
    text = str(ei.value)
    assert "connection src.w -> S.w_in" in text and "'rad/s'" in text and "'Nm'" in text
    assert "different base units" in text


def test_unknown_unit_gives_one_warning_and_no_conversion(tmp_path):
    body = ('<ssd:System name="top"><ssd:Elements>'
            + _comp("a", [("y", "output", "furlong")]) + _comp("b", [("u", "input", "m")])
            + '</ssd:Elements><ssd:Connections>' + _con("a", "y", "b", "u")
            + '</ssd:Connections></ssd:System>' + _units(("m", 'm="1"')))
    spec = load_system(_write(tmp_path / "u.ssd", body))
    c = spec.connections[0]
    assert (c.factor, c.offset) == (1.0, 0.0)
    assert [w for w in spec.warnings if "'furlong' is not defined" in w] != []


def test_suppress_unit_conversion_keeps_only_the_transformation(tmp_path):
    body = ('<ssd:System name="top"><ssd:Elements>'
            + _comp("a", [("y", "output", "rad/s")]) + _comp("b", [("u", "input", "rpm")])
            + '</ssd:Elements><ssd:Connections>'
            + '<ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u" '
              'suppressUnitConversion="true"><ssc:LinearTransformation factor="2" offset="3"/></ssd:Connection>'
            + '</ssd:Connections></ssd:System>' + NESTED)
    c = load_system(_write(tmp_path / "s.ssd", body)).connections[0]
    assert (c.factor, c.offset) == (2.0, 3.0)
    body = body.replace(' suppressUnitConversion="true"', "")
    c = load_system(_write(tmp_path / "s2.ssd", body)).connections[0]
    k = 60 / (2 * math.pi)
    assert (c.factor, c.offset) == (pytest.approx(2 * k, rel=1e-14), 3.0)


def test_undriven_system_connector_input_warns(tmp_path):
    body = ('<ssd:System name="top"><ssd:Connectors>'
            '<ssd:Connector name="U" kind="input"><ssc:Real/></ssd:Connector></ssd:Connectors>'
            '<ssd:Elements>' + _comp("a", [("u", "input", None)])
            + '</ssd:Elements><ssd:Connections>' + _con(None, "U", "a", "u")
            + '</ssd:Connections></ssd:System>')
    spec = load_system(_write(tmp_path / "d.ssd", body))
    assert spec.connections == []
    assert any("input a.u is connected only to U" in w and "keeps its start value" in w
               for w in spec.warnings)


# ----------------------------------------------------------------------------- bindings

def _pset(params, name="p"):
    rows = "".join(f'<ssv:Parameter name="{n}"><ssv:{t} {a}/></ssv:Parameter>' for n, t, a in params)
    return (f'<ssv:ParameterSet version="1.0" name="{name}"><ssv:Parameters>{rows}'
            '</ssv:Parameters></ssv:ParameterSet>')


def _binding(params, prefix=None, mapping=""):
    pre = f' prefix="{prefix}"' if prefix is not None else ""
    return (f'<ssd:ParameterBinding{pre}><ssd:ParameterValues>{_pset(params)}'
            f'</ssd:ParameterValues>{mapping}</ssd:ParameterBinding>')


def test_values_of_every_type_and_precedence_of_levels(tmp_path):
    comp_b = ("<ssd:ParameterBindings>"
              + _binding([("k", "Real", 'value="1.5"'), ("n", "Int32", 'value="-3"'),
                          ("u8", "UInt8", 'value="200"'), ("f", "Float32", 'value="0.25"'),
                          ("on", "Boolean", 'value="true"'), ("s", "String", 'value="hi"'),
                          ("e", "Enumeration", 'value="Green"'), ("low", "Real", 'value="7"')])
              + "</ssd:ParameterBindings>")
    sub = ('<ssd:System name="S"><ssd:ParameterBindings>'
           + _binding([("c.low", "Real", 'value="8"'), ("c.mid", "Real", 'value="1"')])
           + '</ssd:ParameterBindings><ssd:Elements>'
           + _comp("c", [("y", "output", None)], comp_b) + '</ssd:Elements></ssd:System>')
    top = ('<ssd:System name="top"><ssd:ParameterBindings>'
           + _binding([("S.c.mid", "Real", 'value="2"')])
           + _binding([("mid", "Real", 'value="3"')], prefix="S.c.")      # later: wins
           + '</ssd:ParameterBindings><ssd:Elements>' + sub + '</ssd:Elements></ssd:System>')
    spec = load_system(_write(tmp_path / "b.ssd", top))
    p = spec.component("S.c").parameters
    assert p == {"k": 1.5, "n": -3, "u8": 200, "f": 0.25, "on": True, "s": "hi", "e": "Green",
                 "low": 8.0, "mid": 3.0}
    assert type(p["n"]) is int and type(p["on"]) is bool


def test_ssv_file_with_ssm_mapping_and_transformations(tmp_path):
    (tmp_path / "res").mkdir()
    (tmp_path / "res" / "v.ssv").write_text(
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="2.0" name="v">'
        '<ssv:Parameters>'
        '<ssv:Parameter name="g"><ssv:Real value="2.0" unit="mm"/></ssv:Parameter>'
        '<ssv:Parameter name="c.plain"><ssv:Real value="4.0"/></ssv:Parameter>'
        '<ssv:Parameter name="nobody.x"><ssv:Real value="4.0"/></ssv:Parameter>'
        '</ssv:Parameters><ssv:Units><ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/>'
        '</ssc:Unit></ssv:Units></ssv:ParameterSet>')
    (tmp_path / "res" / "m.ssm").write_text(
        '<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">'
        '<ssm:MappingEntry source="g" target="c.k"><ssc:LinearTransformation factor="4" offset="5"/>'
        '</ssm:MappingEntry><ssm:MappingEntry source="g" target="c.j"/>'
        '<ssm:MappingEntry source="" target="c.z"/></ssm:ParameterMapping>')
    top = ('<ssd:System name="top"><ssd:ParameterBindings>'
           '<ssd:ParameterBinding source="res/v.ssv"><ssd:ParameterMapping source="res/m.ssm"/>'
           '</ssd:ParameterBinding></ssd:ParameterBindings><ssd:Elements>'
           + _comp("c", [("y", "output", None)]) + '</ssd:Elements></ssd:System>')
    spec = load_system(_write(tmp_path / "m.ssd", top))
    # no FMU to read a unit from: the value is used as written (2.0), then 4 * 2 + 5
    assert spec.component("c").parameters == {"k": 13.0, "j": 2.0, "plain": 4.0}
    assert any("nobody.x" in w and "ignored" in w for w in spec.warnings)
    assert any("1 mapping entries with an empty source" in w for w in spec.warnings)


# ----------------------------------------------------------------------------- components

def test_referenced_ssd_is_flattened_under_the_component_and_its_bindings_win(tmp_path):
    inner = ('<ssd:System name="inner"><ssd:ParameterBindings>'
             + _binding([("g.k", "Real", 'value="1"'), ("g.j", "Real", 'value="1"')])
             + '</ssd:ParameterBindings><ssd:Elements>'
             + _comp("g", [("y", "output", None), ("u", "input", None)])
             + '</ssd:Elements></ssd:System>')
    (tmp_path / "sub dir").mkdir()
    _write(tmp_path / "sub dir" / "inner.ssd", inner)
    (tmp_path / "tab.csv").write_text("time,a\n0,1\n1,1\n1,5\n2,5\n")
    top = ('<ssd:System name="top"><ssd:Elements>'
           '<ssd:Component name="W" type="application/x-ssp-definition" source="sub%20dir/inner.ssd">'
           '<ssd:ParameterBindings>' + _binding([("g.k", "Real", 'value="9"')])
           + '</ssd:ParameterBindings></ssd:Component>'
           '<ssd:Component name="BC" type="text/csv" source="tab.csv"/>'
           '</ssd:Elements><ssd:Connections>'
           '<ssd:Connection startElement="BC" startConnector="a" endElement="W.g" endConnector="u"/>'
           '</ssd:Connections></ssd:System>')
    spec = load_system(_write(tmp_path / "w.ssd", top))
    g = spec.component("W.g")
    assert g.parameters == {"k": 9.0, "j": 1.0}
    assert g.source == str(tmp_path / "sub dir" / "g.fmu")
    bc = spec.component("BC")
    assert (bc.kind, bc.source) == ("table", str(tmp_path / "tab.csv"))
    c = spec.connections[0]
    assert (c.start_element, c.start_connector, c.end_element, c.end_connector) == ("BC", "a", "W.g", "u")
    assert any("dotted names" in w for w in spec.warnings)


def test_implementation_attribute_and_unzipped_fmu_folder(tmp_path):
    (tmp_path / "unz").mkdir()
    body = ('<ssd:System name="top"><ssd:Elements>'
            '<ssd:Component name="a" source="a.fmu" implementation="ModelExchange"/>'
            '<ssd:Component name="b" source="b.fmu" implementation="any"/>'
            '<ssd:Component name="c" source="unz"/></ssd:Elements></ssd:System>')
    spec = load_system(_write(tmp_path / "i.ssd", body))
    assert [c.implementation for c in spec.components] == ["ModelExchange", None, None]
    assert spec.component("c").source == str(tmp_path / "unz")


@pytest.mark.parametrize("source, message", [
    ("", "component 'a' has an empty source"),
    ("http://example.org/a.fmu", "only relative or file: URIs are supported, not http:"),
    ("ftp://x/a.fmu", "not ftp:"),
])
def test_sources_that_are_not_usable_uris_are_named(tmp_path, source, message):
    body = f'<ssd:System name="top"><ssd:Elements><ssd:Component name="a" source="{source}"/></ssd:Elements></ssd:System>'
    with pytest.raises(ConfigError, match=message):
        load_system(_write(tmp_path / "x.ssd", body, "1.0"))


def test_file_and_percent_encoded_sources_resolve(tmp_path):
    body = ('<ssd:System name="top"><ssd:Elements>'
            f'<ssd:Component name="a" source="file://{tmp_path}/my%20a.fmu"/>'
            '<ssd:Component name="b" source="sub/b%23.fmu"/></ssd:Elements></ssd:System>')
    spec = load_system(_write(tmp_path / "x.ssd", body))
    assert spec.component("a").source == str(tmp_path / "my a.fmu")
    assert spec.component("b").source == str(tmp_path / "sub" / "b#.fmu")


def test_non_zip_ssp_is_named(tmp_path):
    p = tmp_path / "x.ssp"
    p.write_text("<xml/>")
    with pytest.raises(ConfigError, match=r"x.ssp is not an SSP archive \(zip\)"):
        load_system(str(p))


def test_schema_of_each_version(tmp_path):
    body = '<ssd:System><ssd:Elements/></ssd:System>'        # no name: invalid in both
    with pytest.raises(ConfigError, match="SSP 2.0 schema"):
        load_system(_write(tmp_path / "a.ssd", body, "2.0"))
    with pytest.raises(ConfigError, match="SSP 1.0 schema"):
        load_system(_write(tmp_path / "b.ssd", body, "1.0"))


def test_unsupported_elements_are_named_in_one_warning(tmp_path):
    body = ('<ssd:System name="top"><ssd:Elements>'
            '<ssd:Component name="a" source="a.fmu"><ssd:ElementGeometry x1="0" y1="0" x2="1" y2="1"/></ssd:Component>'
            '</ssd:Elements><ssd:SignalDictionaries><ssd:SignalDictionary name="d" source="d.ssb"/></ssd:SignalDictionaries>'
            '<ssd:Annotations><ssc:Annotation type="com.vendor"><x/></ssc:Annotation></ssd:Annotations>'
            '</ssd:System>')
    spec = load_system(_write(tmp_path / "g.ssd", body))
    lines = [w for w in spec.warnings if "ignored:" in w]
    assert len(lines) == 1
    for name in ("ssd:SignalDictionaries", "annotation 'com.vendor'"):
        assert name in lines[0]
    # where things are drawn, and other tools' own annotations, change no result: not named
    assert "Geometry" not in lines[0]
    body2 = body.replace('type="com.vendor"', 'type="org.openmodelica"').replace(
        '<ssd:SignalDictionaries><ssd:SignalDictionary name="d" source="d.ssb"/></ssd:SignalDictionaries>', '')
    assert not [w for w in load_system(_write(tmp_path / "h.ssd", body2)).warnings if "ignored:" in w]


# ----------------------------------------------------------------------------- archives

def _ssp(tmp_path, extra=(), fmu_bytes=b"PK"):
    body = '<ssd:System name="top"><ssd:Elements><ssd:Component name="a" source="resources/a.fmu"/></ssd:Elements></ssd:System>'
    p = tmp_path / "s.ssp"
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", HEAD.format(v="1.0") + body + TAIL)
        zf.writestr("resources/a.fmu", fmu_bytes)
        for name, data in extra:
            zf.writestr(name, data)
    return p


def test_only_used_entries_are_extracted(tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)
    p = _ssp(tmp_path, [("resources/unused.bin", b"\0" * 100000), ("../evil.txt", b"x")])
    spec = load_system(str(p))
    src = spec.component("a").source
    folder = Path(src).parents[1]
    files = sorted(str(f.relative_to(folder)) for f in folder.rglob("*") if f.is_file())
    assert files == ["SystemStructure.ssd", "resources/a.fmu"]
    assert not (tmp_path / "evil.txt").exists()


def test_size_limit_names_the_entry_and_its_size(tmp_path, monkeypatch):
    p = _ssp(tmp_path, fmu_bytes=b"\0" * 5000)
    with pytest.raises(ConfigError, match=r"entry 'resources/a.fmu' is 5000 bytes, more than the limit of 4000"):
        load_system(str(p), max_bytes=4000)
    monkeypatch.setenv("COSIM_SSP_MAX_BYTES", "4000")
    with pytest.raises(ConfigError, match="resources/a.fmu"):
        load_system(str(p))
    monkeypatch.setenv("COSIM_SSP_MAX_BYTES", "100000")
    assert load_system(str(p)).component("a").source.endswith("a.fmu")


def test_a_used_entry_outside_the_archive_is_refused(tmp_path):
    body = '<ssd:System name="top"><ssd:Elements><ssd:Component name="a" source="../a.fmu"/></ssd:Elements></ssd:System>'
    p = tmp_path / "s.ssp"
    with zipfile.ZipFile(p, "w") as zf:
        zf.writestr("SystemStructure.ssd", HEAD.format(v="1.0") + body + TAIL)
    with pytest.raises(ConfigError, match="leaves the archive"):
        load_system(str(p))


# ----------------------------------------------------------------------------- tables

def _table(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_table_interpolates_holds_and_steps(tmp_path):
    t = CsvTable(_table(tmp_path, "time,a,b\n0,0,10\n2,4,10\n2,8,0\n3,9,0\n"))
    assert t.names == ["a", "b"]
    assert t.value("a", 0.0) == 0.0
    assert t.value("a", 0.5) == pytest.approx(1.0, abs=1e-15)     # between rows: linear
    assert t.value("a", 1.5) == pytest.approx(3.0, abs=1e-15)
    assert t.value("a", 2.0) == 8.0 and t.value("a", 2.0, left=True) == 4.0   # step at 2
    assert t.value("a", 2.5) == pytest.approx(8.5, abs=1e-15)     # from the right limit on
    assert t.value(1, 2.0) == 0.0 and t.value(1, 2.0, left=True) == 10.0
    assert t.value("a", -1.0) == 0.0 and t.value("a", 99.0) == 9.0   # held outside
    assert t.breakpoints == [2.0]
    assert t.next_breakpoint(0.0) == 2.0 and t.next_breakpoint(2.0) == math.inf


@pytest.mark.parametrize("text, where", [
    ("time,a\n0,1\n1,x\n", ":3: a: 'x' is not a number"),
    ("time,a\n0,1\n1,2,3\n", ":3: 3 cells, expected 2"),
    ("time,a\n1,1\n0,2\n", ":3: time 0.0 is before"),
    ("time,a,a\n0,1,2\n", ":1: column name 'a' is used twice"),
    ("time,a\n", "no rows"),
    ("", "the file is empty"),
])
def test_malformed_table_is_one_error_naming_file_and_line(tmp_path, text, where):
    p = _table(tmp_path, text)
    with pytest.raises(ConfigError) as ei:
        CsvTable(p)
    assert len(ei.value.problems) == 1 and p in ei.value.problems[0] and where in ei.value.problems[0]


def test_binary_table_is_named(tmp_path):
    p = tmp_path / "b.csv"
    p.write_bytes(b"\xff\xfe\x00\x01garbage")
    with pytest.raises(ConfigError, match="b.csv: not a text"):
        CsvTable(str(p))


# ----------------------------------------------------------------------------- the peer's cases

def _oms_parameters(case):
    with open(THIRD / case / "omsimulator_parameters.csv") as f:
        return {r["name"]: float(r["value"]) for r in csv.DictReader(f)}


@needs_third
def test_dcmotor_as_omsimulator_reads_it():
    spec = load_system(str(THIRD / "dcmotor" / "dcmotor.ssp"))
    assert spec.name == "DC-Motor"
    assert [c.name for c in spec.components] == ["SuT.edrive_mass", "SuT.emachine_model", "stimuli_model"]
    assert {c.implementation for c in spec.components} == {"ModelExchange"}
    oms = _oms_parameters("dcmotor")
    for c in spec.components:
        for var, value in c.parameters.items():
            assert oms[f"DC-Motor.{c.name}.{var}"] == value, (c.name, var)
    assert spec.component("SuT.emachine_model").parameters["emf.k"] == 0.1    # not the FMU's 0.01
    got = {(str(c), c.factor, c.offset) for c in spec.connections}
    assert got == {("SuT.emachine_model.M -> SuT.edrive_mass.M_A", 1.0, 0.0),
                   ("SuT.edrive_mass.wA -> SuT.emachine_model.w", 1.0, 0.0),
                   ("SuT.edrive_mass.phiA -> SuT.emachine_model.phi", 1.0, 0.0),
                   ("stimuli_model.U -> SuT.emachine_model.U", 1.0, 0.0),        # through SuT.U
                   ("stimuli_model.M_load -> SuT.edrive_mass.M_B", 1.0, 0.0)}    # N.m -> Nm -> N.m
    assert not any("schema-checked" in w for w in spec.warnings)


@needs_third
def test_linear_transformation_cases_as_omsimulator_reads_them():
    s1 = load_system(str(THIRD / "LinearTransformation1" / "LinearTransformation.ssp"))
    assert [(str(c), c.factor, c.offset) for c in s1.connections] == [("Gain1.y -> Add1.u1", 2.0, 3.0)]
    s3 = load_system(str(THIRD / "LinearTransformation3" / "LinearTransformation3.ssp"))
    # mapped_Gain_k = 2 -> 4 * 2 + 5, mapped_Gain_u = 2 -> 2 * 2 + 10 (printed by OMSimulator)
    assert s3.component("Gain1").parameters == {"k": 13.0, "u": 14.0}
    assert _oms_parameters("LinearTransformation3")["default.Gain1.k"] == 13.0
    assert [(str(c), c.factor, c.offset) for c in s3.connections] == [("Gain1.y -> Add1.u1", 1.0, 0.0)]


def _wrapper(case, tmp_path):
    """Our wrapper file, with its path into the shared folder pointed at THIRD."""
    text = (ROOT / "scenarios" / "thirdparty" / f"{case}.ssd").read_text()
    p = tmp_path / f"{case}.ssd"
    p.write_text(text.replace("../../../shared/third-party/", f"{THIRD}/"))
    return str(p)


@needs_third
@pytest.mark.parametrize("case, pipe_b", [("embrace1", 0.976535328081166), ("embrace2", 7.41248272578546)])
def test_embrace_wrappers_bind_what_omsimulator_used(case, pipe_b, tmp_path):
    spec = load_system(_wrapper(case, tmp_path))
    names = [c.name for c in spec.components]
    assert names == ["root.ECS_SW", "root.ECS_HW", "root.Consumer", "root.Atmos", "root.AdaptionUnit", "BC"]
    assert spec.component("BC").kind == "table"
    hw = spec.component("root.ECS_HW").parameters
    assert hw["pipeB.L"] == pipe_b
    assert hw["coolinPackAir.looptype"] == 2 and hw["eCS.MaxCoolPower.k"] == 5.0
    oms = _oms_parameters(case)
    for c in spec.components:
        for var, value in c.parameters.items():
            assert oms[f"{c.name}.{var}"] == value, (c.name, var)
    assert len(spec.connections) == 22 + 8
    assert sum(1 for c in spec.connections if c.start_element == "BC") == 8
    assert (spec.stop_time, spec.step_size) == (12.0, 0.001)


# ----------------------------------------------------------------------------- runs

def _frame(result):
    import pandas as pd
    return pd.DataFrame(list(result.rows), columns=result.columns)


@needs_third
@pytest.mark.fmu
@pytest.mark.parametrize("case, ssp", [("LinearTransformation1", "LinearTransformation.ssp"),
                                       ("LinearTransformation3", "LinearTransformation3.ssp")])
def test_linear_transformation_runs_equal_omsimulator(case, ssp):
    from cosim.compare import compare_frames, read_result
    from cosim.master import simulate
    r = simulate(load_system(str(THIRD / case / ssp)), stop=1.0, step=1e-3, allow_unconnected=True)
    assert r.status == "ok", r.message
    test = _frame(r).rename(columns={c: f"default.{c}" for c in r.columns if c != "time"})
    ref = read_result(str(THIRD / case / "omsimulator_result.csv"))
    cmp = compare_frames(test, ref, signals=["default.Add1.y", "default.Gain1.y"])
    assert len(cmp.signals) == 2 and cmp.passed, cmp.summary()


@needs_third
@pytest.mark.fmu
def test_dcmotor_run_equals_omsimulator_after_the_first_step():
    """The same system with its Dymola FMUs run as co-simulation FMUs (their own solvers),
    where the file says ModelExchange (tests/test_thirdparty.py runs it as written):
    the coupled CS run (Gauss-Seidel) leaves the default tube only in the electrical start-up
    transient (L/R = 2 ms: wA and wB at t = 1 ms); from 10 ms on every output both record is
    inside it."""
    from cosim.compare import compare_frames, read_result
    from cosim.master import simulate
    spec = load_system(str(THIRD / "dcmotor" / "dcmotor.ssp"))
    for c in spec.components:
        c.implementation = "CoSimulation"
    r = simulate(spec, stop=10.0, step=1e-3, algorithm="gauss-seidel")
    assert r.status == "ok", r.message
    assert {v["implementation"] for v in r.components.values()} == {"CoSimulation"}
    test = _frame(r).rename(columns={c: f"DC-Motor.{c}" for c in r.columns if c != "time"})
    ref = read_result(str(THIRD / "dcmotor" / "omsimulator_result.csv"))
    connectors = {sig.name for sig in spec.signals}
    names = [f"DC-Motor.{c}" for c in r.columns if c != "time" and c not in connectors]
    assert len(names) == 8
    cmp = compare_frames(test, ref, signals=names, window=(0.01, None))
    assert len(cmp.signals) == 8 and cmp.passed, [s.summary() for s in cmp.failed]


def test_ssv_files_are_schema_checked_and_a_missing_schema_is_one_warning(tmp_path, monkeypatch):
    (tmp_path / "bad.ssv").write_text(
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'version="1.0" name="p"><ssv:Parameters><ssv:Parameter><ssv:Real value="1"/></ssv:Parameter>'
        '</ssv:Parameters></ssv:ParameterSet>')
    body = ('<ssd:System name="top"><ssd:ParameterBindings><ssd:ParameterBinding source="bad.ssv"/>'
            '</ssd:ParameterBindings><ssd:Elements><ssd:Component name="a" source="a.fmu"/>'
            '</ssd:Elements></ssd:System>')
    with pytest.raises(ConfigError, match=r"SSP 1.0 schema: .*bad.ssv:1: .*'name' is required"):
        load_system(_write(tmp_path / "v.ssd", body, "1.0"))
    import cosim.ssp_xml                   # where the schemas are looked up (cosim.ssp re-exports the reader)
    monkeypatch.setattr(cosim.ssp_xml, "_ssp2_schema_path", lambda name="": None)
    spec = load_system(_write(tmp_path / "w.ssd", '<ssd:System name="top"><ssd:Elements/></ssd:System>'))
    assert [w for w in spec.warnings if "not schema-checked" in w] == [
        f"{tmp_path / 'w.ssd'}: SSP 2.0 file not schema-checked (no SSP 2.0 schema installed: "
        "pip install pyssp-standard)"]


REF = Path(os.environ.get("COSIM_REFERENCE_FMUS", ROOT.parent / "shared" / "reference-fmus")).resolve()


@pytest.mark.skipif(not (REF / "fmi2" / "Dahlquist.fmu").is_file(), reason=f"no Reference FMUs at {REF}")
def test_connectors_the_fmu_contradicts_and_file_values_it_cannot_take(tmp_path):
    (tmp_path / "v.ssv").write_text(
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'version="1.0" name="v"><ssv:Parameters>'
        '<ssv:Parameter name="d.k"><ssv:Real value="-2"/></ssv:Parameter>'
        '<ssv:Parameter name="d.x"><ssv:Real value="5"/></ssv:Parameter>'      # an output
        '</ssv:Parameters></ssv:ParameterSet>')
    body = ('<ssd:System name="top"><ssd:ParameterBindings><ssd:ParameterBinding source="v.ssv"/>'
            '</ssd:ParameterBindings><ssd:Elements>'
            + _comp("d", [("x", "input", None), ("nope", "output", None)],
                    source=f"file://{REF}/fmi2/Dahlquist.fmu")
            + '</ssd:Elements></ssd:System>')
    spec = load_system(_write(tmp_path / "c.ssd", body))
    assert spec.component("d").parameters == {"k": -2.0}
    w = [x for x in spec.warnings if "contradict the FMU" in x]
    assert len(w) == 1
    assert "1 connector(s) not in the FMU: nope" in w[0]
    assert "x (input in the SSD, output in the FMU)" in w[0]
    assert any("1 parameter value(s) match no settable variable" in x and "d.x" in x
               for x in spec.warnings)


@pytest.mark.skipif(not (REF / "fmi2" / "Dahlquist.fmu").is_file(), reason=f"no Reference FMUs at {REF}")
def test_a_value_of_the_wrong_type_is_an_error_naming_both_types(tmp_path):
    body = ('<ssd:System name="top"><ssd:Elements>'
            f'<ssd:Component name="d" source="file://{REF}/fmi2/Dahlquist.fmu"><ssd:ParameterBindings>'
            + _binding([("k", "String", 'value="1.5"')])
            + '</ssd:ParameterBindings></ssd:Component></ssd:Elements></ssd:System>')
    with pytest.raises(ConfigError, match="parameter 'k' is a String value but d.k is Real"):
        load_system(_write(tmp_path / "t.ssd", body))
    ok = body.replace('ssv:String value="1.5"', 'ssv:Integer value="3"')
    assert load_system(_write(tmp_path / "u.ssd", ok)).component("d").parameters == {"k": 3}


def test_which_value_types_fit_which_variable_types():
    from cosim.ssp import _type_fits
    fits = {(a, b) for a in ("Real", "Integer", "Boolean", "String", "Enumeration")
            for b in ("Real", "Float64", "Integer", "Int32", "Boolean", "String", "Enumeration")
            if _type_fits(a, b)}
    assert fits == {("Real", "Real"), ("Real", "Float64"),
                    ("Integer", "Real"), ("Integer", "Float64"), ("Integer", "Integer"),
                    ("Integer", "Int32"), ("Integer", "Enumeration"),
                    ("Enumeration", "Enumeration"), ("Enumeration", "Integer"), ("Enumeration", "Int32"),
                    ("Boolean", "Boolean"), ("String", "String")}


@pytest.mark.fmu
@pytest.mark.skipif(not (REF / "fmi2" / "BouncingBall.fmu").is_file(), reason=f"no Reference FMUs at {REF}")
def test_fmu_unit_definitions_convert_connections_and_bound_values(tmp_path):
    """BouncingBall.h is in metres by the FMU's own UnitDefinitions (declared type Position);
    the SSD declares Feedthrough's input in mm: the connection carries factor 1000. The
    gravity is bound in cm/s2 from an .ssv and reaches the FMU in m/s2. Run: the pass-through
    output is 1000 h exactly, and h follows 1 - g t^2 / 2 before the first impact."""
    from cosim.master import simulate
    (tmp_path / "g.ssv").write_text(
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="g">'
        '<ssv:Parameters><ssv:Parameter name="ball.g"><ssv:Real value="-500" unit="cm/s2"/>'
        '</ssv:Parameter></ssv:Parameters><ssv:Units><ssc:Unit name="cm/s2">'
        '<ssc:BaseUnit m="1" s="-2" factor="0.01"/></ssc:Unit></ssv:Units></ssv:ParameterSet>')
    body = ('<ssd:System name="top"><ssd:ParameterBindings><ssd:ParameterBinding source="g.ssv"/>'
            '</ssd:ParameterBindings><ssd:Elements>'
            f'<ssd:Component name="ball" source="{REF}/fmi2/BouncingBall.fmu"/>'
            + _comp("ft", [("Float64_continuous_input", "input", "mm")],
                    source=f"{REF}/fmi2/Feedthrough.fmu")
            + '</ssd:Elements><ssd:Connections>'
            + _con("ball", "h", "ft", "Float64_continuous_input")
            + '</ssd:Connections></ssd:System>' + _units(("mm", 'm="1" factor="0.001"')))
    spec = load_system(_write(tmp_path / "bb.ssd", body, "1.0"))
    assert spec.component("ball").parameters == {"g": pytest.approx(-5.0, rel=1e-15)}
    c = spec.connections[0]
    assert (c.factor, c.offset) == (pytest.approx(1000.0, rel=1e-15), 0.0)
    r = simulate(spec, stop=0.3, step=1e-3, algorithm="gauss-seidel", allow_unconnected=True)
    assert r.status == "ok", r.message
    col = {n: i for i, n in enumerate(r.columns)}
    for row in r.rows[::50]:
        t, h, out = row[0], row[col["ball.h"]], row[col["ft.Float64_continuous_output"]]
        assert out == pytest.approx(1000.0 * h, rel=1e-12, abs=1e-9)
        assert h == pytest.approx(1.0 - 2.5 * t * t, abs=5e-3)      # the FMU's own fixed-step solver


def test_a_value_bound_to_a_system_connector_sets_the_inputs_behind_it(tmp_path):
    """SSP: "All kinds of system connectors can be parameterized"; the value reaches the
    inputs the connector drives, through the connections' transformations."""
    sub = ('<ssd:System name="S"><ssd:Connectors>'
           '<ssd:Connector name="gain" kind="parameter"><ssc:Real/></ssd:Connector></ssd:Connectors>'
           '<ssd:Elements>' + _comp("a", [("k", "parameter", None)]) + _comp("b", [("k", "parameter", None)])
           + '<ssd:System name="T"><ssd:Connectors><ssd:Connector name="g" kind="parameter">'
           '<ssc:Real/></ssd:Connector></ssd:Connectors><ssd:Elements>'
           + _comp("c", [("k", "parameter", None)]) + '</ssd:Elements><ssd:Connections>'
           + _con(None, "g", "c", "k", '<ssc:LinearTransformation factor="1" offset="2"/>')
           + '</ssd:Connections></ssd:System>'
           + '</ssd:Elements><ssd:Connections>' + _con(None, "gain", "a", "k")
           + _con(None, "gain", "b", "k", '<ssc:LinearTransformation factor="2" offset="1"/>')
           + _con(None, "gain", "T", "g", '<ssc:LinearTransformation factor="3" offset="0"/>')
           + '</ssd:Connections></ssd:System>')
    top = ('<ssd:System name="top"><ssd:ParameterBindings>' + _binding([("S.gain", "Real", 'value="3"')])
           + '</ssd:ParameterBindings><ssd:Elements>' + sub + '</ssd:Elements></ssd:System>')
    spec = load_system(_write(tmp_path / "p.ssd", top))
    assert spec.component("S.a").parameters == {"k": 3.0}
    assert spec.component("S.b").parameters == {"k": 7.0}
    assert spec.component("S.T.c").parameters == {"k": 11.0}      # 3 * 3, then + 2
    assert spec.connections == []
    # an input behind a bound connector has its value: no "keeps its start value" warning
    spec = load_system(_write(tmp_path / "q.ssd", top.replace('"parameter"', '"input"')))
    assert spec.component("S.b").parameters == {"k": 7.0}
    assert not any("keeps its start value" in w for w in spec.warnings)
