"""The FMI 3.0 builds of the project's FMUs: legsea_fmi.fmi3.ComponentSlave3 over
the same declarations, built by ``cosim build`` into fmus/fmi3/ with pythonfmu3.

Clean under fmpy's FMI 3 validation; the FMI 3 system (scenarios/walking_fmi3.ssd) and a mixed
FMI 2/3 system give the FMI 2 system's results; state rollback through the binary; several
instances of one FMU in one process; a bad parameter is one clear error, exit 2."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.master import simulate
from cosim.ssp import load_system
from conftest import LEAVE_AFTER_OUTPUT
from legsea_tools.build import SLAVES3

pytest.importorskip("pythonfmu3")
pytestmark = pytest.mark.fmu
ROOT = Path(__file__).resolve().parents[1]
STOP = 3.0


def _fmu3(built_fmus, name):
    return str(built_fmus / "fmi3" / f"{name}.fmu")


@pytest.mark.parametrize("name", sorted(SLAVES3))
def test_every_fmi3_build_is_clean_under_fmpys_fmi3_validation(built_fmus, name):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    path = _fmu3(built_fmus, name)
    md = read_model_description(path)
    assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == name
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert validate_fmu(path) == []


@pytest.mark.parametrize("name", sorted(SLAVES3))
def test_fmi3_builds_declare_the_fmi2_builds_variables_units_and_dependencies(built_fmus, name):
    """Same names, causalities, variabilities, starts and units; the same output dependencies (by name)."""
    from fmpy import read_model_description
    md2 = read_model_description(str(built_fmus / f"{name}.fmu"))
    md3 = read_model_description(_fmu3(built_fmus, name))

    def table(md):
        return [(v.name, v.causality, v.variability, None if v.start is None else str(v.start).lower(),
                 v.unit or (v.declaredType.unit if v.declaredType is not None else None))
                for v in md.modelVariables if v.causality != "independent"]

    assert table(md3) == table(md2)

    def deps(md):
        return {o.variable.name: sorted(d.name for d in (o.dependencies or ())) for o in md.outputs}

    assert deps(md3) == deps(md2)
    assert any(deps(md3).values()) == (name in ("MracBacksteppingController", "PidController"))


def _frames_equal(a, b, rel=1e-12):
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == int(round(STOP / 1e-3)) + 1
    worst = 0.0
    for c in a.columns:
        x, y = np.asarray(a[c], float), np.asarray(b[c], float)
        scale = np.maximum(np.abs(x), np.abs(y))
        d = np.abs(x - y)
        assert np.all((d <= rel * scale) | (d == 0)), c
        worst = max(worst, float(np.max(np.where(scale > 0, d / np.where(scale > 0, scale, 1), 0))))
    return worst


@pytest.fixture(scope="module")
def fmi2_runs(scenario_ssd):
    return {alg: simulate(load_system(str(scenario_ssd("walking"))), stop=STOP, algorithm=alg)
            for alg in ("gauss-seidel", "jacobi")}


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_fmi3_system_gives_the_fmi2_systems_results(scenario_ssd, fmi2_runs, algorithm):
    spec = load_system(str(scenario_ssd("walking_fmi3")))
    assert all("/fmi3/" in c.source for c in spec.components) and len(spec.components) == 4
    r = simulate(spec, stop=STOP, algorithm=algorithm)
    ref = fmi2_runs[algorithm]
    assert r.ok and ref.ok, (r.message, ref.message)
    _frames_equal(r.df, ref.df)
    assert float(np.max(np.abs(r.df["plant.phi"]))) > 0.1   # the leg walks, not a trivial run


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_mixed_system_fmi3_plant_fmi2_controller_and_reference(built_fmus, fmi2_runs, tmp_path, algorithm):
    text = (ROOT / "scenarios" / "walking.ssd").read_text().replace('source="../fmus/', f'source="{built_fmus}/')
    mixed = text.replace(f'source="{built_fmus}/LegSeaPlant.fmu"', f'source="{built_fmus}/fmi3/LegSeaPlant.fmu"')
    assert mixed != text
    p = tmp_path / "mixed.ssd"
    p.write_text(mixed)
    r = simulate(load_system(str(p)), stop=STOP, algorithm=algorithm)
    assert r.ok, r.message
    _frames_equal(r.df, fmi2_runs[algorithm].df)


def _fmu3_slave(path, instance):
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU3Slave(guid=md.guid, unzipDirectory=extract(path),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
    f.instantiate()
    return f, vr


def test_fmi3_state_rollback_through_the_binary(built_fmus):
    """fmi3GetFMUState / SetFMUState / Serialize / Deserialize: step, save, step on with another
    input, restore, step again: the same outputs as from the saved state."""
    from conftest import fmi3_plant_rollback
    first, moved, restored, deserialized, _ = fmi3_plant_rollback(_fmu3(built_fmus, "LegSeaPlant"), "rollback3")
    assert moved != first
    assert first == restored == deserialized


def test_several_instances_of_one_fmi3_fmu_in_one_process(built_fmus):
    """pythonfmu 0.7.0's binary loses a reference to the slave module's dict per instance
    (legsea_fmi's workaround); pythonfmu3's does not: three plants side by side, each with its
    own input, give what one plant alone gives with that input."""
    path = _fmu3(built_fmus, "LegSeaPlant")

    def run(inputs):
        fs = [_fmu3_slave(path, f"p{i}") for i in range(len(inputs))]
        try:
            for f, _ in fs:
                f.enterInitializationMode(startTime=0.0)
                f.exitInitializationMode()
            t = 0.0
            for _ in range(20):
                for (f, vr), u in zip(fs, inputs):
                    f.setFloat64([vr["U_eq"]], [u])
                    f.doStep(t, 1e-3)
                t += 1e-3
            return [f.getFloat64([vr["phi"], vr["tau_sea"]]) for f, vr in fs]
        finally:
            for f, _ in fs:
                f.terminate()
                f.freeInstance()

    together = run([0.4, -0.2, 1.0])
    assert len({tuple(x) for x in together}) == 3
    assert together == [run([u])[0] for u in (0.4, -0.2, 1.0)]


def test_a_start_time_pythonfmu3_cannot_pass_is_refused_clearly(built_fmus, scenario_ssd):
    r = simulate(load_system(str(scenario_ssd("walking_fmi3"))), start=0.5, stop=0.6)
    assert r.status == "failed" and r.failed_in == "step", r.message
    assert r.message.endswith("reference: cannot step at t=0.5: the first step is at t=0.5, but the instance started "
                              "at t=0.0: pythonfmu3 0.3.4 does not pass fmi3EnterInitializationMode's startTime, "
                              "so these FMI 3 FMUs start at t=0 only"), r.message
    # from t=0 the same system runs: the refusal is of the start time, not of the system
    assert simulate(load_system(str(scenario_ssd("walking_fmi3"))), stop=0.02).ok


def test_a_bad_parameter_of_an_fmi3_fmu_is_one_clear_error_exit_2(scenario_ssd, tmp_path):
    p = subprocess.run([sys.executable, "-m", "cosim", "run", str(scenario_ssd("walking_fmi3")), "--stop", "0.1",
                        "--set", "plant.m=-1"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, (p.stdout, p.stderr)
    lines = [x for x in p.stderr.splitlines() if x.strip() and not x.startswith("building ")]
    assert "Traceback" not in p.stderr
    assert lines == ["cosim run: error: initialization failed: component 'plant' logged an error: "
                     "plant: `m` must be positive, got -1.0"], p.stderr


# start values that make each FMU's outputs move when it runs alone (at their defaults the controllers'
# inputs and the signal's amplitude are 0: every output stays 0, and two builds would agree on nothing)
ALONE = {"MracBacksteppingController": {"r": 0.3, "r_dot": 0.5, "x1": 0.1},
         "PidController": {"r": 0.3, "r_dot": 0.5, "x1": 0.1},
         "SignalSource": {"offset": 0.1, "amplitude": 0.5, "frequency": 2.0, "step_time": 0.2, "step_height": 0.3}}


@pytest.mark.parametrize("name", sorted(SLAVES3))
def test_fmpys_simulate_fmu_runs_each_fmi3_build_like_its_fmi2_build(built_fmus, name):
    """Another FMI 3 host: fmpy's own simulate_fmu (FMU3Slave), each FMU alone, its outputs moving."""
    from fmpy import simulate_fmu
    kw = dict(stop_time=0.5, output_interval=1e-3, fmi_type="CoSimulation", start_values=ALONE.get(name, {}))
    r2 = simulate_fmu(str(built_fmus / f"{name}.fmu"), **kw)
    r3 = simulate_fmu(_fmu3(built_fmus, name), **kw)
    assert r3.dtype.names == r2.dtype.names and len(r3) == len(r2) == 501
    first = r2.dtype.names[1]                 # the first output: LegSeaPlant's phi, the controllers' U_eq, r, y
    assert np.ptp(r2[first]) > 1e-3, (first, np.ptp(r2[first]))
    for n in r2.dtype.names:
        assert np.array_equal(r3[n], r2[n]), n


def test_without_a_stop_time_a_short_gait_table_fails_when_the_run_leaves_it(scenario_ssd, tmp_path):
    """pythonfmu3 0.3.4 passes no stop time, so the FMI 2 build's initialization check cannot
    run; the step that leaves the table is refused instead, and the rows so far are kept."""
    table = tmp_path / "short.csv"
    table.write_text("time,angle\n0,0\n0.5,0.1\n1.0,0\n")
    r = simulate(load_system(str(scenario_ssd("walking_fmi3"))), stop=1.5,
                 overrides={"reference.table_file": str(table)})
    assert r.status == "failed" and r.failed_in == "step", r.message
    assert "t = 1.001 s is outside the reference table's time range [0.0, 1.0] s" in r.message
    assert len(r.rows) == 1001


ONE_PROCESS = r"""
import sys
sys.meta_path[:] = [f for f in sys.meta_path if "Editable" not in getattr(f, "__name__", "")]
sys.path[:] = [p for p in sys.path if p.rstrip("/") != sys.argv[1] and not p.startswith(sys.argv[1] + "/src")]
from fmpy import simulate_fmu
kw = dict(stop_time=0.1, output_interval=1e-3, fmi_type="CoSimulation")
r2 = simulate_fmu(sys.argv[2], **kw)
r3 = simulate_fmu(sys.argv[3], **kw)
assert (r2 == r3).all()
print(sys.modules["legsea_fmi.fmi2"].__file__)
print(sys.modules["legsea_fmi.fmi3"].__file__)
""" + LEAVE_AFTER_OUTPUT + "\n"


def test_an_fmi3_build_after_an_fmi2_build_in_one_process_imports_its_own_bundle(built_fmus, tmp_path):
    """fmpy deletes an FMU's folder after its run, but the first FMU's copy of legsea_fmi stays
    imported: the FMI 3 slave's legsea_fmi.fmi3 comes from its own resources/ all the same (not
    from a checkout or an installed package: both are hidden here, as where neither exists)."""
    p = subprocess.run([sys.executable, "-c", ONE_PROCESS, str(ROOT), str(built_fmus / "LegSeaPlant.fmu"),
                        _fmu3(built_fmus, "LegSeaPlant")], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    fmi2, fmi3 = p.stdout.split()
    for f in (fmi2, fmi3):
        assert f.endswith("/resources/legsea_fmi/" + Path(f).name) and not f.startswith(str(ROOT)), f
    assert Path(fmi2).parents[2] != Path(fmi3).parents[2]   # each from its own FMU's folder
