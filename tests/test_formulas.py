"""Every formula of the core against an independent computation.

The geometry is rebuilt from coordinates (no alpha, sigma, d6, d7, delta):
E at the origin, B = (d4, d5) fixed (EA along x, AB perpendicular to it), C on
the link at (-d1, d2 + d3) rotated by phi. Then L_SEA = |CB| (Eq. 10), the
moment arm of a force along CB about E is -(C x B) / L (Eq. 4), sin(gamma) is
the sine of the angle at C (Eq. 3), G = -1 / (k arm) (Eq. 24) and G', G'' are
finite differences of that independent G. The plant, the controller, the PID
and the reference are then checked term by term through their public functions
against the paper's equations written out here, with explicit tolerances: a
changed factor, sign or index in the core makes one of these fail.
"""
import math

import pytest

from legsea_core import controller as ctl
from legsea_core import geometry as geo
from legsea_core import pid
from legsea_core import plant as pl
from legsea_core.params import ControllerParams, PlantParams, ReferenceParams
from legsea_core.pid import PidParams
from legsea_core.reference import Table, fourier

PP = PlantParams()
C = PP.derived()
# a plant with every term non-zero and m_C != m, so that m / m_C is visible
PP2 = PlantParams(m=2.3, D=0.7, k=18000.0, zeta=40.0, m_C=1.6, g=9.7)
C2 = PP2.derived()


# ---------------------------------------------------------------- independent geometry
def _points(p: PlantParams, phi: float):
    cx0, cy0 = -p.d1, p.d2 + p.d3                       # C in the link frame at phi = 0
    c, s = math.cos(phi), math.sin(phi)
    C_ = (c * cx0 - s * cy0, s * cx0 + c * cy0)
    B_ = (p.d4, p.d5)
    return C_, B_


def L_ind(p, phi):
    (cx, cy), (bx, by) = _points(p, phi)
    return math.hypot(bx - cx, by - cy)


def arm_ind(p, phi):
    (cx, cy), (bx, by) = _points(p, phi)
    return -(cx * by - cy * bx) / L_ind(p, phi)


def sin_gamma_ind(p, phi):
    (cx, cy), (bx, by) = _points(p, phi)
    ecx, ecy = -cx, -cy                                 # C -> E
    cbx, cby = bx - cx, by - cy                         # C -> B
    return abs(ecx * cby - ecy * cbx) / (math.hypot(ecx, ecy) * math.hypot(cbx, cby))


def G_ind(p, phi):
    return -1.0 / (p.k * arm_ind(p, phi))


def d1(f, x, h=1e-4):
    """Fourth-order central first difference."""
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


def d2(f, x, h=1e-3):
    """Fourth-order central second difference."""
    return (-f(x + 2 * h) + 16 * f(x + h) - 30 * f(x) + 16 * f(x - h) - f(x - 2 * h)) / (12 * h * h)


PHIS = (-0.35, -0.1, 0.0, 0.2, 0.45, 0.9)


@pytest.mark.parametrize("phi", PHIS)
def test_geometry_against_coordinates(phi):
    assert geo.L_sea(C, phi) == pytest.approx(L_ind(PP, phi), rel=1e-13)
    assert geo.lever(C, phi) == pytest.approx(arm_ind(PP, phi), rel=1e-12)
    assert geo.sin_gamma(C, phi) == pytest.approx(sin_gamma_ind(PP, phi), rel=1e-12)
    assert geo.G(C, phi) == pytest.approx(G_ind(PP, phi), rel=1e-12)
    L, L1, L2 = geo.L_sea_derivatives(C, phi)
    assert L == pytest.approx(L_ind(PP, phi), rel=1e-13)
    assert L1 == pytest.approx(d1(lambda x: L_ind(PP, x), phi), rel=1e-8, abs=1e-12)
    assert L2 == pytest.approx(d2(lambda x: L_ind(PP, x), phi), rel=1e-6, abs=1e-10)
    g0, g1, g2 = geo.G_derivatives(C, phi)
    assert g0 == pytest.approx(G_ind(PP, phi), rel=1e-12)
    assert g1 == pytest.approx(d1(lambda x: G_ind(PP, x), phi), rel=1e-8)
    assert g2 == pytest.approx(d2(lambda x: G_ind(PP, x), phi), rel=1e-6)


