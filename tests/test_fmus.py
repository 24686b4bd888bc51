"""Real FMUs built into a temp folder and run by the master (integration)."""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import pytest

from cosim import load_system, simulate
from legsea_core.closed_loop import simulate as in_process
from legsea_core.params import PlantParams

pytestmark = pytest.mark.fmu
NAMES = ("LegSeaPlant", "MracBacksteppingController", "GaitReference")


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_reports_no_problem(built_fmus, name):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(built_fmus / f"{name}.fmu")) == []


def _max_rel_diff(df, d):
    worst = 0.0
    for c in df.columns:
        if c == "disturbance.y" and c not in d:     # the system's disturbance source; tau_D = 0 in-process
            assert not df[c].to_numpy().any()
            continue
        a, b = np.asarray(d[c]), df[c].to_numpy()
        worst = max(worst, float(np.max(np.abs(a - b)) / (1.0 + np.max(np.abs(a)))))
    return worst


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_cosimulation_agrees_with_the_in_process_loop(walking_ssd, algorithm):
    r = simulate(load_system(str(walking_ssd)), stop=2.0, step=1e-3, algorithm=algorithm)
    assert r.ok, r.message
    d = in_process(step=1e-3, stop=2.0, scheme=algorithm)
    # same equations and call order; only t_k + h vs start + (k+1) h rounding differs
    assert _max_rel_diff(r.df, d) < 1e-12


def test_parameter_override_reaches_the_plant(walking_ssd):
    r = simulate(load_system(str(walking_ssd)), stop=1.0, step=1e-3, overrides={"plant.D": "0.8"})
    d = in_process(plant=PlantParams(D=0.8), step=1e-3, stop=1.0)
    assert _max_rel_diff(r.df, d) < 1e-12
    assert r.components["plant"]["values"]["D"] == 0.8


def test_fmu_state_rollback_through_the_binary(built_fmus):
    from conftest import fmu_rollback
    first, restored, deserialized = fmu_rollback(str(built_fmus / "LegSeaPlant.fmu"))
    assert restored == first
    assert deserialized == first


def test_fmus_are_self_contained(walking_ssd):
    """In a fresh interpreter the FMUs import legsea_core from their own resources/."""
    code = (
        "import json, sys\n"
        "from cosim import load_system, simulate\n"
        f"r = simulate(load_system({str(walking_ssd)!r}), stop=0.05, step=1e-3)\n"
        "import legsea_core, legsea_fmi\n"
        "print(json.dumps({'ok': r.ok, 'core': legsea_core.__file__, 'fmi': legsea_fmi.__file__,\n"
        "                  'preloaded': 'legsea_core' in sys.modules}))\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=tempfile.gettempdir(), check=True)
    info = json.loads(out.stdout.strip().splitlines()[-1])
    src = os.path.join(os.path.dirname(os.path.dirname(__file__)), "src")
    assert info["ok"]
    for key in ("core", "fmi"):
        assert "/resources/" in info[key], info
        assert not os.path.abspath(info[key]).startswith(os.path.abspath(src)), info


GAIN = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class PlainGain(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k, self.u, self.y = 2.0, 0.0, 0.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = self.k * self.u
        return True
'''


def test_a_plain_pythonfmu_fmu_runs_in_the_master(built_fmus, tmp_path):
    """The master is generic: an FMU without dependency information (plain pythonfmu) works."""
    script = tmp_path / "plain_gain_slave_for_test.py"
    script.write_text(GAIN)
    # in a fresh interpreter: this process may already import pythonfmu from an FMU's resources/
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(tmp_path)],
                   check=True, capture_output=True)
    fmu = tmp_path / "PlainGain.fmu"
    ssd = tmp_path / "gain.ssd"
    ssd.write_text(f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="gain"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="gain"><ssd:Elements>
    <ssd:Component name="gain" source="{fmu}"><ssd:ParameterBindings><ssd:ParameterBinding>
      <ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
        <ssv:Parameter name="k"><ssv:Real value="3.0"/></ssv:Parameter>
      </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>
    </ssd:ParameterBinding></ssd:ParameterBindings></ssd:Component>
    <ssd:Component name="ref" source="{built_fmus / 'GaitReference.fmu'}"/>
  </ssd:Elements><ssd:Connections>
    <ssd:Connection startElement="ref" startConnector="r" endElement="gain" endConnector="u"/>
  </ssd:Connections></ssd:System>
</ssd:SystemStructureDescription>''')
    r = simulate(load_system(str(ssd)), stop=0.1, step=1e-2)
    assert r.ok, r.message
    df = r.df
    assert r.settings["order"] == ["ref", "gain"]
    assert np.allclose(df["gain.y"].to_numpy()[1:], 3.0 * df["ref.r"].to_numpy()[1:], rtol=0, atol=1e-15)


@pytest.mark.parametrize("fmu", ["LegSeaPlant.fmu", "fmi3/LegSeaPlant.fmu"])
def test_the_plants_initial_outputs_depend_on_its_parameters_not_its_inputs(built_fmus, fmu):
    """InitialUnknowns with their dependencies (the parameters, no input): a host that reads
    them (OMSimulator for FMI 2) sees no algebraic loop between plant and controller at start-up;
    the controller keeps the FMI default (every known), its outputs do depend on its inputs."""
    from fmpy import read_model_description
    md = read_model_description(str(built_fmus / fmu))
    params = {v.name for v in md.modelVariables if v.causality == "parameter"}
    assert md.initialUnknowns and all(u.dependencies is not None for u in md.initialUnknowns)
    for u in md.initialUnknowns:
        assert {d.name for d in u.dependencies} == params
    ctl = read_model_description(str(built_fmus / fmu.replace("LegSeaPlant", "MracBacksteppingController")))
    assert all(u.dependencies is None for u in ctl.initialUnknowns)
