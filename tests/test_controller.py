import math

import pytest

from legsea_core import controller as ctl
from legsea_core import plant as pl
from legsea_core.params import ControllerParams, PlantParams, ReferenceParams
from legsea_core.reference import fourier


def test_lyapunov_solution_for_Q_diag_3_1():
    P = ctl.solve_lyapunov(((0.0, 1.0), (-6.0, -4.0)), ((3.0, 0.0), (0.0, 1.0)))
    assert P[0][0] == pytest.approx(17 / 8, rel=1e-12) and P[0][1] == pytest.approx(1 / 4, rel=1e-12)
    assert P[1][1] == pytest.approx(3 / 16, rel=1e-12)


def test_printed_P_is_not_a_lyapunov_solution():
    # paper's P = [[3/8, 1/4], [1/4, 3/16]] gives an indefinite Q (docs/model.md)
    A = ((0.0, 1.0), (-6.0, -4.0))
    P = ((3 / 8, 1 / 4), (1 / 4, 3 / 16))
    Q = [[-sum(A[k][i] * P[k][j] + P[i][k] * A[k][j] for k in range(2)) for j in range(2)] for i in range(2)]
    assert Q == [[pytest.approx(3.0, rel=1e-12), pytest.approx(1.75, rel=1e-12)], [pytest.approx(1.75, rel=1e-12), pytest.approx(1.0, rel=1e-12)]]
    assert Q[0][0] * Q[1][1] - Q[0][1] ** 2 < 0
    # ... but its P B equals the solution's, which is all Eqs. (45), (54) use
    assert ctl.constants(ControllerParams(P=((17 / 8, 1 / 4), (1 / 4, 3 / 16)))).PB == (1 / 4, 3 / 16)


def test_zero_error_means_zero_adaptation():
    cc = ctl.constants(ControllerParams(xm0=(0.3, 0.1)))
    s = ctl.initial_state(cc.params)
    u = [0.4, 0.0, 0.0, 0.3, 0.1, 0.2, 0.0]     # X = Xm exactly
    ev = ctl.evaluate(cc, s, u, 1e-3)
    assert ev.out.e1 == 0.0 and ev.out.e2 == 0.0
    assert ev.dstate[2:] == (0.0, 0.0, 0.0, 0.0, 0.0)
    s1 = ctl.step(cc, s, u, 1e-3)
    assert s1[ctl.KX1:ctl.TH2 + 1] == s[ctl.KX1:ctl.TH2 + 1]


def test_reference_model_euler_step_eq34():
    cc = ctl.constants(ControllerParams(xm0=(0.1, -0.2)))
    s = ctl.initial_state(cc.params)
    u = [0.5, 0, 0, 0, 0, 0, 0]
    s1 = ctl.step(cc, s, u, 1e-3)
    assert s1[ctl.XM1] == pytest.approx(0.1 + 1e-3 * (-0.2), rel=1e-12)
    assert s1[ctl.XM2] == pytest.approx(-0.2 + 1e-3 * (-6 * 0.1 - 4 * -0.2 + 6 * 0.5), rel=1e-12)


def test_adaptation_law_eq45_signs():
    cc = ctl.constants(ControllerParams())
    s = ctl.initial_state(cc.params)
    x1, x2, r = 0.2, 0.1, 0.3
    ev = ctl.evaluate(cc, s, [r, 0, 0, x1, x2, 0, 0], 1e-3)
    sig = 0.25 * x1 + 3 / 16 * x2          # e^T P B with Xm = 0
    assert ev.dstate[2] == pytest.approx(-4000 * x1 * sig, rel=1e-12)
    assert ev.dstate[3] == pytest.approx(-50 * x2 * sig, rel=1e-12)
    assert ev.dstate[4] == pytest.approx(-2000 * r * sig, rel=1e-12)
    assert ev.dstate[5] == pytest.approx(-50 * math.sin(x1) * sig, rel=1e-12)
    assert ev.dstate[6] == pytest.approx(-50 * sig, rel=1e-12)


def _flow(cc, pc, s, x, t, U, eps):
    """Advance plant (RK4, U held), controller state and reference by eps along the nominal flow."""
    ref = ReferenceParams()
    u = list(fourier(ref, t)) + list(pl.outputs(x, pc)[:4])
    ev = ctl.evaluate(cc, s, u, 0.0)
    s1 = list(s)
    for i, d in enumerate(ev.dstate):
        s1[i] = s[i] + eps * d
    x1 = pl.advance(x, (U, 0.0), pc, t, eps, eps)
    u1 = list(fourier(ref, t + eps)) + list(pl.outputs(x1, pc)[:4])
    return ctl.evaluate(cc, s1, u1, 0.0), ev


