"""Model Exchange FMUs run by the master (cosim run / simulate): every ME component of a
system in one CVODE (cosim.me_members over cosim.modelexchange), connections between them
resolved in every right-hand side, mixed with co-simulation FMUs at the communication points."""
import shutil

import numpy as np
import pytest

from cosim.master import simulate
from cosim.me_bench import REF, build_c_fmu, coupled_exact
from cosim.ssp import load_system

pytestmark = [pytest.mark.fmu, pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")]
A, B, K, C2 = 1.0, 2.0, 0.8, 0.5


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    d = tmp_path_factory.mktemp("me_pair_master")
    return {n: build_c_fmu(n, str(d)) for n in ("S1", "S2")}


def _ssd(tmp_path, components, connections, name="pair"):
    comps = "".join(components)
    cons = "".join(f'<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" endConnector="{d}">'
                   + (f'<ssc:LinearTransformation factor="{f}" offset="0"/>' if f != 1.0 else "") + "</ssd:Connection>"
                   for a, b, c, d, f in connections)
    p = tmp_path / f"{name}.ssd"
    p.write_text('<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription version="2.0" name="pair" '
                 'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
                 'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
                 'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">'
                 f'<ssd:System name="pair"><ssd:Elements>{comps}</ssd:Elements><ssd:Connections>{cons}'
                 '</ssd:Connections></ssd:System><ssd:DefaultExperiment startTime="0" stopTime="5"/>'
                 '</ssd:SystemStructureDescription>')
    return p


def _comp(name, fmu, params, impl="ModelExchange"):
    pv = "".join(f'<ssv:Parameter name="{k}"><ssv:Real value="{v}"/></ssv:Parameter>' for k, v in params.items())
    return (f'<ssd:Component name="{name}" source="{fmu}" implementation="{impl}"><ssd:ParameterBindings>'
            f'<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="2.0" name="p"><ssv:Parameters>'
            f'{pv}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
            '</ssd:ParameterBindings></ssd:Component>')


def _clock_fmu(tmp_path):
    """The CS FMU of tests/data/fault_fmu (y = time), compiled into tmp_path/Clock.fmu."""
    import subprocess
    import zipfile
    from pathlib import Path
    from fmpy import platform
    from cosim.chost import fmi_headers
    here = Path(__file__).resolve().parent / "data" / "fault_fmu"
    so = tmp_path / "fault.so"
    subprocess.run([shutil.which("cc"), "-shared", "-fPIC", "-I", str(fmi_headers()), str(here / "fault.c"),
                    "-o", str(so)], check=True, capture_output=True)
    src = tmp_path / "Clock.fmu"
    with zipfile.ZipFile(src, "w") as zf:
        zf.write(here / "modelDescription.xml", "modelDescription.xml")
        zf.write(so, f"binaries/{platform}/fault.so")
    return src


def _worst_against_the_held_clock(r, column, h):
    """The largest error of ``column`` (x' = -a x + u, x(0) = 1) against its exact solution when u
    is the clock's new value t_{k+1} held over each step: x_{k+1} = u + (x_k - u) e^{-a h}."""
    import math
    x, worst = 1.0, 0.0
    for k, row in enumerate(r.rows[1:], 1):
        u = k * h
        x = u + (x - u) * math.exp(-A * h)
        worst = max(worst, abs(row[r.columns.index(column)] - x))
    assert len(r.rows) > 10
    return worst


def test_two_coupled_me_fmus_through_the_master_equal_the_exact_solution(pair, tmp_path):
    """The analytic pair (S2 with direct feedthrough) as a system file: within 1e-6 of
    x = V e^{Λt} V⁻¹ x0 on every communication point over 5 s, the connection between the
    two resolved inside the integrator (not at the 10 ms communication points)."""
    ssd = _ssd(tmp_path, [_comp("S1", pair["S1"], {"a": A, "x0": 1.0}), _comp("S2", pair["S2"], {"a": B, "c": C2, "x0": 0.0})],
               [("S1", "y", "S2", "u", K), ("S2", "y", "S1", "u", 1.0)])
    r = simulate(load_system(str(ssd)), stop=5.0, step=0.01, tolerance=1e-8, record=["S1.x", "S2.x"])
    assert r.ok, r.message
    rows = np.array(r.rows, dtype=float)
    exact = coupled_exact(rows[:, 0], (1.0, 0.0), A, B, K, C2)
    cols = [r.columns.index("S1.x"), r.columns.index("S2.x")]
    assert np.max(np.abs(rows[:, cols] - exact)) < 1e-6
    assert {v["implementation"] for v in r.components.values()} == {"ModelExchange"}


def test_the_communication_step_does_not_change_an_all_me_result(pair, tmp_path):
    """Between ME FMUs the coupling is inside the integrator: 0.1 s communication points give
    the values of the 0.01 s run (to the integrator's tolerance)."""
    ssd = _ssd(tmp_path, [_comp("S1", pair["S1"], {"a": A, "x0": 1.0}), _comp("S2", pair["S2"], {"a": B, "c": C2, "x0": 0.0})],
               [("S1", "y", "S2", "u", K), ("S2", "y", "S1", "u", 1.0)])
    fine = simulate(load_system(str(ssd)), stop=5.0, step=0.01, tolerance=1e-8, record=["S1.x"])
    coarse = simulate(load_system(str(ssd)), stop=5.0, step=0.1, tolerance=1e-8, record=["S1.x"])
    f = dict((round(t, 9), x) for t, x in fine.rows)
    assert max(abs(f[round(t, 9)] - x) for t, x in coarse.rows) < 1e-6


@pytest.mark.skipif(not (REF / "fmi2" / "BouncingBall.fmu").is_file(), reason="no Reference FMUs")
@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
def test_bouncing_ball_as_model_exchange_in_the_master(version):
    """--implementation BouncingBall=ModelExchange: the state events (impacts) are located by
    the integrator, the ball never sinks below the floor, and its first impact lies between the
    communication points 0.45 and 0.46 (sqrt(2/9.81) = 0.4515 s)."""
    spec = load_system(str(REF / version / "BouncingBall.fmu"))
    spec.components[0].implementation = "ModelExchange"
    r = simulate(spec, stop=3.0, step=0.01)
    assert r.ok, r.message
    t = np.array([row[0] for row in r.rows])
    h = np.array([row[r.columns.index("BouncingBall.h")] for row in r.rows])
    v = np.array([row[r.columns.index("BouncingBall.v")] for row in r.rows])
    assert h.min() > -1e-6
    k = int(np.argmax(v > 0))                      # the first row after the first bounce
    assert t[k - 1] == pytest.approx(0.45) and t[k] == pytest.approx(0.46)


def test_a_co_simulation_fmu_drives_an_me_fmu_at_the_communication_points(pair, tmp_path):
    """Mixed: a CS FMU (tests/data/fault_fmu, y = time, stepped first) feeds the ME FMU S1
    (x' = -a x + u); Gauss-Seidel hands S1 the source's new value, held over the step, so
    x_{k+1} = u + (x_k - u) e^{-a h} with u = t_{k+1} exactly; the ME side integrates it to
    1e-7."""
    src = _clock_fmu(tmp_path)
    ssd = _ssd(tmp_path, [f'<ssd:Component name="clock" source="{src}"/>', _comp("S1", pair["S1"], {"a": A, "x0": 1.0})],
               [("clock", "y", "S1", "u", 1.0)], name="mixed")
    h = 0.05
    r = simulate(load_system(str(ssd)), stop=2.0, step=h, tolerance=1e-10, record=["S1.x", "clock.y"])
    assert r.ok, r.message
    assert r.settings["order"] == ["clock", "S1"]
    assert _worst_against_the_held_clock(r, "S1.x", h) < 1e-7


def test_the_group_takes_every_members_outside_inputs_when_it_steps(pair, tmp_path):
    """Two ME members in one group, the second fed by a CS FMU stepped before the group: the
    group steps when its first member (S1) is stepped, and takes S2's input from the source's
    new value then (u = t_{k+1}), not the one S2 was handed a step before (t_k)."""
    src = _clock_fmu(tmp_path)
    ssd = _ssd(tmp_path, [f'<ssd:Component name="clock" source="{src}"/>',
                          _comp("S1", pair["S1"], {"a": A, "x0": 1.0}),
                          _comp("S2", pair["S1"], {"a": A, "x0": 1.0})],
               [("clock", "y", "S2", "u", 1.0)], name="group")
    h = 0.05
    r = simulate(load_system(str(ssd)), stop=1.0, step=h, tolerance=1e-10, record=["S2.x"],
                 allow_unconnected=True)
    assert r.ok, r.message
    assert r.settings["order"] == ["clock", "S1", "S2"]
    assert _worst_against_the_held_clock(r, "S2.x", h) < 1e-7