def test_delta_beta_and_singular_angle_by_hand():
    phi = 0.3
    alpha = math.atan2(0.028, 0.105)
    sigma = math.atan2(0.118, 0.035)
    assert geo.beta(C, phi) == pytest.approx(alpha + 0.3, rel=1e-15)
    assert geo.delta(C, phi) == pytest.approx(0.3 + alpha + math.pi / 2 - sigma, rel=1e-15)
    # the singular angle is where the coordinates' moment arm crosses zero
    phi_s = geo.singular_angle(C)
    assert phi_s == pytest.approx(sigma - alpha - math.pi / 2, rel=1e-14)
    assert arm_ind(PP, phi_s - 1e-6) < 0.0 < arm_ind(PP, phi_s + 1e-6)


def test_G_time_derivatives_by_the_chain_rule_of_the_independent_G():
    phi, w, a = 0.3, 1.7, -4.0
    g0, gd, gdd = geo.G_time_derivatives(C, phi, w, a)
    # G(phi(t)) with phi(t) = phi + w t + a t^2 / 2, differentiated in t
    f = lambda t: G_ind(PP, phi + w * t + 0.5 * a * t * t)
    assert g0 == pytest.approx(G_ind(PP, phi), rel=1e-12)
    assert gd == pytest.approx(d1(f, 0.0), rel=1e-8)
    assert gdd == pytest.approx(d2(f, 0.0), rel=1e-6)


@pytest.mark.parametrize("phi", (-0.2, 0.4))
def test_gravity_force_term_eq9_with_m_C_not_m(phi):
    # F_R = m g d3 sin(phi) / arm (gravity torque over the SEA's lever), divided by m_C
    expect = PP2.m * PP2.g * PP2.d3 * math.sin(phi) / arm_ind(PP2, phi) / PP2.m_C
    assert geo.gravity_force_term(C2, phi) == pytest.approx(expect, rel=1e-12)


# ---------------------------------------------------------------- plant
def rhs_ind(p, x, u):
    """Eqs. (28), (22), (9), (23) written from the paper."""
    phi, w, dl, dld = x
    U, tau_D = u
    J = p.m * p.d3 ** 2
    tau_sea = -p.k * dl * arm_ind(p, phi)                                       # Eq. (23)
    phi_dd = -p.D / J * w - p.g / p.d3 * math.sin(phi) + tau_D / J + tau_sea / J  # Eq. (28)
    m_C = p.m_C if p.m_C is not None else p.m
    F_R = p.m * p.g * p.d3 * math.sin(phi) / arm_ind(p, phi)                    # Eq. (9)
    dl_dd = U - F_R / m_C - p.zeta * dld - p.k / m_C * dl                       # Eq. (22)
    return w, phi_dd, dld, dl_dd


@pytest.mark.parametrize("p", (PP, PP2), ids=("tableI", "perturbed"))
@pytest.mark.parametrize("x, u", [
    ((0.25, 0.4, 1.1e-4, -0.02), (0.7, 0.03)),
    ((-0.3, -1.2, -2.0e-4, 0.05), (-1.5, -0.2)),
])
def test_plant_rhs_term_by_term(p, x, u):
    got = pl.rhs(0.0, x, u, p.derived())
    want = rhs_ind(p, x, u)
    for i in range(4):
        assert got[i] == pytest.approx(want[i], rel=1e-11, abs=1e-12), pl.STATE_NAMES[i]


