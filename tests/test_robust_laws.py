"""Robust laws that keep their precision: switching-sigma, leakage toward a prior,
the smooth projection; against hand-computed values, their time derivatives against finite
differences, the C controller against the Python core."""
import math
import random

import pytest

from legsea_core import adaptation as ad
from legsea_core import controller as ctl
from legsea_core.errors import ParameterError
from legsea_core.params import ControllerParams


def test_switching_sigma_by_hand():
    s0, M0 = 0.2, 0.5
    assert ad.switching_sigma(s0, M0, 0.0) == 0.0
    assert ad.switching_sigma(s0, M0, 0.5) == 0.0                         # on the ball: still none
    assert ad.switching_sigma(s0, M0, 0.75) == pytest.approx(0.1, rel=1e-12)   # halfway: sigma0 / 2
    assert ad.switching_sigma(s0, M0, 1.0) == pytest.approx(0.2, rel=1e-12)    # 2 M0: sigma0, continuous
    assert ad.switching_sigma(s0, M0, 7.0) == 0.2


def test_smooth_projection_by_hand():
    # [-1, 1], eps = 0.1: c = 0, h = 1; at theta = 0.99, f = (1.1 * 0.9801 - 1) / 0.1 = 0.7811
    d, _ = ad.smooth_projection(0.99, 2.0, 0.0, -1.0, 1.0, 0.1)
    assert d == pytest.approx(2.0 * (1 - 0.7811), rel=1e-12)
    assert ad.smooth_projection(0.99, -2.0, 3.0, -1.0, 1.0, 0.1) == (-2.0, 3.0)    # pointing inwards: untouched
    assert ad.smooth_projection(0.5, 2.0, 3.0, -1.0, 1.0, 0.1) == (2.0, 3.0)       # inside the inner box
    assert ad.smooth_projection(1.0, 2.0, 0.0, -1.0, 1.0, 0.1)[0] == pytest.approx(0.0, abs=1e-12)   # f = 1
    # an off-centre box [0.1, 0.9]: c = 0.5, h = 0.4; at 0.11, f = (1.1 * 0.39^2 - 0.16) / 0.016 = 0.456875
    assert ad.smooth_projection(0.11, -1.0, 0.0, 0.1, 0.9, 0.1)[0] == pytest.approx(-(1 - 0.456875), rel=1e-9)
    assert ad.smooth_projection(0.12, -1.0, 0.0, 0.1, 0.9, 0.1)[0] == -1.0     # 0.38 from c: inside the inner box


def test_smooth_projection_keeps_the_gain_in_its_bounds():
    # a law pushing outwards forever: the projected gain creeps up to the bound, never beyond it
    th, h = 0.0, 1e-3
    for _ in range(20000):
        th += h * ad.smooth_projection(th, 5.0, 0.0, -1.0, 1.0, 0.1)[0]
    assert 0.99 < th <= 1.0


def _rb(**kw):
    p = ControllerParams(gamma_x=((2.0, 0.0), (0.0, 3.0)), gamma_r=4.0, gamma_theta=((5.0, 0.0), (0.0, 6.0)), **kw)
    return ad.from_params(p)


def test_switching_sigma_leaks_only_outside_the_ball_toward_the_prior():
    rb = _rb(sigma_switch=0.2, sigma_switch_M0=0.5, prior_Kx2=0.478)
    assert rb.theta0 == (0.0, 0.478, 0.0, 0.0, 0.0)
    base = [0.1, -0.2, 0.3, 0.05, 0.0]
    inside = [0.1, 0.478 + 0.3, 0.0, 0.0, 0.0]                         # |dev| = sqrt(0.01 + 0.09) < 0.5
    d, _ = ad.modify(rb, inside, base, [0.0] * 5, 0.0, 0.0)
    assert d == base                                                  # no leakage: no bias
    theta = [0.3, 0.478 - 0.4, 0.2, 0.1, 0.0]                          # dev = (0.3, -0.4, 0.2, 0.1, 0)
    n = math.sqrt(0.09 + 0.16 + 0.04 + 0.01)                          # 0.5477: in (M0, 2 M0]
    ws = 0.2 * (n / 0.5 - 1.0)
    dev = [0.3, -0.4, 0.2, 0.1, 0.0]
    gam = [2.0, 3.0, 4.0, 5.0, 6.0]
    d, _ = ad.modify(rb, theta, base, [0.0] * 5, 0.0, 0.0)
    assert d == pytest.approx([base[i] - gam[i] * ws * dev[i] for i in range(5)], rel=1e-12)


def test_sigma_modification_toward_a_prior():
    rb = _rb(sigma_mod=0.1, prior_Kx2=0.478, prior_Theta1=1.03)
    theta = [0.0, 0.3, 0.0, 0.5, 0.0]
    d, _ = ad.modify(rb, theta, [0.0] * 5, [0.0] * 5, 0.0, 0.0)
    assert d == pytest.approx([0.0, -3.0 * 0.1 * (0.3 - 0.478), 0.0, -5.0 * 0.1 * (0.5 - 1.03), 0.0], rel=1e-12)


@pytest.mark.parametrize("kw", [dict(sigma_switch=0.3, sigma_switch_M0=0.4),
                                dict(projection="smooth", proj_Kx1_min=-0.2, proj_Kx1_max=0.2, proj_Kx2_min=-0.3,
                                     proj_Kx2_max=0.3, proj_Kr_min=-0.2, proj_Kr_max=0.2),
                                dict(sigma_switch=0.3, sigma_switch_M0=0.4, projection="smooth", proj_Kx1_min=-0.2,
                                     proj_Kx1_max=0.2, e_mod=0.5)])
