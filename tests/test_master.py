"""The generic master: checks that report everything, failures mid-run, settings."""
import numpy as np
import pytest

from cosim import ConfigError, load_system, simulate
from cosim.master import check_system, parse_overrides, stepping_order

HEAD = '''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="t"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="t"><ssd:Elements>'''


def _ssd(tmp_path, elements, connections):
    p = tmp_path / "t.ssd"
    p.write_text(HEAD + elements + "</ssd:Elements><ssd:Connections>" + connections
                 + "</ssd:Connections></ssd:System></ssd:SystemStructureDescription>")
    return str(p)


def test_check_reports_every_problem_at_once(built_fmus, tmp_path):
    el = (f'<ssd:Component name="plant" source="{built_fmus}/LegSeaPlant.fmu"/>'
          f'<ssd:Component name="ctrl" source="{built_fmus}/MracBacksteppingController.fmu"/>'
          f'<ssd:Component name="ghost" source="{tmp_path}/missing.fmu"/>')
    con = ('<ssd:Connection startElement="plant" startConnector="phi" endElement="ctrl" endConnector="x1"/>'
           '<ssd:Connection startElement="plant" startConnector="phi_dot" endElement="ctrl" endConnector="x1"/>'
           '<ssd:Connection startElement="plant" startConnector="angle" endElement="ctrl" endConnector="x2"/>'
           '<ssd:Connection startElement="ctrl" startConnector="x2" endElement="plant" endConnector="U_eq"/>'
           '<ssd:Connection startElement="ctrl" startConnector="U_eq" endElement="nobody" endConnector="u"/>')
    with pytest.raises(ConfigError) as ei:
        check_system(load_system(_ssd(tmp_path, el, con)), {"plant.mass": "3"})
    text = " | ".join(ei.value.problems)
    for expected in ("FMU", "missing.fmu", "does not exist",
                     "'plant' has no variable 'angle'",
                     "ctrl.x2 has causality 'input', expected 'output'",
                     "input ctrl.x1 is driven twice",
                     "no component named 'nobody'",
                     "--set plant.mass: 'plant' has no variable 'mass'",
                     "input ctrl.r is not connected"):
        assert expected in text, expected
    # plant.U_eq is the end of the broken ctrl.x2 connection: reported there, not twice
    assert "input plant.U_eq is not connected" not in text
    assert len(ei.value.problems) == 12, ei.value.problems   # + 5 other unconnected ctrl inputs


def test_schema_and_xml_errors_name_the_file_and_line(tmp_path):
    bad = tmp_path / "bad.ssd"
    bad.write_text("<ssd:SystemStructureDescription")
    with pytest.raises(ConfigError, match="not well-formed XML"):
        load_system(str(bad))
    bad.write_text(HEAD.replace('<ssd:System name="t">', "<ssd:System>")
                   + "</ssd:Elements></ssd:System></ssd:SystemStructureDescription>")
    with pytest.raises(ConfigError, match=r"SSP 1.0 schema: .*bad.ssd:\d+: .*'name' is required"):
        load_system(str(bad))
    with pytest.raises(ConfigError, match="does not exist"):
        load_system(str(tmp_path / "none.ssd"))


def test_settings_are_validated(walking_ssd):
    spec = load_system(str(walking_ssd))
    with pytest.raises(ConfigError, match="`step` must be positive, got 0.0"):
        simulate(spec, step=0.0)
    with pytest.raises(ConfigError, match="`stop` must be greater than `start`"):
        simulate(spec, start=1.0, stop=0.5)
    with pytest.raises(ConfigError, match="whole multiple"):
        simulate(spec, stop=0.1, output_interval=0.0015)
    with pytest.raises(ConfigError, match="algorithm"):
        simulate(spec, stop=0.1, algorithm="newton")
    with pytest.raises(ConfigError, match="INSTANCE.VARIABLE=VALUE"):
        parse_overrides(["plantD=1"])
    with pytest.raises(ConfigError, match="not a valid Real"):
        simulate(spec, stop=0.1, overrides={"plant.D": "fast"})


