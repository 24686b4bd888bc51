import math

import pytest

from legsea_core import geometry as geo
from legsea_core import plant as pl
from legsea_core.params import PlantParams


def test_sea_is_a_damped_linear_oscillator_without_gravity():
    # g = 0: F_R = 0 and Eq. (22) is Delta'' + zeta Delta' + omega^2 Delta = U, whatever phi does
    p = PlantParams(g=0.0)
    c = p.derived()
    U = 0.05
    x = [0.1, 0.0, 0.0, 0.0]
    w0, z = math.sqrt(c.omega2), c.zeta / (2 * math.sqrt(c.omega2))
    wd = w0 * math.sqrt(1 - z * z)
    dss = U / c.omega2
    t = 0.0
    for _ in range(200):
        x = pl.advance(x, (U, 0.0), c, t, 1e-3, 1e-4)
        t += 1e-3
    exact = dss - dss * math.exp(-z * w0 * t) * (math.cos(wd * t) + z / math.sqrt(1 - z * z) * math.sin(wd * t))
    assert x[pl.DELTA] == pytest.approx(exact, rel=1e-8)


def test_link_alone_decays_with_damping():
    # g = 0 and Delta = 0: phi'' = -D/J phi', so phi' = phi'_0 exp(-D t / J)
    c = PlantParams(g=0.0).derived()
    x = [0.0, 1.0, 0.0, 0.0]
    x = pl.advance(x, (0.0, 0.0), c, 0.0, 0.02, 1e-4)
    assert x[pl.PHI_DOT] == pytest.approx(math.exp(-c.D / c.J * 0.02), rel=1e-9)
    assert x[pl.PHI] == pytest.approx(c.J / c.D * (1 - math.exp(-c.D / c.J * 0.02)), rel=1e-9)


def test_static_equilibrium_holds_with_zero_input():
    # spring torque balancing gravity (Eq. 28) gives F_R/m_C = -omega^2 Delta (Eqs. 9, 22, 24)
    c = PlantParams().derived()
    for phi in (-0.3, 0.0, 0.2, 0.6):
        tau = c.m * c.g * c.d3 * math.sin(phi)
        x = [phi, 0.0, tau * geo.G(c, phi), 0.0]
        d = pl.rhs(0.0, x, (0.0, 0.0), c)
        assert max(abs(v) for v in d) < 1e-10


def test_disturbance_enters_the_link_equation():
    c = PlantParams().derived()
    x = [0.0, 0.0, 0.0, 0.0]
    assert pl.rhs(0.0, x, (0.0, 0.011025), c)[pl.PHI_DOT] == pytest.approx(0.011025 / c.J, rel=1e-12)


def test_rk4_converges_at_fourth_order():
    c = PlantParams().derived()
    x0 = pl.initial_state(c, 0.2, 0.0, 0.5, 0.0)
    ref = pl.advance(x0, (0.3, 0.0), c, 0.0, 0.1, 2.5e-5)
    errs = [abs(pl.advance(x0, (0.3, 0.0), c, 0.0, 0.1, h)[pl.PHI] - ref[pl.PHI]) for h in (2e-3, 1e-3, 5e-4)]
    assert errs[0] / errs[1] == pytest.approx(16, rel=0.25)
    assert errs[1] / errs[2] == pytest.approx(16, rel=0.25)


def test_any_communication_step_is_split_into_substeps():
    assert pl.substeps(1e-3, 1e-3) == 1
    assert pl.substeps(1e-2, 1e-3) == 10
    assert pl.substeps(2.5e-3, 1e-3) == 3
    assert pl.substeps(1e-4, 1e-3) == 1


def test_outputs_and_initial_state_are_inverse():
    c = PlantParams().derived()
    x = pl.initial_state(c, 0.3, -0.7, 1.2, 4.0)
    y = pl.outputs(x, c)
    assert (y.phi, y.phi_dot) == (0.3, -0.7)
    assert y.tau_sea == pytest.approx(1.2, rel=1e-14)
    assert y.tau_sea_dot == pytest.approx(4.0, rel=1e-12)
    assert y.F_sea == pytest.approx(-c.k * x[pl.DELTA], rel=1e-12)
    assert y.L_sea == pytest.approx(geo.L_sea(c, 0.3), rel=1e-12)


def test_a_damping_too_large_for_the_substep_names_the_parameter_and_the_bound():
    """--set plant.D=1e308 used to end in a bare 'math domain error' (math.sin of an infinite
    angle): the step now says which parameter makes the dynamics too fast and what substep
    they would need (RK4 is stable for |lambda h| < 2.785)."""
    from legsea_core.errors import ParameterError
    c = PlantParams(D=1e308).derived()
    with pytest.raises(ParameterError, match=r"damping D/J = inf 1/s \(D = 1e\+308, J = m d3\^2 = 0\.00551 kg m\^2\)"):
        pl.advance([0.2, 0.0, 0.0, 0.0], (0.0, 0.0), c, 0.0, 1e-3, 1e-3)
    c = PlantParams(D=40.0).derived()          # stiff: D/J = 7260 1/s, unstable at 1 ms, finite for a while
    with pytest.raises(ParameterError, match=r"need a substep below about 0\.000384 s; max_internal_step is 0\.001 s"):
        x = [0.2, 1.0, 0.0, 0.0]
        for k in range(2000):
            x = pl.advance(x, (0.0, 0.0), c, k * 1e-3, 1e-3, 1e-3)
