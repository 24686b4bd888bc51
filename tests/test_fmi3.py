"""FMI 3.0 in the master beyond the Reference FMUs: a Python FMI 3 slave built with pythonfmu3
(so pythonfmu3 builds here and its FMUs pass fmpy's FMI 3 validation), run alone and in a
mixed FMI 2 / FMI 3 system, with FMI 3 failure messages from the one status funnel."""
import subprocess
import sys

import pytest

from cosim import ConfigError
from cosim.master import simulate
from cosim.ssp import load_system

pythonfmu3 = pytest.importorskip("pythonfmu3")

SLAVE = '''
from pythonfmu3 import Fmi3Slave, Fmi3Causality, Fmi3Variability, Float64, Int32


class Gain3(Fmi3Slave):
    """y = k * u, and n counts the steps; refuses to step when u is negative."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k, self.u, self.y, self.n = 2.0, 0.0, 0.0, 0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("k", causality=Fmi3Causality.parameter,
                                       variability=Fmi3Variability.tunable))
        self.register_variable(Float64("u", causality=Fmi3Causality.input,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("y", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Int32("n", causality=Fmi3Causality.output,
                                     variability=Fmi3Variability.discrete))

    def do_step(self, t, dt):
        if self.u < 0:
            return False
        self.y = self.k * self.u
        self.n += 1
        return True
'''


@pytest.fixture(scope="module")
def gain3(tmp_path_factory):
    d = tmp_path_factory.mktemp("gain3")
    (d / "Gain3.py").write_text(SLAVE)
    # a fresh interpreter builds it (docs/cosim.md: never build in a process that ran FMUs)
    p = subprocess.run([sys.executable, "-m", "pythonfmu3", "build", "-f", "Gain3.py", "-d", str(d)],
                       cwd=d, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return d / "Gain3.fmu"


def test_a_pythonfmu3_fmu_is_clean_under_fmpys_fmi3_validation(gain3):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    assert read_model_description(str(gain3)).fmiVersion == "3.0"
    assert validate_fmu(str(gain3)) == []


def test_a_mixed_fmi2_fmi3_system_runs(gain3, tmp_path, reference_fmus):
    """Dahlquist (FMI 2, C) x -> Gain3 (FMI 3, Python) u: y = k x of the step before in
    Gauss-Seidel order (Dahlquist first), n counts the steps."""
    ssd = tmp_path / "mixed.ssd"
    ssd.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="mixed"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription">
  <ssd:System name="mixed"><ssd:Elements>
    <ssd:Component name="d" source="{reference_fmus}/fmi2/Dahlquist.fmu"/>
    <ssd:Component name="g" source="{gain3}"/></ssd:Elements>
  <ssd:Connections><ssd:Connection startElement="d" startConnector="x" endElement="g" endConnector="u"/>
  </ssd:Connections></ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
""")
    for algorithm in ("gauss-seidel", "jacobi"):
        r = simulate(load_system(str(ssd)), step=0.1, overrides={"g.k": 3.0}, algorithm=algorithm)
        assert r.ok, r.message
        df = r.df
        assert list(df["g.n"]) == list(range(11))
        lag = 0 if algorithm == "gauss-seidel" else 1   # Jacobi: u from the step before
        x = list(df["d.x"])
        for k in range(1 + lag, 11):
            assert df["g.y"][k] == pytest.approx(3.0 * x[k - lag], rel=1e-15, abs=0)


def test_an_fmi3_failure_names_the_fmi3_function(gain3):
    r = simulate(load_system(str(gain3)), stop=1.0, step=0.1, overrides={"Gain3.u": -1.0})
    assert r.status == "failed" and r.failed_in == "step"
    assert "component 'Gain3' failed in fmi3DoStep at t=0.0 with fmi3" in r.message
    assert len(r.rows) == 1


def test_a_bad_fmi3_value_is_a_config_error(gain3):
    with pytest.raises(ConfigError, match="'abc' is not a valid Real value"):
        simulate(load_system(str(gain3)), stop=1.0, step=0.1, overrides={"Gain3.k": "abc"})
