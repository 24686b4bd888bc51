import math

import pytest

from legsea_core import ParameterError
from legsea_core.params import ControllerParams, PlantParams, ReferenceParams


def test_table_I_defaults_and_guide_geometry():
    p = PlantParams()
    assert (p.m, p.D, p.k) == (2.0, 0.5, 20000.0)
    assert (p.d1, p.d2, p.d3, p.d4, p.d5) == (0.028, 0.0525, 0.0525, 0.035, 0.118)
    c = p.derived()
    # values quoted in the GUIDE's reconstruction (docs/model.md)
    assert c.d6 == pytest.approx(math.sqrt(0.028 ** 2 + 0.105 ** 2), rel=1e-15)
    assert c.d6 == pytest.approx(0.10867, abs=5e-6)
    assert c.d7 == pytest.approx(0.12308, abs=5e-6)
    assert c.alpha == pytest.approx(0.2606, abs=5e-5)
    assert c.sigma == pytest.approx(1.2824, abs=1e-4)  # GUIDE truncates 1.28245
    assert c.L0 == pytest.approx(0.0643, abs=5e-5)
    assert c.m_C == 2.0 and c.omega2 == pytest.approx(10000.0, rel=1e-12)
    assert c.J == pytest.approx(2.0 * 0.0525 ** 2, rel=1e-12)


def test_derived_geometry_can_be_overridden():
    c = PlantParams(d6=0.11, d7=0.125, alpha=0.25, sigma=1.3, m_C=1.5).derived()
    assert (c.d6, c.d7, c.alpha, c.sigma, c.m_C) == (0.11, 0.125, 0.25, 1.3, 1.5)
    assert c.omega2 == pytest.approx(20000.0 / 1.5, rel=1e-12)


@pytest.mark.parametrize("name, value, text", [
    ("m", -1.0, "`m` must be positive, got -1.0"),
    ("k", 0.0, "`k` must be positive"),
    ("d3", float("nan"), "`d3` must be finite"),
    ("D", -0.1, "`D` must be non-negative"),
    ("m", "2", "`m` must be a number"),
])
def test_invalid_plant_values_name_the_parameter(name, value, text):
    with pytest.raises(ParameterError, match=text.replace("(", r"\(").replace(")", r"\)")):
        PlantParams(**{name: value})


def test_misspelled_parameter_is_an_error():
    with pytest.raises(ParameterError, match="unknown PlantParams parameter.*'mass'"):
        PlantParams.from_mapping({"mass": 2.0})
    with pytest.raises(ParameterError, match="'dampning'"):
        PlantParams().replace(dampning=1.0)
    assert PlantParams().replace(D=0.8).D == 0.8


def test_controller_validation():
    with pytest.raises(ParameterError, match="`Am` must be Hurwitz"):
        ControllerParams(Am=((0.0, 1.0), (6.0, -4.0)))          # det < 0
    with pytest.raises(ParameterError, match="`Am` must be Hurwitz"):
        ControllerParams(Am=((1.0, 1.0), (-6.0, 2.0)))          # det > 0 but trace > 0
    with pytest.raises(ParameterError, match="`Am` must be Hurwitz"):
        ControllerParams(Am=((0.0, 1.0), (-6.0, 0.0)))          # trace 0: marginal
    assert ControllerParams(Am=((-1.0, 2.0), (-3.0, -4.0))).Am == ((-1.0, 2.0), (-3.0, -4.0))
    with pytest.raises(ParameterError, match="`Q` must be positive definite"):
        ControllerParams(Q=((-1.0, 0.0), (0.0, 1.0)))
    with pytest.raises(ParameterError, match="`Q` must be positive definite"):
        ControllerParams(Q=((3.0, 1.75), (1.75, 1.0)))
    with pytest.raises(ParameterError, match="`f2_mode`"):
        ControllerParams(f2_mode="eq31")
    with pytest.raises(ParameterError, match="`derivative_mode`"):
        ControllerParams(derivative_mode="spline")
    with pytest.raises(ParameterError, match="`gamma_x` must be symmetric"):
        ControllerParams(gamma_x=((1.0, 2.0), (0.0, 1.0)))


def test_reference_validation():
    with pytest.raises(ParameterError, match="`period` must be positive"):
        ReferenceParams(period=0.0)
    with pytest.raises(ParameterError, match="same length"):
        ReferenceParams(a=(1.0,), b=(1.0, 2.0))


@pytest.mark.parametrize("cls, kw, text", [
    (PlantParams, dict(zeta=-1.0), "`zeta` must be non-negative"),
    (PlantParams, dict(g=-9.81), "`g` must be non-negative"),
    (PlantParams, dict(d6=0.0), "`d6` must be positive"),
    (PlantParams, dict(m_C=-1.0), "`m_C` must be positive"),
    (PlantParams, dict(alpha=float("inf")), "`alpha` must be finite"),
    (PlantParams, dict(alpha=0.25, sigma=0.25 + math.pi / 2), "degenerate SEA at phi=0"),
    (ControllerParams, dict(gamma_r=0.0), "`gamma_r` must be positive"),
    (ControllerParams, dict(k1=-1.0), "`k1` must be positive"),
    (ControllerParams, dict(k2=0.0), "`k2` must be positive"),
    (ControllerParams, dict(derivative_tau=0.0), "`derivative_tau` must be positive"),
    (ControllerParams, dict(Bm=(1.0,)), "`Bm` must be a 2-vector"),
    (ControllerParams, dict(Q=((1.0, 0.0),)), "`Q` must be a 2x2 matrix"),
    (ControllerParams, dict(Q=((1.0, 0.0), (0.0, "x"))), r"`Q\[1\]\[1\]` must be a number"),
    (ControllerParams, dict(P=((1.0, 2.0), (2.0, 1.0))), "`P` must be positive definite"),
    (ControllerParams, dict(gamma_theta=((1.0, 0.0), (0.0, -1.0))), "`gamma_theta` must be positive definite"),
    (ControllerParams, dict(nominal="plant"), "`nominal` must be a PlantParams"),
    (ReferenceParams, dict(scale=float("nan")), "`scale` must be finite"),
    (ReferenceParams, dict(a=(1.0, "x"), b=(1.0, 2.0)), r"`a\[1\]` must be a number"),
])
def test_each_check_names_its_parameter(cls, kw, text):
    with pytest.raises(ParameterError, match=text):
        cls(**kw)


def test_accepted_edge_values_and_metadata():
    assert PlantParams(D=0.0, g=0.0, zeta=0.0).derived().D == 0.0
    assert PlantParams(alpha=-0.1, sigma=1.25).derived().alpha == -0.1
    assert PlantParams.meta("k") == {"unit": "N/m", "description": "SEA spring stiffness k (Table I)"}
    with pytest.raises(ParameterError, match="unknown PlantParams parameter 'kk'"):
        PlantParams.meta("kk")
    assert PlantParams.from_mapping({"m": 3.0}).m == 3.0
    assert ControllerParams(gamma_r=1).gamma_r == 1.0 and isinstance(ControllerParams(gamma_r=1).gamma_r, float)