def test_plant_outputs_eqs_7_10_24_25():
    for p in (PP, PP2):
        c = p.derived()
        x = (0.35, -0.8, 1.3e-4, 0.03)
        y = pl.outputs(x, c)
        tau = lambda t: (x[2] + x[3] * t) / G_ind(p, x[0] + x[1] * t)     # tau(t) = Delta(t) / G(phi(t))
        assert (y.phi, y.phi_dot, y.delta) == (x[0], x[1], x[2])
        assert y.tau_sea == pytest.approx(x[2] / G_ind(p, x[0]), rel=1e-12)           # Eq. (24)
        assert y.tau_sea == pytest.approx(-p.k * x[2] * arm_ind(p, x[0]), rel=1e-12)  # Eq. (23)
        assert y.tau_sea_dot == pytest.approx(d1(tau, 0.0, 1e-4), rel=1e-8)           # Eq. (25)
        assert y.L_sea == pytest.approx(L_ind(p, x[0]), rel=1e-13)                    # Eq. (10)
        assert y.F_sea == pytest.approx(-p.k * x[2], rel=1e-15)                       # Eq. (7)


def test_plant_initial_state_from_x1_x2_z1_z2():
    phi, w, tau, tau_dot = 0.2, 0.6, 1.4, -3.0
    x = pl.initial_state(C, phi, w, tau, tau_dot)
    g, g1 = G_ind(PP, phi), d1(lambda v: G_ind(PP, v), phi)
    assert x[pl.PHI] == phi and x[pl.PHI_DOT] == w
    assert x[pl.DELTA] == pytest.approx(tau * g, rel=1e-12)                            # Eq. (24)
    assert x[pl.DELTA_DOT] == pytest.approx(tau_dot * g + tau * g1 * w, rel=1e-8)      # Eq. (25)


def _rk4_tableau(f, x, h):
    """Classical RK4 from its Butcher tableau."""
    A = ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0))
    b = (1 / 6, 1 / 3, 1 / 3, 1 / 6)
    ks = []
    for i in range(4):
        xi = [x[j] + h * sum(A[i][m] * ks[m][j] for m in range(i)) for j in range(4)]
        ks.append(f(xi))
    return [x[j] + h * sum(b[i] * ks[i][j] for i in range(4)) for j in range(4)]


def test_rk4_step_is_the_classical_tableau_and_advance_splits_evenly():
    c = C2
    x = [0.25, 0.4, 1.1e-4, -0.02]
    u = (0.7, 0.03)
    f = lambda xx: rhs_ind(PP2, xx, u)
    want = _rk4_tableau(f, x, 2e-3)
    got = pl.rk4_step(x, u, c, 0.0, 2e-3)
    for i in range(4):
        assert got[i] == pytest.approx(want[i], rel=1e-10, abs=1e-14), i
    # advance over 5 ms with at most 2 ms: three equal substeps of 5/3 ms
    y = list(x)
    for _ in range(3):
        y = _rk4_tableau(f, y, 5e-3 / 3)
    got = pl.advance(x, u, c, 0.0, 5e-3, 2e-3)
    for i in range(4):
        assert got[i] == pytest.approx(y[i], rel=1e-10, abs=1e-14), i


def test_substeps_round_up():
    assert [pl.substeps(s, 1e-3) for s in (1e-3, 1.0000000001e-3, 1.2e-3, 1.5e-3, 3e-3, 5e-4)] == [1, 1, 2, 2, 3, 1]


# ---------------------------------------------------------------- controller
GX = ((4000.0, 30.0), (30.0, 50.0))
GT = ((50.0, 4.0), (4.0, 60.0))
AM = ((-1.0, 2.0), (-3.0, -4.0))
BM = (0.5, 6.0)
CP = ControllerParams(gamma_x=GX, gamma_theta=GT, gamma_r=1500.0, k1=25.0, k2=12.0, Am=AM, Bm=BM,
                      Q=((3.0, 0.5), (0.5, 1.0)), derivative_mode="model",
                      Kx0=(0.3, -0.1), Kr0=0.4, Theta0=(0.8, 0.05), xm0=(0.1, 0.2))


def _P(cp):
    return ctl.solve_lyapunov(cp.Am, cp.Q)


