"""scenarios/walking_ssp2/: walking.ssd as an SSP 2.0 system whose plant takes Table I from an .ssv:
the file holds Table I (the plant's defaults), the binding is applied, and the run (the folder and
its `cosim pack`ed .ssp) equals walking.ssd bit for bit."""
from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

from lxml import etree

from cosim.master import simulate
from cosim.pack import pack
from cosim.ssp import load_system
from legsea_core.params import PlantParams

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "scenarios" / "walking_ssp2"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
TABLE_I = ("m", "D", "k", "d1", "d2", "d3", "d4", "d5")


def _ssv_values(path: Path):
    root = etree.parse(str(path)).getroot()
    assert root.get("version") == "2.0"
    return {p.get("name"): float(p.find(f"{SSV}Real").get("value")) for p in root.iter(f"{SSV}Parameter")}


def test_the_ssv_is_table_i_and_the_plants_defaults():
    values = _ssv_values(FOLDER / "table1.ssv")
    assert tuple(values) == TABLE_I
    defaults = PlantParams()
    assert values == {f.name: getattr(defaults, f.name) for f in dataclasses.fields(PlantParams) if f.name in TABLE_I}
    assert values == {"m": 2.0, "D": 0.5, "k": 20000.0, "d1": 0.0280, "d2": 0.0525, "d3": 0.0525,
                      "d4": 0.0350, "d5": 0.1180}        # the paper's Table I


def _copy(built_fmus, dest: Path, m=None) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    text = (FOLDER / "SystemStructure.ssd").read_text().replace('source="../../fmus/', f'source="{built_fmus}/')
    (dest / "SystemStructure.ssd").write_text(text)
    ssv = (FOLDER / "table1.ssv").read_text()
    if m is not None:
        ssv = ssv.replace('<ssv:Real value="2.0" unit="kg"/>', f'<ssv:Real value="{m}" unit="kg"/>')
    (dest / "table1.ssv").write_text(ssv)
    return dest / "SystemStructure.ssd"


def test_the_ssp2_scenario_and_its_ssp_run_as_walking_ssd_bit_for_bit(built_fmus, walking_ssd, tmp_path):
    ssd = _copy(built_fmus, tmp_path / "walking_ssp2")
    spec = load_system(str(ssd))
    assert spec.warnings == []
    plant = next(c for c in spec.components if c.name == "plant")
    assert {k: plant.parameters[k] for k in TABLE_I} == _ssv_values(FOLDER / "table1.ssv")
    assert plant.parameters["phi0"] == 0.2
    ref = simulate(load_system(str(walking_ssd)), stop=1.0)
    ours = simulate(spec, stop=1.0)
    assert ref.ok and ours.ok
    assert ours.columns == ref.columns and ours.rows == ref.rows
    packed = tmp_path / "walking_ssp2.ssp"
    names = pack(str(ssd), str(packed))
    assert "resources/table1.ssv" in names
    shutil.rmtree(tmp_path / "walking_ssp2")          # the .ssp stands alone
    again = simulate(load_system(str(packed)), stop=1.0)
    assert again.ok and again.rows == ref.rows


def test_the_ssv_is_what_sets_the_plant(built_fmus, walking_ssd, tmp_path):
    """The same folder with m = 2.5 in table1.ssv: another run (the binding is not a no-op)."""
    ssd = _copy(built_fmus, tmp_path / "heavier", m=2.5)
    spec = load_system(str(ssd))
    assert next(c for c in spec.components if c.name == "plant").parameters["m"] == 2.5
    ref = simulate(load_system(str(walking_ssd)), stop=0.2)
    heavier = simulate(spec, stop=0.2)
    assert heavier.ok and heavier.rows != ref.rows
