"""The shipped system files in other tools' SSP readers.

- OMSimulator (not installable here): the ``org.openmodelica`` annotation, read the way its
  reader reads it (pugixml, element names matched literally with their prefixes:
  src/OMSimulatorLib/Model.cpp ``getSystemType``, SystemWC.cpp
  ``importFromSSD_SimulationInformation``, ssd/Tags.cpp);
- pyssp-standard: schema compliance of every shipped file;
- fmpy's own SSP runner (``fmpy.ssp.simulation.simulate_ssp``) on every shipped scenario,
  against our Jacobi run;
- libcosim and our master on a scenario whose bindings differ from the FMUs' defaults.
"""
import json
import re
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.dom import minidom

import numpy as np
import pandas as pd
import pytest

from cosim import load_system, simulate
from cosim.compare import Tolerance, compare_frames, read_result
from legsea_tools import ssd as gen

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(gen.SHIPPED)


def _children(node, name=None):
    return [c for c in node.childNodes if c.nodeType == c.ELEMENT_NODE and (name is None or c.tagName == name)]


def _child(node, name):
    found = _children(node, name)
    return found[0] if found else None


def oms_system_type(text):
    """What OMSimulator's SSP 1.0 import makes of the root system: (type, step) or (None, None).

    Follows Model::importFromSnapshot / getSystemType / getSystemTypeHelper and
    SystemWC::importFromSSD_SimulationInformation: qualified names as written, the first
    ssc:Annotation of the system's ssd:Annotations, of type org.openmodelica, its
    oms:Annotations (or the annotation itself), oms:SimulationInformation, and there an
    oms:FixedStepMaster whose description is not empty ("wc", its stepSize) -- no such
    annotation: type none, and OMSimulator aborts with "Unable to add System".
    """
    root = minidom.parseString(text).documentElement
    assert root.tagName == "ssd:SystemStructureDescription" and root.getAttribute("version") == "1.0"
    # the root's children OMSimulator accepts (any other: "wrong xml schema detected")
    assert {c.tagName for c in _children(root)} <= {"ssd:System", "ssd:Units", "ssd:Enumerations",
                                                     "ssd:DefaultExperiment"}
    system = _child(root, "ssd:System")
    kind, step = None, None
    for anns in _children(system, "ssd:Annotations"):
        ann = _child(anns, "ssc:Annotation")
        if ann is None or ann.getAttribute("type") != "org.openmodelica":
            continue
        oms = _child(ann, "oms:Annotations") or ann
        for info in _children(oms, "oms:SimulationInformation"):
            fsm = _child(info, "oms:FixedStepMaster")
            if fsm is not None and fsm.getAttribute("description"):
                kind, step = "wc", float(fsm.getAttribute("stepSize"))
                assert fsm.getAttribute("description") == "oms-ma"   # SystemWC::setSolverMethod
    return kind, step


@pytest.mark.parametrize("name", SHIPPED)
def test_omsimulator_reads_a_fixed_step_weakly_coupled_system_with_our_step(name):
    text = (ROOT / "scenarios" / name).read_text()
    spec = load_system(str(ROOT / "scenarios" / name))
    assert oms_system_type(text) == ("wc", spec.step_size)
    # the oms prefix is bound to OMSimulator's namespace (the file is namespace-well-formed)
    assert f'xmlns:oms="{gen.OMS_NS}"' in text


def test_without_the_annotation_omsimulator_has_no_system_type():
    text = gen.walking_ssd()
    assert oms_system_type(text) == ("wc", 1e-3)
    stripped = re.sub(r"<ssd:Annotations>\s*<ssc:Annotation type=\"org.openmodelica\">.*?</ssd:Annotations>",
                      "", text, flags=re.S)
    assert stripped != text and oms_system_type(stripped) == (None, None)
    # our step, not a constant: another step is written into the annotation
    assert oms_system_type(gen.walking_ssd(step=2e-3)) == ("wc", 2e-3)


@pytest.mark.parametrize("name", SHIPPED)
def test_pyssp_standard_finds_every_shipped_file_schema_compliant(name):
    SSD = pytest.importorskip("pyssp_standard.ssd").SSD
    with SSD(str(ROOT / "scenarios" / name)) as s:
        s.__check_compliance__()          # raises on a schema violation
        assert len(s.connections()) == len(load_system(str(ROOT / "scenarios" / name)).connections)