def test_lyapunov_solve_general_Am_and_Q():
    A, Q = AM, ((3.0, 0.5), (0.5, 1.0))
    P = ctl.solve_lyapunov(A, Q)
    assert P[0][1] == P[1][0]
    for i in range(2):
        for j in range(2):
            res = sum(A[k][i] * P[k][j] + P[i][k] * A[k][j] for k in range(2)) + Q[i][j]
            assert abs(res) < 1e-12, (i, j, res)
    # hand solution for Am = [[0, 1], [-6, -4]], Q = diag(3, 1) (docs/model.md)
    P = ctl.solve_lyapunov(((0.0, 1.0), (-6.0, -4.0)), ((3.0, 0.0), (0.0, 1.0)))
    assert P == (pytest.approx((17 / 8, 1 / 4), rel=1e-14), pytest.approx((1 / 4, 3 / 16), rel=1e-14))


def test_constants_PB_Lambda_P():
    cc = ctl.constants(CP)
    P = _P(CP)
    assert cc.P == P
    assert cc.PB == (pytest.approx(P[0][1], rel=1e-15), pytest.approx(P[1][1], rel=1e-15))   # P B, B = [0, 1]
    assert cc.Lam == pytest.approx(1.0 / (2.0 * 0.0525 ** 2), rel=1e-14)                     # Lambda = 1/(m d3^2)
    given = ((2.0, 0.3), (0.3, 0.5))
    assert ctl.constants(CP.replace(P=given)).PB == (0.3, 0.5)


def _U_ind(cp, s, u, x2dot):
    """U_eq of Eqs. (34), (35), (39), (45), (54), (30)/(55), (58), from the paper, derivatives by hand."""
    p = cp.nominal
    P = _P(cp)
    PB0, PB1 = P[0][1], P[1][1]
    Lam = 1.0 / (p.m * p.d3 ** 2)
    r, rd, rdd, x1, x2, z1, z2 = u
    xm1, xm2, kx1, kx2, kr, t1, t2 = s[:7]
    (a11, a12), (a21, a22) = cp.Am
    xmd = (a11 * xm1 + a12 * xm2 + cp.Bm[0] * r, a21 * xm1 + a22 * xm2 + cp.Bm[1] * r)   # Eq. (34)
    e = (x1 - xm1, x2 - xm2)                                                             # Eq. (39)
    sig = PB0 * e[0] + PB1 * e[1]                                                        # e^T P B
    # time functions along the current flow, differentiated numerically (independent of the chain rule)
    J = p.m * p.d3 ** 2
    x2ddot = (-p.D * x2dot - p.m * p.g * p.d3 * math.cos(x1) * x2 + z2) / J
    X1 = lambda t: x1 + x2 * t + x2dot * t * t / 2 + x2ddot * t ** 3 / 6
    X2 = lambda t: x2 + x2dot * t + x2ddot * t * t / 2
    R = lambda t: r + rd * t + rdd * t * t / 2
    Z1 = lambda t: z1 + z2 * t
    Xm = lambda t: (xm1 + xmd[0] * t, xm2 + xmd[1] * t)
    Sig = lambda t: PB0 * (X1(t) - Xm(t)[0]) + PB1 * (X2(t) - Xm(t)[1])
    gx, gt, gr = cp.gamma_x, cp.gamma_theta, cp.gamma_r

    def gains(t):   # K(t) = K + int_0^t K' with K' of Eq. (45) along the flow (second order in t)
        def kdot(tt):
            a, b, rr, sg = X1(tt), X2(tt), R(tt), Sig(tt)
            return (-(gx[0][0] * a + gx[0][1] * b) * sg, -(gx[1][0] * a + gx[1][1] * b) * sg,
                    -gr * rr * sg, -(gt[0][0] * math.sin(a) + gt[0][1]) * sg,
                    -(gt[1][0] * math.sin(a) + gt[1][1]) * sg)
        k0, kh, k1_ = kdot(0.0), kdot(t / 2), kdot(t)
        return [g + t / 6 * (a + 4 * b + c) for g, a, b, c in zip((kx1, kx2, kr, t1, t2), k0, kh, k1_)]

    def v_x(t):                                                                          # Eq. (35)
        k = gains(t)
        return k[0] * X1(t) + k[1] * X2(t) + k[2] * R(t) + k[3] * math.sin(X1(t)) + k[4]

    def v_1(t):                                                                          # Eq. (54)
        return d1(v_x, t, 1e-4) - 2.0 * Sig(t) * Lam - cp.k1 * (Z1(t) - v_x(t))

    v1 = v_1(0.0)
    v1d = d1(v_1, 0.0, 1e-4)
    Gt = lambda t: G_ind(cp.nominal, X1(t))
    G0, Gd, Gdd = Gt(0.0), d1(Gt, 0.0), d2(Gt, 0.0)
    m_C = p.m_C if p.m_C is not None else p.m
    grav = p.m * p.g * p.d3 * math.sin(x1) / arm_ind(p, x1) / m_C                         # F_R / m_C
    zeta, w2 = p.zeta, p.k / m_C
    if cp.f2_mode == "eq30":
        f2 = (-z2 * (2 * Gd + zeta * G0) - z1 * (Gdd + w2 * G0 + zeta * Gd) - grav) / G0  # Eq. (30)
    else:
        f2 = (-2 * z2 * Gd - z1 * (Gdd + w2 * G0) - grav) / G0                           # Eq. (55)
    U = G0 * (-f2 + v1d - cp.k2 * (z2 - v1) - (z1 - v_x(0.0)))                            # Eq. (58)
    return dict(U=U, v_x=v_x(0.0), v_1=v1, f2=f2, sig=sig, xmd=xmd, e=e, v1d=v1d, vxd=d1(v_x, 0.0, 1e-4))


