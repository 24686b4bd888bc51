"""The master's stepping loop, checked through what the FMUs must have seen.

The controller's reference model is advanced by forward Euler with the inputs
it was given (Eq. 34, X_m' = A_m X_m + B_m r), so its recorded xm2 tells which
r it saw in each step: Gauss-Seidel in the order reference -> plant ->
controller hands it r(t_{k+1}) (the reference already stepped), Jacobi and a
controller-first order hand it r(t_k). Rows, times, linear transformations and
the initial propagation are checked the same way, from the CSV alone.
"""
import math

import numpy as np
import pytest

from cosim import load_system, simulate
from legsea_core.params import ReferenceParams
from legsea_core.reference import fourier

pytestmark = pytest.mark.fmu

H = 1e-3
A21, A22, B2 = -6.0, -4.0, 6.0          # Section 4's A_m, B_m (the controller FMU's defaults)


def _xm2_residuals(df):
    xm1 = df["controller.xm1"].to_numpy()
    xm2 = df["controller.xm2"].to_numpy()
    r = df["reference.r"].to_numpy()
    step = lambda rr: xm2[:-1] + H * (A21 * xm1[:-1] + A22 * xm2[:-1] + B2 * rr)
    fresh = np.max(np.abs(xm2[1:] - step(r[1:])))      # saw r(t_{k+1})
    old = np.max(np.abs(xm2[1:] - step(r[:-1])))       # saw r(t_k)
    return fresh, old


def test_gauss_seidel_hands_on_fresh_values_and_jacobi_old_ones(walking_ssd):
    spec = load_system(str(walking_ssd))
    gs = simulate(spec, stop=0.05, step=H, algorithm="gauss-seidel")
    ja = simulate(spec, stop=0.05, step=H, algorithm="jacobi")
    late = simulate(spec, stop=0.05, step=H, algorithm="gauss-seidel",
                    order=["controller", "plant", "reference", "disturbance"])
    assert gs.ok and ja.ok and late.ok
    assert gs.settings["order"] == ["reference", "disturbance", "plant", "controller"]
    fresh, old = _xm2_residuals(gs.df)
    assert fresh < 1e-15 and old > 1e-7
    for r in (ja, late):
        fresh, old = _xm2_residuals(r.df)
        assert old < 1e-15 and fresh > 1e-7
    assert not np.array_equal(gs.df.to_numpy(), ja.df.to_numpy())


def test_time_grid_rows_and_what_the_reference_was_asked_for(walking_ssd):
    spec = load_system(str(walking_ssd))
    r = simulate(spec, start=0.2, stop=0.25, step=H, output_interval=5 * H)
    assert r.ok and r.steps == 50
    t = r.df["time"].to_numpy()
    assert len(t) == 11
    assert t == pytest.approx([0.2 + 5 * i * H for i in range(11)], abs=1e-12)
    # the GaitReference FMU evaluates r at the time the master says the step ends
    ref = ReferenceParams(period=1.0)
    assert r.df["reference.r"].to_numpy() == pytest.approx([fourier(ref, ti)[0] for ti in t], rel=1e-12, abs=1e-15)
    assert r.df["reference.r_dot"].to_numpy() == pytest.approx([fourier(ref, ti)[1] for ti in t], rel=1e-12)


def test_initial_values_are_propagated_before_the_first_step(walking_ssd):
    df = simulate(load_system(str(walking_ssd)), stop=0.01, step=H).df
    assert df["plant.phi"].iloc[0] == pytest.approx(0.2, rel=1e-15)       # phi0 of Section 4
    assert df["reference.r"].iloc[0] == pytest.approx(fourier(ReferenceParams(), 0.0)[0], rel=1e-14)
    # the controller's outputs at t = 0 were computed from the plant's initial outputs
    assert df["controller.e1"].iloc[0] == pytest.approx(0.2 - df["controller.xm1"].iloc[0], rel=1e-14)


HEAD = '''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="t"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="t"><ssd:Elements>'''


@pytest.mark.parametrize("factor, offset", [(2.5, 0.25), (1.0, -0.4), (0.0, 0.1)])
def test_linear_transformation_factor_and_offset(built_fmus, tmp_path, factor, offset):
    el = (f'<ssd:Component name="s" source="{built_fmus}/SignalSource.fmu"/>'
          f'<ssd:Component name="c" source="{built_fmus}/MracBacksteppingController.fmu"/>')
    con = ('<ssd:Connection startElement="s" startConnector="y" endElement="c" endConnector="r">'
           f'<ssc:LinearTransformation factor="{factor}" offset="{offset}"/></ssd:Connection>')
    p = tmp_path / "t.ssd"
    p.write_text(HEAD + el + "</ssd:Elements><ssd:Connections>" + con
                 + "</ssd:Connections></ssd:System></ssd:SystemStructureDescription>")
    res = simulate(load_system(str(p)), stop=H, step=H, allow_unconnected=True, overrides={"s.offset": "0.3"})
    assert res.ok
    df = res.df
    assert df["s.y"].to_numpy() == pytest.approx([0.3, 0.3], rel=1e-15)
    # one Euler step of Eq. (34) from X_m = 0 with r = factor * y + offset
    assert df["c.xm2"].iloc[1] == pytest.approx(H * B2 * (factor * 0.3 + offset), rel=1e-13, abs=1e-18)
    assert df["c.xm1"].iloc[1] == 0.0


def test_a_failing_step_stops_the_run(walking_ssd):
    # 50 ms steps diverge (docs/model.md): the plant refuses a step and the master must stop there
    r = simulate(load_system(str(walking_ssd)), stop=2.0, step=5e-2)
    assert r.status == "failed"
    assert r.steps < 40 and len(r.rows) == r.steps + 1
    assert all(math.isfinite(v) for row in r.rows for v in row)
