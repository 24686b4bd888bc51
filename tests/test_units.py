"""Units and descriptions of every result column: the CSV header stays
FMPy's, the JSON sidecar says what each column is, from the FMUs' own model descriptions."""
import csv
import json

import pytest

from cosim import load_system, simulate
from cosim.results import columns, write_csv, write_sidecar

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def short_run(walking_ssd):
    return simulate(load_system(str(walking_ssd)), stop=0.01)


def test_every_column_has_the_unit_and_description_its_fmu_declares(short_run, built_fmus):
    from fmpy import read_model_description
    info = columns(short_run)
    assert list(info) == short_run.columns
    assert info["time"]["unit"] == "s"
    for col in short_run.columns[1:]:
        inst, var = col.split(".", 1)
        md = read_model_description(short_run.components[inst]["source"])
        v = next(x for x in md.modelVariables if x.name == var)
        assert info[col]["unit"] == (v.unit or (v.declaredType.unit if v.declaredType else None) or ""), col
        assert info[col]["description"] == (v.description or ""), col
        assert info[col]["causality"] == "output" and info[col]["type"] == "Real"
    # and they are the declarations' (legsea_core.components), e.g. Eq. (35)'s gains
    assert info["plant.phi"]["unit"] == "rad" and info["plant.tau_sea"]["unit"] == "N.m"
    assert info["controller.Kx2"]["unit"] == "N.m.s/rad" and info["controller.Theta1"]["unit"] == "N.m"
    assert "Eq. 45" in info["controller.Kr"]["description"]


def test_the_sidecar_carries_the_columns_and_the_csv_header_stays_fmpys(short_run, tmp_path):
    from fmpy.util import read_csv
    path = write_csv(short_run, str(tmp_path / "w.csv"))
    side = json.loads(open(write_sidecar(short_run, path)).read())
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    assert header == short_run.columns                      # names only, no units in the header
    assert list(side["columns"]) == header
    assert side["columns"]["controller.U_eq"]["unit"] == "m/s2"
    assert read_csv(path).dtype.names == tuple(header)      # FMPy reads it


def test_a_component_whose_fmu_is_gone_keeps_the_other_units(short_run):
    import copy
    r = copy.copy(short_run)
    r.components = {**short_run.components, "plant": {**short_run.components["plant"], "source": "/nonexistent.fmu"}}
    info = columns(r)
    assert info["plant.phi"]["unit"] == "" and info["reference.r"]["unit"] == "rad"