U_IN = [0.3, 0.5, -1.2, 0.25, 0.4, 0.3, 1.0]     # r, r', r'', x1, x2, z1, z2


@pytest.mark.parametrize("f2_mode", ("eq30", "eq55"))
def test_controller_evaluate_against_the_papers_equations(f2_mode):
    cp = CP.replace(f2_mode=f2_mode)
    cc = ctl.constants(cp)
    s = ctl.initial_state(cp)
    ev = ctl.evaluate(cc, s, U_IN, 1e-3)
    want = _U_ind(cp, s, U_IN, ev.x2dot)
    assert ev.x2dot == pytest.approx((-0.5 * 0.4 - 2 * 9.81 * 0.0525 * math.sin(0.25) + 0.3)
                                     / (2 * 0.0525 ** 2), rel=1e-13)             # Eq. (28), tau_D = 0
    assert ev.out.v_x == pytest.approx(want["v_x"], rel=1e-12)
    assert ev.v_x_dot == pytest.approx(want["vxd"], rel=1e-6)
    assert ev.out.v_1 == pytest.approx(want["v_1"], rel=1e-6)
    assert ev.f2 == pytest.approx(want["f2"], rel=1e-6)
    assert ev.v_1_dot == pytest.approx(want["v1d"], rel=1e-5)
    assert ev.out.U_eq == pytest.approx(want["U"], rel=1e-5)
    assert (ev.out.e1, ev.out.e2) == (pytest.approx(want["e"][0], rel=1e-15), pytest.approx(want["e"][1], rel=1e-15))
    assert (ev.out.xm1, ev.out.xm2) == (0.1, 0.2)
    assert (ev.out.Kx1, ev.out.Kx2, ev.out.Kr, ev.out.Theta1, ev.out.Theta2) == (0.3, -0.1, 0.4, 0.8, 0.05)


def test_f2_of_eq30_and_eq55_differ_by_the_zeta_terms():
    cc30, cc55 = ctl.constants(CP), ctl.constants(CP.replace(f2_mode="eq55"))
    s = ctl.initial_state(CP)
    x1, x2, z1, z2 = U_IN[3:]
    f30, f55 = ctl.evaluate(cc30, s, U_IN, 0.0).f2, ctl.evaluate(cc55, s, U_IN, 0.0).f2
    G0 = G_ind(PP, x1)
    Gd = d1(lambda v: G_ind(PP, v), x1) * x2
    assert f30 - f55 == pytest.approx(-C.zeta * (z2 * G0 + z1 * Gd) / G0, rel=1e-7)