def test_the_returned_second_derivative_is_the_time_derivative_of_the_modified_law(kw):
    # along theta(t) = theta + t theta', base law d(t) = d + t dd, s(t) = s + t s': central differences
    rb = _rb(**kw)
    # Kx1, Kx2, Kr in the boundary layer (f = 0.46, 0.64, 0.78) with laws pointing outwards: projection active
    theta = [0.195, -0.295, 0.198, 0.3, 0.2]
    base, base_d, s, s_d = [0.4, -0.5, 0.3, 0.2, 0.1], [1.0, -2.0, 0.5, 0.3, -0.4], 0.02, 0.3
    d0, dd0 = ad.modify(rb, theta, base, base_d, s, s_d)
    if rb.smooth:                                                   # the projection did act on Kx1, Kx2, Kr
        import dataclasses
        free = ad.modify(dataclasses.replace(rb, smooth=False, project=False), theta, base, base_d, s, s_d)[0]
        assert abs(d0[0]) < 0.6 * abs(free[0]), (d0, free)             # Kx1: f = 0.46
    eps = 1e-7
    plus = ad.modify(rb, [theta[i] + eps * d0[i] for i in range(5)], [base[i] + eps * base_d[i] for i in range(5)],
                     base_d, s + eps * s_d, s_d)[0]
    minus = ad.modify(rb, [theta[i] - eps * d0[i] for i in range(5)], [base[i] - eps * base_d[i] for i in range(5)],
                      base_d, s - eps * s_d, s_d)[0]
    fd = [(a - b) / (2 * eps) for a, b in zip(plus, minus)]
    assert dd0 == pytest.approx(fd, rel=1e-5, abs=1e-6)


def test_parameters_are_checked():
    with pytest.raises(ParameterError, match="`sigma_switch` must be non-negative"):
        ControllerParams(sigma_switch=-1.0)
    with pytest.raises(ParameterError, match="`sigma_switch_M0` must be positive"):
        ControllerParams(sigma_switch_M0=0.0)
    with pytest.raises(ParameterError, match="projection='smooth' needs a diagonal `gamma_x`"):
        ControllerParams(projection="smooth", gamma_x=((4000.0, 1.0), (1.0, 50.0)))
    with pytest.raises(ParameterError, match="projection='smooth': the initial Kx2"):
        ControllerParams(projection="smooth", Kx0=(0.0, 2.0))
    assert ad.from_params(ControllerParams()) is None        # all off: Eq. (45) exactly


@pytest.mark.fmu
def test_c_controller_implements_the_new_laws_as_the_python_core(built_fmus, tmp_path):
    from conftest import native_mrac
    evaluate = native_mrac(built_fmus, tmp_path)
    rng = random.Random(11)
    cases = [dict(sigma_switch=0.3, sigma_switch_M0=0.3, prior_Kx2=0.478, prior_Theta1=1.03),
             dict(projection="smooth", proj_Kx2_min=-0.1, proj_Kx2_max=0.7, proj_Theta1_min=-0.2, proj_Theta1_max=1.5),
             dict(projection="smooth", sigma_switch=0.5, e_mod=0.2)]
    for kw in cases:
        p = ControllerParams(**kw)
        cc = ctl.constants(p)
        modes = (b"eq30", b"difference", p.projection.encode(), b"off")
        for _ in range(30):
            s = ctl.initial_state(p)
            s[ctl.XM1], s[ctl.XM2] = rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4)
            for i, g in enumerate(ad.GAINS):   # gains inside their bounds (the projection's domain)
                s[ctl.KX1 + i] = rng.uniform(getattr(p, f"proj_{g}_min"), getattr(p, f"proj_{g}_max"))
            s[ctl.MEM_X2], s[ctl.MEM_VALID], s[ctl.DT] = rng.uniform(-2, 2), 1.0, 1e-3
            u = [rng.uniform(-0.3, 0.6), rng.uniform(-2, 2), rng.uniform(-20, 20), rng.uniform(-0.3, 0.8),
                 rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-30, 30), 0.0]
            ev = ctl.evaluate(cc, s, u, 1e-3)
            want = list(ev.out) + list(ev.dstate) + [ev.x2dot]
            out = evaluate(p, modes, s, u, 1e-3)
            assert len(out) == len(want) and all(abs(a - b) <= 1e-11 * max(1.0, abs(b)) for a, b in zip(out, want)), \
                (kw, out, want)


def test_burst_map_runs_its_cells_and_refuses_bad_input(tmp_path, capsys):
    import pandas as pd
    from legsea_tools import burst_map
    out = tmp_path / "bm"
    assert burst_map.main(["--stop", "5", "--steps", "1,10", "--modes", "difference", "--algorithms", "gauss-seidel",
                           "--out", str(out)]) == 0
    rows = pd.read_csv(out / "burst_map.csv")
    assert len(rows) == 4 and list(rows["adaptation"]) == ["on", "off", "on", "off"]
    ok = rows[rows["step_ms"] == 1.0]
    assert set(ok["status"]) == {"ok"} and set(ok["burst"]) == {0.0}
    assert set(rows[rows["step_ms"] == 10.0]["status"]) == {"failed"}      # 10 ms diverges (claim 18)
    assert "| 1 | difference | gauss-seidel | on | no |" in (out / "burst_map.md").read_text()
    assert burst_map.main(["--modes", "spline", "--out", str(out)]) == 2
    assert "unknown mode ['spline']" in capsys.readouterr().err
