"""The FMI 3.0 build of the C plant: fmus/fmi3/LegSeaPlantNative.fmu, the same C
model source (src/plant_fmu/legsea_plant_native.c, #included by legsea_plant_native_fmi3.c)
compiled against fmpy's FMI 3 headers by ``cosim build``.

Clean under fmpy's FMI 3 validation; the variables of the pythonfmu3 build; in
scenarios/walking_fmi3.ssd in place of the Python plant it gives the FMI 2 Python system's results
within 1e-12 (Gauss-Seidel and Jacobi); state rollback through the binary; a bad parameter is one
clear error, exit 2."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.master import simulate
from cosim.ssp import load_system

pytest.importorskip("pythonfmu3")
pytestmark = pytest.mark.fmu
ROOT = Path(__file__).resolve().parents[1]
STOP = 3.0
NAME = "LegSeaPlantNative"


def _path(built_fmus):
    return str(built_fmus / "fmi3" / f"{NAME}.fmu")


def test_the_fmi3_c_plant_is_clean_under_fmpys_fmi3_validation(built_fmus):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    import zipfile
    md = read_model_description(_path(built_fmus))
    assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == NAME
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert not md.coSimulation.needsExecutionTool
    assert validate_fmu(_path(built_fmus)) == []
    names = zipfile.ZipFile(_path(built_fmus)).namelist()
    assert f"binaries/x86_64-linux/{NAME}.so" in names
    assert {"sources/legsea_plant_native.c", "sources/legsea_plant_native_fmi3.c"} <= set(names)


def test_the_fmi3_c_plant_declares_the_pythonfmu3_plants_variables(built_fmus):
    from fmpy import read_model_description

    def table(path):
        md = read_model_description(path)
        return [(v.name, v.valueReference, v.causality, v.variability, None if v.start is None else str(v.start),
                 v.unit) for v in md.modelVariables], [o.variable.name for o in md.outputs]

    assert table(_path(built_fmus)) == table(str(built_fmus / "fmi3" / "LegSeaPlant.fmu"))


def _frames_equal(a, b, rel=1e-12):
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == int(round(STOP / 1e-3)) + 1
    for c in a.columns:
        x, y = np.asarray(a[c], float), np.asarray(b[c], float)
        d = np.abs(x - y)
        assert np.all((d <= rel * np.maximum(np.abs(x), np.abs(y))) | (d == 0)), c


def _native3_ssd(built_fmus, folder):
    text = (ROOT / "scenarios" / "walking_fmi3.ssd").read_text().replace('source="../fmus/', f'source="{built_fmus}/')
    swapped = text.replace(f'source="{built_fmus}/fmi3/LegSeaPlant.fmu"', f'source="{built_fmus}/fmi3/{NAME}.fmu"')
    assert swapped != text
    p = Path(folder) / "walking_fmi3_native.ssd"
    p.write_text(swapped)
    return p


@pytest.fixture(scope="module")
def native3_ssd(built_fmus, tmp_path_factory):
    return _native3_ssd(built_fmus, tmp_path_factory.mktemp("native3"))


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_fmi3_c_plant_gives_the_fmi2_python_systems_results(scenario_ssd, native3_ssd, algorithm):
    spec = load_system(str(native3_ssd))
    assert any(c.source.endswith(f"/fmi3/{NAME}.fmu") for c in spec.components)
    r = simulate(spec, stop=STOP, algorithm=algorithm)
    ref = simulate(load_system(str(scenario_ssd("walking"))), stop=STOP, algorithm=algorithm)
    assert r.ok and ref.ok, (r.message, ref.message)
    _frames_equal(r.df, ref.df)
    assert float(np.max(np.abs(r.df["plant.phi"]))) > 0.1   # the leg walks, not a trivial run


def test_fmi3_c_plant_state_rollback_through_the_binary(built_fmus):
    from conftest import fmi3_plant_rollback
    first, moved, restored, deserialized, time = fmi3_plant_rollback(_path(built_fmus), "rollback3c")
    assert time == 2e-3
    assert moved != first
    assert first == restored == deserialized


def test_a_bad_parameter_of_the_fmi3_c_plant_is_one_clear_error_exit_2(native3_ssd, tmp_path):
    p = subprocess.run([sys.executable, "-m", "cosim", "run", str(native3_ssd), "--stop", "0.1",
                        "--set", "plant.m=-1"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, (p.stdout, p.stderr)
    lines = [x for x in p.stderr.splitlines() if x.strip() and not x.startswith("building ")]
    assert "Traceback" not in p.stderr
    assert lines == ["cosim run: error: initialization failed: component 'plant' failed in "
                     "fmi3ExitInitializationMode with fmi3Error: plant: `m` must be positive, got -1"], p.stderr


def test_fmpys_simulate_fmu_runs_the_fmi3_c_plant_like_the_fmi2_c_plant(built_fmus):
    """Another FMI 3 host: fmpy's simulate_fmu (FMU3Slave), the plant alone with its defaults."""
    from fmpy import simulate_fmu
    kw = dict(stop_time=0.5, output_interval=1e-3, fmi_type="CoSimulation")
    r2 = simulate_fmu(str(built_fmus / f"{NAME}.fmu"), **kw)
    r3 = simulate_fmu(_path(built_fmus), **kw)
    assert r3.dtype.names == r2.dtype.names and len(r3) == len(r2) == 501
    for n in r2.dtype.names:
        assert np.array_equal(r3[n], r2[n]), n