def test_adaptive_laws_eq45_full_gain_matrices():
    cc = ctl.constants(CP)
    s = ctl.initial_state(CP)
    r, x1, x2 = U_IN[0], U_IN[3], U_IN[4]
    P = _P(CP)
    sig = P[0][1] * (x1 - 0.1) + P[1][1] * (x2 - 0.2)
    ev = ctl.evaluate(cc, s, U_IN, 1e-3)
    want = (-(GX[0][0] * x1 + GX[0][1] * x2) * sig, -(GX[1][0] * x1 + GX[1][1] * x2) * sig,
            -1500.0 * r * sig,
            -(GT[0][0] * math.sin(x1) + GT[0][1] * 1.0) * sig, -(GT[1][0] * math.sin(x1) + GT[1][1] * 1.0) * sig)
    assert ev.dstate[2:] == pytest.approx(want, rel=1e-13)
    xmd = (AM[0][0] * 0.1 + AM[0][1] * 0.2 + BM[0] * r, AM[1][0] * 0.1 + AM[1][1] * 0.2 + BM[1] * r)
    assert ev.dstate[:2] == pytest.approx(xmd, rel=1e-14)                        # Eq. (34)


def test_step_is_forward_euler_and_latch_remembers_the_sample():
    cc = ctl.constants(CP)
    s = ctl.initial_state(CP)
    h = 2e-3
    ev = ctl.evaluate(cc, s, U_IN, h)
    s1 = ctl.step(cc, s, U_IN, h)
    for i in range(7):
        assert s1[i] == pytest.approx(s[i] + h * ev.dstate[i], rel=1e-15), ctl.STATE_NAMES[i]
    assert s1[ctl.DT] == h
    assert s1[ctl.FILT_PENDING] == pytest.approx(ev.x2dot, rel=1e-15)
    assert s1[ctl.MEM_VALID] == 0.0
    s2 = ctl.latch(s1, U_IN)
    assert s2[ctl.MEM_X2] == U_IN[ctl.X2] and s2[ctl.MEM_VALID] == 1.0
    assert s2[ctl.FILT_X2DOT] == s1[ctl.FILT_PENDING]
    assert s2[:7] == s1[:7]
    # outputs() uses the last step as the sample interval of the difference
    cd = ctl.constants(CP.replace(derivative_mode="difference"))
    u2 = list(U_IN)
    u2[ctl.X2] = 0.43
    assert ctl.outputs(cd, s2, u2).U_eq == pytest.approx(ctl.evaluate(cd, s2, u2, h).out.U_eq, rel=1e-15)
    assert ctl.evaluate(cd, s2, u2, h).x2dot == pytest.approx((0.43 - 0.4) / h, rel=1e-12)


def test_initial_state_from_the_parameters():
    s = ctl.initial_state(CP)
    assert s[:7] == [0.1, 0.2, 0.3, -0.1, 0.4, 0.8, 0.05]
    assert s[7:] == [0.0] * 6 and len(s) == len(ctl.STATE_NAMES)   # memories, filter, dt, mem_r3


# ---------------------------------------------------------------- PID
PIDP = PidParams(Kp_angle=7.0, Ki_angle=30.0, Kd_angle=0.2, Kp_torque=1.5, Ki_torque=50.0, Kd_torque=0.004,
                 gravity_ff=0.8, tau_max=5.0, U_max=200.0, Am=AM, Bm=BM, xm0=(0.1, 0.2))