def test_order_and_output_interval(walking_ssd):
    spec = load_system(str(walking_ssd))
    assert stepping_order(check_system(spec)) == ["reference", "plant", "controller"]
    r = simulate(spec, stop=0.1, step=1e-3, output_interval=1e-2)
    assert len(r.rows) == 11 and r.df["time"].iloc[-1] == pytest.approx(0.1)
    assert r.df.columns[0] == "time" and "controller.U_eq" in r.df.columns


def test_failure_mid_run_keeps_the_rows_and_names_fmu_and_time(walking_ssd):
    r = simulate(load_system(str(walking_ssd)), stop=5.0, step=5e-2)
    assert r.status == "failed"
    assert "component 'plant' failed in fmi2DoStep at t=" in r.message or "component 'controller'" in r.message
    assert 1 < len(r.rows) < 101
    t_fail = float(r.message.split("at t=")[1].split()[0])
    assert r.df["time"].iloc[-1] == pytest.approx(t_fail)


def test_bad_parameter_fails_initialization_with_the_fmus_message(walking_ssd):
    r = simulate(load_system(str(walking_ssd)), stop=0.1, overrides={"plant.m": "-1"})
    assert r.status == "failed" and "`m` must be positive, got -1.0" in r.message
    assert r.rows == []


def test_linear_transformation_is_applied(built_fmus, tmp_path):
    el = (f'<ssd:Component name="a" source="{built_fmus}/GaitReference.fmu"/>'
          f'<ssd:Component name="p" source="{built_fmus}/LegSeaPlant.fmu"/>')
    con = ('<ssd:Connection startElement="a" startConnector="r" endElement="p" endConnector="tau_D">'
           '<ssc:LinearTransformation factor="0.0" offset="0.25"/></ssd:Connection>')
    spec = load_system(_ssd(tmp_path, el, con))
    assert spec.connections[0].factor == 0.0 and spec.connections[0].offset == 0.25
    r = simulate(spec, stop=0.05, step=1e-3, overrides={"p.U_eq": "0"})
    assert r.ok
    # a constant 0.25 N.m disturbance from rest accelerates the link by 0.25/J initially
    phi_dot = r.df["p.phi_dot"].to_numpy()
    assert phi_dot[1] > 0


def test_zipped_ssp_with_fmus_inside_runs(built_fmus, tmp_path):
    import zipfile
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "scenarios" / "walking.ssd").read_text()
    text = text.replace('source="../fmus/', 'source="resources/')
    ssp = tmp_path / "walking.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", text)
        for name in ("LegSeaPlant", "MracBacksteppingController", "GaitReference"):
            zf.write(built_fmus / f"{name}.fmu", f"resources/{name}.fmu")
    spec = load_system(str(ssp))
    assert spec.step_size == 1e-3 and spec.stop_time == 10.0 and spec.algorithm == "gauss-seidel"
    r = simulate(spec, stop=0.2)
    assert r.ok and len(r.rows) == 201


def test_ssp_and_loose_ssd_give_identical_results(built_fmus, walking_ssd, tmp_path):
    import zipfile
    text = walking_ssd.read_text().replace(f'source="{built_fmus}/', 'source="resources/')
    ssp = tmp_path / "w.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", text)
        for f in built_fmus.glob("*.fmu"):
            zf.write(f, f"resources/{f.name}")
    a = simulate(load_system(str(ssp)), stop=0.2)
    b = simulate(load_system(str(walking_ssd)), stop=0.2)
    assert np.array_equal(a.df.to_numpy(), b.df.to_numpy())


def test_ssp_without_system_structure_is_reported(tmp_path):
    import zipfile
    ssp = tmp_path / "empty.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("readme.txt", "nothing")
    with pytest.raises(ConfigError, match="has no SystemStructure.ssd"):
        load_system(str(ssp))
