"""The in-process loop: paper's figure, bounded gains, convergence in step size."""
import math

import numpy as np
import pytest

from legsea_core.closed_loop import simulate
from legsea_core.params import ControllerParams


def _after(d, key, t0=2.0):
    t = np.asarray(d["time"])
    return np.asarray(d[key])[t >= t0]


@pytest.fixture(scope="module")
def default_run():
    return simulate(step=1e-3, stop=10.0)


def test_default_scenario_meets_the_papers_error(default_run):
    d = default_run
    assert d["status"] == "ok"
    e1 = _after(d, "plant.phi") - _after(d, "controller.xm1")
    assert np.max(np.abs(e1)) <= 0.03          # paper: ~0.03 rad
    assert all(math.isfinite(v) for k, col in d.items() if k != "status" for v in col)


@pytest.mark.slow
def test_adaptive_gains_settle_and_stay_bounded():
    # over 120 s every gain stays bounded and its drift between 30 s windows shrinks
    # (measured: Theta2 -0.151, -0.171, -0.190, ... -> -0.199 at 300 s; docs/model.md)
    d = simulate(step=1e-3, stop=120.0)
    t = np.asarray(d["time"])
    for g in ("Kx1", "Kx2", "Kr", "Theta1", "Theta2"):
        a = np.asarray(d[f"controller.{g}"])
        assert np.max(np.abs(a)) < 5.0
        means = [a[(t >= w) & (t < w + 30)].mean() for w in (30, 60, 90)]
        steps = [abs(means[1] - means[0]), abs(means[2] - means[1])]
        assert steps[1] <= steps[0] + 1e-4, (g, means)
    e1 = _after(d, "plant.phi", 90.0) - _after(d, "controller.xm1", 90.0)
    assert np.max(np.abs(e1)) < 1e-3


def test_converges_in_communication_step():
    # controller held and Euler-integrated over each step: first order in h
    ref = simulate(step=1.25e-4, stop=2.0)
    errs = []
    for h in (1e-3, 5e-4, 2.5e-4):
        d = simulate(step=h, stop=2.0)
        errs.append(abs(d["plant.phi"][-1] - ref["plant.phi"][-1]))
    assert errs[0] > errs[1] > errs[2]
    assert 1.5 < errs[0] / errs[1] < 3.0 and 1.5 < errs[1] / errs[2] < 3.5


def test_plant_internal_step_converges():
    a = simulate(step=1e-3, stop=1.0, max_internal_step=1e-3)
    b = simulate(step=1e-3, stop=1.0, max_internal_step=1e-4)
    c = simulate(step=1e-3, stop=1.0, max_internal_step=5e-5)
    assert abs(a["plant.phi"][-1] - c["plant.phi"][-1]) < 1e-6
    assert abs(b["plant.phi"][-1] - c["plant.phi"][-1]) < 1e-9


def test_difference_derivative_diverges_at_the_papers_10_ms():
    # the GUIDE's observation, reproduced: phi'' by backward difference at 10 ms diverges early
    d = simulate(control=ControllerParams(derivative_mode="difference"), step=1e-2, stop=3.0)
    assert d["status"] != "ok" and float(d["status"].split("t=")[1]) < 0.3


def test_model_derivative_is_stable_at_10_ms():
    d = simulate(control=ControllerParams(derivative_mode="model"), step=1e-2, stop=10.0)
    e1 = _after(d, "plant.phi") - _after(d, "controller.xm1")
    assert d["status"] == "ok" and np.max(np.abs(e1)) < 0.03


def test_jacobi_lags_one_step_and_is_less_stable():
    assert simulate(step=3e-3, stop=5.0, scheme="jacobi")["status"] == "ok"
    assert simulate(step=5e-3, stop=5.0, scheme="jacobi")["status"] != "ok"
    assert simulate(step=5e-3, stop=5.0, scheme="gauss-seidel")["status"] == "ok"


@pytest.mark.parametrize("D", [0.6, 1.0])
def test_default_derivative_is_robust_to_a_damping_mismatch(D):
    # the plant's D differs from the controller's nominal 0.5: measured phi'' keeps e1 small,
    # the nominal-model phi'' lets the gains wander far (docs/model.md, "Implicit terms")
    from legsea_core.params import PlantParams
    t0 = 10.0
    d = simulate(plant=PlantParams(D=D), step=1e-3, stop=20.0)
    e1 = _after(d, "plant.phi", t0) - _after(d, "controller.xm1", t0)
    assert d["status"] == "ok" and np.max(np.abs(e1)) < 0.01
    m = simulate(plant=PlantParams(D=D), control=ControllerParams(derivative_mode="model"), step=1e-3, stop=20.0)
    em = _after(m, "plant.phi", t0) - _after(m, "controller.xm1", t0)
    assert np.max(np.abs(em)) > 3 * np.max(np.abs(e1))


def test_eq55_option_runs():
    d = simulate(control=ControllerParams(f2_mode="eq55"), step=1e-3, stop=5.0)
    assert d["status"] == "ok"