def test_pid_unsaturated_law_by_hand():
    pc = pid.constants(PIDP)
    s = [0.1, 0.2, 0.01, -0.002]
    r, rd, x1, x2, z1, z2 = 0.3, 0.5, 0.12, 0.15, 0.4, 1.0
    ev = pid.evaluate(pc, s, [r, rd, 0.0, x1, x2, z1, z2])
    tg = 2.0 * 9.81 * 0.0525 * math.sin(x1)
    e, ed = 0.1 - x1, 0.2 - x2                                  # track = reference_model: theta_d = xm
    tau_ref = 7.0 * e + 30.0 * 0.01 + 0.2 * ed + 0.8 * tg
    k_u = G_ind(PP, x1) * 20000.0 / 2.0
    U = k_u * ((tau_ref - tg) + 1.5 * (tau_ref - z1) + 50.0 * -0.002 - 0.004 * z2)
    assert abs(tau_ref) < 5.0 and abs(U) < 200.0
    assert ev.out.tau_ref == pytest.approx(tau_ref, rel=1e-12)
    assert ev.out.U_eq == pytest.approx(U, rel=1e-11)
    assert (ev.out.e1, ev.out.e2) == (pytest.approx(x1 - 0.1, rel=1e-14), pytest.approx(x2 - 0.2, rel=1e-14))
    assert (ev.out.I_angle, ev.out.I_torque) == (0.01, -0.002)
    xmd = (AM[0][0] * 0.1 + AM[0][1] * 0.2 + BM[0] * r, AM[1][0] * 0.1 + AM[1][1] * 0.2 + BM[1] * r)
    assert ev.dstate == pytest.approx((xmd[0], xmd[1], e, tau_ref - z1), rel=1e-14)
    s1 = pid.step(pc, s, [r, rd, 0.0, x1, x2, z1, z2], 1e-3)
    assert s1 == pytest.approx([s[i] + 1e-3 * ev.dstate[i] for i in range(4)], rel=1e-15)
    # track = reference: theta_d = r
    ev_r = pid.evaluate(pid.constants(PIDP.replace(track="reference")), s, [r, rd, 0.0, x1, x2, z1, z2])
    assert ev_r.out.tau_ref == pytest.approx(7.0 * (r - x1) + 0.3 + 0.2 * (rd - x2) + 0.8 * tg, rel=1e-12)


