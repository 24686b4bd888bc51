import math

import pytest
from hypothesis import given, settings, strategies as st

from legsea_core import geometry as geo
from legsea_core.params import PlantParams

C = PlantParams().derived()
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
    # law of sines, Eq. (3)
    # Eq. (2) and Eq. (4) give the same lever arm: d6 sin(gamma) = d6 d7 sin(delta) / L
    assert C.d6 * geo.sin_gamma(C, phi) == pytest.approx(geo.lever(C, phi), rel=1e-14)
    assert geo.lever(C, phi) == pytest.approx(C.d6 * C.d7 * math.sin(geo.delta(C, phi)) / L, rel=1e-14)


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
    phi, w, a = 0.3, 1.7, -4.0
    g0, g1, g2 = geo.G_derivatives(C, phi)
    assert geo.G_time_derivatives(C, phi, w, a) == (g0, g1 * w, g2 * w * w + g1 * a)


def test_tau_and_delta_relation_eq23_eq24():
    # tau_SEA = -k Delta d6 d7 sin(delta) / L  <=>  Delta = tau G
    phi, tau = 0.4, 1.3
    delta_ = tau * geo.G(C, phi)
    assert -C.k * delta_ * geo.lever(C, phi) == pytest.approx(tau, rel=1e-14)


def test_gravity_term_equals_eq27_form_when_mC_is_m():
    phi = 0.5
    assert geo.gravity_force_term(C, phi) == pytest.approx(
        C.g * C.d3 * math.sin(phi) / (C.d6 * geo.sin_gamma(C, phi)), rel=1e-14)


def test_lever_arm_vanishes_at_the_singular_angle():
    phi_s = C.sigma - C.alpha - math.pi / 2
    assert phi_s == pytest.approx(-0.549, abs=1e-3)
    assert abs(geo.lever(C, phi_s)) < 1e-15
    assert geo.singular_angle(C) == pytest.approx(phi_s)