def test_every_plant_input_is_connected_in_every_shipped_file():
    for name in SHIPPED:
        spec = load_system(str(ROOT / "scenarios" / name))
        ends = {(c.end_element, c.end_connector) for c in spec.connections}
        assert ("plant", "tau_D") in ends and ("plant", "U_eq") in ends, name
        plant = next(c for c in spec.components if c.name == "plant")
        assert "tau_D" not in plant.parameters, name


# ------------------------------------------------------------------------------ fmpy's SSP runner

def _as_ssp(name, built_fmus, folder):
    """The shipped .ssd zipped as an .ssp with its FMUs under resources/ (fmpy's runner wants a zip)."""
    text = (ROOT / "scenarios" / name).read_text()
    fmus = sorted(set(re.findall(r'source="\.\./fmus/([^"]+)"', text)))
    ssp = folder / (Path(name).stem + ".ssp")
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", text.replace('source="../fmus/', 'source="resources/'))
        for f in fmus:
            zf.write(built_fmus / f, f"resources/{f}")
    return ssp


def _bindings_as_fmpy_parameter_set(ssp):
    """The .ssd's own inline bindings as the ``parameter_set`` fmpy's runner applies
    ("component.variable" names): it reads the bindings but does not apply them itself.
    Returns (the set, the String bindings left out: fmpy's set_value has no String case)."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd
    ps, strings = ParameterSet(name="bindings"), {}
    for comp in find_components(read_ssd(str(ssp)).system):
        for b in comp.parameterBindings:
            for values in b.parameterValues:
                for p in values.parameters:
                    if p.type == "String":
                        strings[f"{comp.name}.{p.name}"] = p.value
                    else:
                        ps.parameters.append(Parameter(name=f"{comp.name}.{p.name}", type=p.type, value=p.value))
    return ps, strings


def _fmpy_frame(result, step):
    """fmpy's rows as a frame on our time grid: it records after each step but labels the row
    with the step's start time, so row k holds the values at t_(k+1)."""
    df = pd.DataFrame({n: result[n] for n in result.dtype.names})
    df["time"] = np.round((np.arange(len(df)) + 1) * step, 12)
    return df


STOP, STEP, AFTER = 3.0, 1e-3, 1.5
# fmpy 0.3.32's simulate_ssp loads every FMU as FMI 2 (fmpy/ssp/simulation.py: FMU2Slave), so it
# cannot run walking_fmi3.ssd (docs/interop.md "FMI 3.0 builds"); its FMUs are run by tests/test_fmi3_builds.py
FMPY_SSP = [n for n in SHIPPED if n != "walking_fmi3.ssd"]
# walking_noisy.ssd rounds the angle to an encoder's counts (legsea_core.sensor): fmpy's first step
# with every input at 0 (below) leaves a difference that the discontinuous rounding keeps alive
# beyond the 0.2 % tube, with the noise switched off too (measured: U_eq off by 0.0035 at 2.14 s);
# the sensor's runs are compared with walking.ssd bit for bit in tests/test_sensor.py instead
FMPY_SSP = [n for n in FMPY_SSP if n != "walking_noisy.ssd"]


# walking_hil.ssd's plant is a rig behind NetworkBridge (docs/hil.md): it needs `cosim rig` running and
# answers in real time, so it is no simulation to compare step by step; tests/test_hil.py runs it
SIMULATED = [n for n in SHIPPED if n != "walking_hil.ssd"]


@pytest.mark.fmu
@pytest.mark.parametrize("name", [n for n in SIMULATED if n in FMPY_SSP])
def test_fmpy_simulate_ssp_runs_every_shipped_scenario_like_our_jacobi(name, built_fmus, scenario_ssd, tmp_path):
    from fmpy.ssp.simulation import simulate_ssp
    ssp = _as_ssp(name, built_fmus, tmp_path)
    params, strings = _bindings_as_fmpy_parameter_set(ssp)
    res = _fmpy_frame(simulate_ssp(str(ssp), stop_time=STOP, step_size=STEP, parameter_set=params), STEP)
    # String bindings (walking_tracking's modes) cannot reach the FMU through fmpy's runner: our
    # run of the same file with those at their defaults is what it must equal
    from legsea_core.params import ControllerParams
    defaults = {k: getattr(ControllerParams(), k.split(".", 1)[1]) for k in strings}
    ours = simulate(load_system(str(scenario_ssd(Path(name).stem))), stop=STOP, algorithm="jacobi",
                    overrides=defaults).df
    cols = ["time"] + [c for c in ours.columns if c in res.columns and c != "time"]
    assert len(cols) >= 11, cols
    # fmpy starts every connector at 0: in its first step each input is 0, not its source's initial
    # output (x1 = 0 instead of phi0, r = 0, U_eq = 0). That step's effect decays over seconds
    # (reference model, adaptive gains), so the comparison starts at 1.5 s, and the model-following
    # error e1 = x1 - xm1, a small difference of two angles, gets the tube of the angles it is the
    # difference of (their range as nominal) instead of its own, 2.5e-5 rad wide
    angle = float(np.ptp(ours["controller.xm1"]))
    c = compare_frames(res[cols], ours[cols], window=(AFTER, None),
                       per_signal=[("controller.e1", Tolerance(nominal=angle))],
                       test_path="fmpy simulate_ssp", reference_path="cosim jacobi")
    assert c.passed, [(s.name, s.reason) for s in c.failed]