def test_pid_limits_and_conditional_integration():
    pc = pid.constants(PIDP)
    s = [0.0, 0.0, 0.0, 0.0]
    # far below the target: tau_ref saturates at +tau_max and the angle integrator holds
    ev = pid.evaluate(pc, s, [0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
    assert ev.out.tau_ref == 5.0
    assert ev.dstate[2] == 0.0
    # above it: saturates at -tau_max, the integrator still holds (error and output same sign)
    ev = pid.evaluate(pc, s, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    assert ev.out.tau_ref == -5.0 and ev.dstate[2] == 0.0
    # saturated but the error points back: it integrates
    ev = pid.evaluate(pc, [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
    assert ev.out.tau_ref == 5.0 and ev.dstate[2] == pytest.approx(-0.05, rel=1e-14)
    # U limited to +-U_max; the torque integrator holds when pushing further
    ev = pid.evaluate(pc, s, [0.0, 0.0, 0.0, 0.0, 0.0, 400.0, 0.0])
    assert abs(ev.out.U_eq) == 200.0
    assert ev.dstate[3] == 0.0
    ev = pid.evaluate(pc, s, [0.0, 0.0, 0.0, 0.0, 0.0, -400.0, 0.0])
    assert abs(ev.out.U_eq) == 200.0 and ev.dstate[3] == 0.0
    assert pid.latch(s, [1] * 7) == s and pid.initial_state(PIDP) == [0.1, 0.2, 0.0, 0.0]


# ---------------------------------------------------------------- reference
def test_fourier_each_harmonic_by_hand():
    a, b = (1.5, -2.0, 0.7, 0.3), (0.4, 1.1, -0.9, 0.25)
    p = ReferenceParams(period=0.8, scale=1.2, offset=0.05, c0=3.0, a=a, b=b)
    for t in (0.0, 0.13, 0.41, 0.77):
        th = 3.0 + sum(a[n - 1] * math.cos(2 * math.pi * n * t / 0.8) + b[n - 1] * math.sin(2 * math.pi * n * t / 0.8)
                       for n in (1, 2, 3, 4))
        f = lambda tt: 0.05 + 1.2 * math.radians(
            3.0 + sum(a[n - 1] * math.cos(2 * math.pi * n * tt / 0.8) + b[n - 1] * math.sin(2 * math.pi * n * tt / 0.8)
                      for n in (1, 2, 3, 4)))
        r, rd, rdd = fourier(p, t)
        assert r == pytest.approx(0.05 + 1.2 * math.radians(th), rel=1e-13)
        assert rd == pytest.approx(d1(f, t, 1e-4), rel=1e-8, abs=1e-10)
        assert rdd == pytest.approx(d2(f, t, 1e-3), rel=1e-6, abs=1e-8)


def test_natural_spline_three_and_four_knots_by_hand():
    # three knots: M1 = 6 ((y2-y1)/h1 - (y1-y0)/h0) / (2 (h0+h1)), M0 = M2 = 0
    t, y = (0.0, 0.5, 1.5), (1.0, 2.0, 0.5)
    h0, h1 = 0.5, 1.0
    M1 = 6 * ((0.5 - 2.0) / h1 - (2.0 - 1.0) / h0) / (2 * (h0 + h1))
    tb = Table(t, y)
    for tt in (0.2, 0.9, 1.3):
        i = 0 if tt < 0.5 else 1
        hh = (h0, h1)[i]
        A, B = (t[i + 1] - tt) / hh, (tt - t[i]) / hh
        Mi, Mj = (0.0, M1) if i == 0 else (M1, 0.0)
        val = A * y[i] + B * y[i + 1] + ((A ** 3 - A) * Mi + (B ** 3 - B) * Mj) * hh * hh / 6
        slope = (y[i + 1] - y[i]) / hh - (3 * A * A - 1) / 6 * hh * Mi + (3 * B * B - 1) / 6 * hh * Mj
        curv = A * Mi + B * Mj
        assert tb(tt) == (pytest.approx(val, rel=1e-13), pytest.approx(slope, rel=1e-12),
                          pytest.approx(curv, rel=1e-12, abs=1e-14))
    # four unequal knots: the 2x2 system of the interior second derivatives, by Cramer's rule
    t, y = (0.0, 0.3, 1.0, 1.4), (0.0, 0.6, 0.1, 0.9)
    h = [t[i + 1] - t[i] for i in range(3)]
    s = [(y[i + 1] - y[i]) / h[i] for i in range(3)]
    a11, a12, a21, a22 = 2 * (h[0] + h[1]), h[1], h[1], 2 * (h[1] + h[2])
    r1, r2 = 6 * (s[1] - s[0]), 6 * (s[2] - s[1])
    det = a11 * a22 - a12 * a21
    M = (0.0, (r1 * a22 - a12 * r2) / det, (a11 * r2 - a21 * r1) / det, 0.0)
    tb = Table(t, y, extrapolation="hold")   # held beyond the ends (checked last)
    for k in range(4):
        assert tb.m[k] == pytest.approx(M[k], rel=1e-12, abs=1e-14)
        assert tb(t[k] + 1e-12 if k < 3 else t[k])[0] == pytest.approx(y[k], abs=1e-9)
    assert tb(0.65)[2] == pytest.approx(0.5 * M[1] + 0.5 * M[2], rel=1e-12)
    assert tb(-1.0) == (0.0, 0.0, 0.0) and tb(2.0) == (0.9, 0.0, 0.0)


# ---------------------------------------------------------------- params
def test_derived_constants_by_hand_for_other_lengths():
    p = PlantParams(m=1.7, k=15000.0, d1=0.03, d2=0.05, d3=0.06, d4=0.04, d5=0.11)
    c = p.derived()
    assert c.d6 == pytest.approx(math.sqrt(0.03 ** 2 + 0.11 ** 2), rel=1e-15)
    assert c.d7 == pytest.approx(math.sqrt(0.04 ** 2 + 0.11 ** 2), rel=1e-15)
    assert c.alpha == pytest.approx(math.atan(0.03 / 0.11), rel=1e-15)
    assert c.sigma == pytest.approx(math.atan(0.11 / 0.04), rel=1e-15)
    assert c.J == pytest.approx(1.7 * 0.06 ** 2, rel=1e-15)
    assert c.omega2 == pytest.approx(15000.0 / 1.7, rel=1e-15)
    assert c.m_C == 1.7
    assert c.L0 == pytest.approx(L_ind(p, 0.0), rel=1e-13)
    assert (c.m, c.D, c.k, c.d3, c.d4, c.d5, c.zeta, c.g) == (1.7, 0.5, 15000.0, 0.06, 0.04, 0.11, 47.535, 9.81)