def test_analytic_derivatives_of_v_x_and_v_1_match_the_flow():
    # nominal plant = simulated plant and tau_D = 0: v_x' and v_1' of the chain rule are exact
    cc = ctl.constants(ControllerParams(Kx0=(0.3, -0.1), Kr0=0.4, Theta0=(0.8, 0.05), xm0=(0.1, 0.2)))
    pc = PlantParams().derived()
    s = ctl.initial_state(cc.params)
    x = pl.initial_state(pc, 0.25, 0.4, 0.3, 1.0)
    t, U, eps = 0.13, 0.2, 1e-6
    ev_p, ev0 = _flow(cc, pc, s, x, t, U, eps)
    ev_m, _ = _flow(cc, pc, s, x, t, U, -eps)
    fd_vx = (ev_p.out.v_x - ev_m.out.v_x) / (2 * eps)
    fd_v1 = (ev_p.out.v_1 - ev_m.out.v_1) / (2 * eps)
    assert ev0.v_x_dot == pytest.approx(fd_vx, rel=1e-5)
    assert ev0.v_1_dot == pytest.approx(fd_v1, rel=1e-4)


def test_f2_of_eq30_is_the_plant_torque_acceleration():
    # z1'' = f2(X2) + U/G with f2 of Eq. (30), taken from the plant simulation (Eq. 22)
    cc = ctl.constants(ControllerParams())
    pc = PlantParams().derived()
    x = pl.initial_state(pc, 0.25, 0.4, 0.3, 1.0)
    U, h = 0.7, 1e-5
    z = [pl.outputs(pl.advance(x, (U, 0.0), pc, 0.0, dt, dt) if dt else x, pc).tau_sea
         for dt in (-h, 0.0, h)]
    z_dd = (z[2] - 2 * z[1] + z[0]) / (h * h)
    y = pl.outputs(x, pc)
    ev = ctl.evaluate(cc, ctl.initial_state(cc.params), [0, 0, 0, y.phi, y.phi_dot, y.tau_sea, y.tau_sea_dot], 0.0)
    from legsea_core.geometry import G
    assert ev.f2 + U / G(pc, y.phi) == pytest.approx(z_dd, rel=1e-4)
    # Eq. (55) drops the zeta terms: it differs by -zeta (z2 G + z1 G') / G
    ev55 = ctl.evaluate(ctl.constants(ControllerParams(f2_mode="eq55")), ctl.initial_state(cc.params),
                        [0, 0, 0, y.phi, y.phi_dot, y.tau_sea, y.tau_sea_dot], 0.0)
    assert ev55.f2 != pytest.approx(ev.f2, rel=1e-3)


def test_difference_mode_estimates_phi_ddot_from_the_previous_sample():
    cc = ctl.constants(ControllerParams(derivative_mode="difference"))
    s = ctl.latch(ctl.initial_state(cc.params), [0, 0, 0, 0.1, 0.5, 0, 0])
    ev = ctl.evaluate(cc, s, [0, 0, 0, 0.1, 0.52, 0.0, 0], 1e-3)
    assert ev.x2dot == pytest.approx(20.0, rel=1e-12)
    cc_m = ctl.constants(ControllerParams(derivative_mode="model"))
    ev_m = ctl.evaluate(cc_m, s, [0, 0, 0, 0.1, 0.52, 0.0, 0], 1e-3)
    assert ev_m.x2dot == pytest.approx((-0.5 * 0.52 - 2 * 9.81 * 0.0525 * math.sin(0.1)) / (2 * 0.0525 ** 2), rel=1e-12)


def test_filtered_mode_low_passes_the_difference():
    cc = ctl.constants(ControllerParams(derivative_mode="filtered", derivative_tau=0.004))
    s = ctl.latch(ctl.initial_state(cc.params), [0, 0, 0, 0.0, 0.0, 0, 0])
    ev = ctl.evaluate(cc, s, [0, 0, 0, 0.0, 0.02, 0, 0], 1e-3)
    assert ev.x2dot == pytest.approx(0.2 * 20.0, rel=1e-12)  # a = h / (tau + h) = 0.2, previous filter state 0