@pytest.mark.fmu
def test_fmpy_simulate_ssp_does_not_apply_the_ssd_bindings(built_fmus, scenario_ssd, tmp_path):
    from fmpy.ssp.simulation import simulate_ssp
    ssp = _as_ssp("walking_bindings.ssd", built_fmus, tmp_path)
    res = _fmpy_frame(simulate_ssp(str(ssp), stop_time=1.0, step_size=STEP), STEP)
    assert _bindings_as_fmpy_parameter_set(ssp)[0].parameters     # fmpy did read them
    # without parameter_set it runs the FMUs' defaults: the gait of period 1.0 s, not 1.25 s
    defaults = simulate(load_system(str(scenario_ssd("walking_bindings"))), stop=1.0, algorithm="jacobi",
                        overrides={"reference.period": "1.0"}).df
    t = res["time"].to_numpy()
    np.testing.assert_allclose(res["reference.r"].to_numpy(),
                               np.interp(t, defaults["time"], defaults["reference.r"]), rtol=0, atol=1e-12)


# ------------------------------------------------------------------------------ bindings across tools

def test_the_bindings_scenario_differs_from_every_fmu_default():
    spec = load_system(str(ROOT / "scenarios" / "walking_bindings.ssd"))
    by_name = {c.name: c for c in spec.components}
    for comp, values in gen.BINDINGS.items():
        for k, v in values.items():
            assert float(by_name[comp].parameters[k]) == v, (comp, k)
    # the defaults they differ from, from the declarations the FMUs are built from
    from legsea_core.params import PlantParams, PlantSetup, ReferenceParams
    from legsea_core.signal import SignalParams
    assert PlantParams().D != gen.BINDINGS["plant"]["D"]
    assert PlantSetup().phi0 != gen.BINDINGS["plant"]["phi0"]
    assert ReferenceParams().period != gen.BINDINGS["reference"]["period"]
    assert SignalParams().step_height != gen.BINDINGS["disturbance"]["step_height"]


@pytest.mark.fmu
def test_libcosim_applies_the_bindings_like_our_master(scenario_ssd, tmp_path):
    pytest.importorskip("libcosimpy")
    system = scenario_ssd("walking_bindings")
    p = subprocess.run([sys.executable, "-m", "cosim.libcosim", str(system), "--stop", "3.0",
                        "--out", str(tmp_path / "lc")], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    json.loads(p.stdout.strip().splitlines()[-1])
    lc = read_result(str(tmp_path / "lc"))
    ours = simulate(load_system(str(system)), stop=3.0, algorithm="jacobi").df
    c = compare_frames(lc, ours, test_path="libcosim", reference_path="cosim jacobi")
    assert len(c.signals) >= 23 and c.passed, [(s.name, s.reason) for s in c.failed]
    # and the bindings took effect in both: start angle, gait period, the disturbance step at 2 s
    assert ours["plant.phi"].iloc[0] == pytest.approx(0.3, abs=1e-12)
    assert lc["plant.phi"].iloc[0] == pytest.approx(0.3, abs=1e-5)
    d = ours["disturbance.y"].to_numpy()
    t = ours["time"].to_numpy()
    assert d[t < 2.0005].max() == 0.0 and d[t > 2.0005].min() == 0.1
    defaults = simulate(load_system(str(system)), stop=3.0, algorithm="jacobi",
                        overrides={"reference.period": "1.0"}).df
    assert not np.allclose(defaults["reference.r"], ours["reference.r"])
