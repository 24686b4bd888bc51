import math

import pytest
from hypothesis import given, settings, strategies as st

from legsea_core import geometry as geo
from legsea_core.params import PlantParams

P = PlantParams()
C = P.derived()


def _coordinates(phi):
    """C (on the link) and B (fixed) with E at the origin, from d1..d5 only (docs/model.md)."""
    cx0, cy0 = -P.d1, P.d2 + P.d3
    c, s = math.cos(phi), math.sin(phi)
    return (c * cx0 - s * cy0, s * cx0 + c * cy0), (P.d4, P.d5)


def _arm(phi):
    """Moment arm about E of a force along CB: |EC x CB| / |CB|, signed."""
    (cx, cy), (bx, by) = _coordinates(phi)
    return -(cx * by - cy * bx) / math.hypot(bx - cx, by - cy)
# working range: the lever arm d6 d7 sin(delta)/L vanishes at phi = sigma - alpha - pi/2 = -0.549 rad
phis = st.floats(min_value=-0.4, max_value=1.2)


def test_length_at_zero_by_hand():
    # Eq. (10) at phi = 0, beta = alpha, written out with Table I numbers
    d4, d5 = 0.035, 0.118
    d6 = math.hypot(0.028, 0.105)
    a = math.atan2(0.028, 0.105)
    by_hand = math.sqrt(d4 ** 2 + d5 ** 2 + d6 ** 2 + 2 * d6 * (d4 * math.sin(a) - d5 * math.cos(a)))
    assert geo.L_sea(C, 0.0) == pytest.approx(by_hand, rel=1e-15)
    assert geo.delta(C, 0.0) == pytest.approx(a + math.pi / 2 - math.atan2(d5, d4), rel=1e-15)


@given(phis)
def test_eq10_is_the_law_of_cosines_in_triangle_CEB(phi):
    # with d7 = |EB| and sigma from d4, d5, angle CEB is delta(phi) (docs/model.md)
    L = geo.L_sea(C, phi)
    assert L * L == pytest.approx(C.d6 ** 2 + C.d7 ** 2 - 2 * C.d6 * C.d7 * math.cos(geo.delta(C, phi)),
                                  rel=1e-12)
    # the lever arm of Eq. (4) is the moment arm of the coordinates, and Eq. (2), d6 sin(gamma)
    # with the law of sines of Eq. (3), is the same arm
    assert geo.lever(C, phi) == pytest.approx(_arm(phi), rel=1e-11)
    assert C.d6 * geo.sin_gamma(C, phi) == pytest.approx(_arm(phi), rel=1e-11)


@given(phis)
@settings(max_examples=50)
def test_G_derivatives_match_finite_differences(phi):
    g0, g1, g2 = geo.G_derivatives(C, phi)
    assert g0 == pytest.approx(geo.G(C, phi), rel=1e-13)
    h = 1e-5
    fd1 = (geo.G(C, phi + h) - geo.G(C, phi - h)) / (2 * h)
    fd2 = (geo.G(C, phi + h) - 2 * geo.G(C, phi) + geo.G(C, phi - h)) / (h * h)
    assert g1 == pytest.approx(fd1, rel=1e-7, abs=1e-12)
    assert g2 == pytest.approx(fd2, rel=1e-4, abs=1e-9)
    L, L1, L2 = geo.L_sea_derivatives(C, phi)
    assert L1 == pytest.approx((geo.L_sea(C, phi + h) - geo.L_sea(C, phi - h)) / (2 * h), rel=1e-7)


def test_G_time_derivatives_chain_rule():
    # against differences in time of G along phi(t) = phi + w t + a t^2 / 2
    phi, w, a = 0.3, 1.7, -4.0
    g = lambda t: geo.G(C, phi + w * t + 0.5 * a * t * t)
    h = 1e-4
    g0, gd, gdd = geo.G_time_derivatives(C, phi, w, a)
    assert g0 == pytest.approx(geo.G(C, phi), rel=1e-15)
    assert gd == pytest.approx((g(h) - g(-h)) / (2 * h), rel=1e-7)
    assert gdd == pytest.approx((g(h) - 2 * g(0.0) + g(-h)) / (h * h), rel=1e-4)


def test_tau_and_delta_relation_eq23_eq24():
    # Delta = tau G (Eq. 24) is the deflection whose spring force -k Delta, acting along CB at
    # the moment arm of the coordinates, gives the torque tau (Eq. 23)
    for phi, tau in ((0.4, 1.3), (-0.2, -0.7)):
        delta_ = tau * geo.G(C, phi)
        assert -C.k * delta_ * _arm(phi) == pytest.approx(tau, rel=1e-11)


def test_gravity_term_equals_eq27_form_when_mC_is_m():
    # F_R / m_C: the gravity torque m g d3 sin(phi) over the SEA's moment arm, per unit m_C;
    # with m_C = m, Eq. (27)'s g d3 sin(phi) / (d6 sin gamma) with sin(gamma) = arm / d6
    for phi in (0.5, -0.3):
        expect = C.g * C.d3 * math.sin(phi) / _arm(phi)
        assert geo.gravity_force_term(C, phi) == pytest.approx(expect, rel=1e-11)
        assert geo.gravity_force_term(C, phi) == pytest.approx(
            C.g * C.d3 * math.sin(phi) / (C.d6 * (_arm(phi) / C.d6)), rel=1e-11)


def test_lever_arm_vanishes_at_the_singular_angle():
    phi_s = C.sigma - C.alpha - math.pi / 2
    assert phi_s == pytest.approx(-0.549, abs=1e-3)
    assert abs(geo.lever(C, phi_s)) < 1e-15
    assert geo.singular_angle(C) == pytest.approx(phi_s, rel=1e-12)
