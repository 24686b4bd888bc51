"""Parameters of the plant, the controller and the gait reference.

Frozen dataclasses with units and validation. Defaults are Table I and
Section 4 of the paper; the reconstructed geometry (d6, d7, alpha, sigma),
the pseudo-mass m_C and the Lyapunov matrix P follow docs/model.md.

Construct with keyword arguments or ``from_mapping`` (which rejects unknown
names); ``replace`` returns a validated copy. Every check raises
:class:`ParameterError` naming the parameter and the constraint.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping, Optional, Tuple

from .errors import ParameterError
from .lyapunov import solve_lyapunov

Matrix2 = Tuple[Tuple[float, float], Tuple[float, float]]
Vector2 = Tuple[float, float]

# metadata keys used by the FMU adapters to publish units and descriptions
UNIT = "unit"
DESC = "description"


def _meta(unit, description: str, **extra) -> dict:
    """Field metadata read by the component declarations (legsea_core.component.flatten).

    ``unit`` (a str, or a tuple with one unit per vector element) and ``description``;
    optional ``variability`` ("tunable" default, or "fixed"), ``derived`` (for a field
    whose default None means "derived": what it is derived as), ``shape`` (of a derived
    matrix), ``symmetric``, ``sep`` (vector element separator) and ``prefix`` (of a
    nested group's descriptions).
    """
    return {UNIT: unit, DESC: description, **extra}


def _check_number(name: str, value, *, positive=False, nonnegative=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"`{name}` must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"`{name}` must be finite, got {value!r}")
    if positive and not value > 0.0:
        raise ParameterError(f"`{name}` must be positive, got {value!r}")
    if nonnegative and value < 0.0:
        raise ParameterError(f"`{name}` must be non-negative, got {value!r}")
    return value


def _check_matrix(name: str, value) -> Matrix2:
    try:
        rows = tuple(tuple(row) for row in value)
    except TypeError:
        raise ParameterError(f"`{name}` must be a 2x2 matrix, got {value!r}") from None
    if len(rows) != 2 or any(len(r) != 2 for r in rows):
        raise ParameterError(f"`{name}` must be a 2x2 matrix, got {value!r}")
    return tuple(tuple(_check_number(f"{name}[{i}][{j}]", rows[i][j]) for j in range(2))
                 for i in range(2))


def _check_vector(name: str, value) -> Vector2:
    try:
        items = tuple(value)
    except TypeError:
        raise ParameterError(f"`{name}` must be a 2-vector, got {value!r}") from None
    if len(items) != 2:
        raise ParameterError(f"`{name}` must be a 2-vector, got {value!r}")
    return tuple(_check_number(f"{name}[{i}]", v) for i, v in enumerate(items))


def _check_spd(name: str, m: Matrix2) -> None:
    """Symmetric positive definite 2x2 (Sylvester's criterion)."""
    if abs(m[0][1] - m[1][0]) > 1e-12 * max(1.0, abs(m[0][1])):
        raise ParameterError(f"`{name}` must be symmetric, got {m!r}")
    if not (m[0][0] > 0.0 and m[0][0] * m[1][1] - m[0][1] * m[1][0] > 0.0):
        raise ParameterError(f"`{name}` must be positive definite, got {m!r}")


class _Validated:
    """Mixin: construction from a mapping and validated ``replace``."""

    @classmethod
    def field_names(cls) -> Tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]):
        unknown = sorted(set(values) - set(cls.field_names()))
        if unknown:
            raise ParameterError(
                f"unknown {cls.__name__} parameter(s) {', '.join(map(repr, unknown))}; "
                f"known: {', '.join(cls.field_names())}")
        return cls(**values)

    def replace(self, **changes):
        """A validated copy with ``changes``; an unknown name is an error."""
        unknown = sorted(set(changes) - set(self.field_names()))
        if unknown:
            raise ParameterError(
                f"unknown {type(self).__name__} parameter(s) {', '.join(map(repr, unknown))}; "
                f"known: {', '.join(self.field_names())}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def meta(cls, name: str) -> dict:
        for f in dataclasses.fields(cls):
            if f.name == name:
                return dict(f.metadata)
        raise ParameterError(f"unknown {cls.__name__} parameter {name!r}")


@dataclass(frozen=True)
class PlantParams(_Validated):
    """Leg + SEA physical and geometric parameters (Table I, Eqs. (1)-(32)).

    ``d6``, ``d7``, ``alpha``, ``sigma`` and ``m_C`` are ``None`` by default,
    meaning *derived* (docs/model.md, "Geometry" and "Pseudo-mass"):
    d6 = sqrt(d1^2 + (d2+d3)^2), d7 = sqrt(d4^2 + d5^2),
    alpha = atan2(d1, d2+d3), sigma = atan2(d5, d4), m_C = m.
    Read the resolved values from :meth:`derived`.
    """
    m: float = field(default=2.0, metadata=_meta("kg", "lumped link mass m (Table I)"))
    D: float = field(default=0.5, metadata=_meta("N.m.s/rad", "joint viscous damping D (Table I)"))
    k: float = field(default=20000.0, metadata=_meta("N/m", "SEA spring stiffness k (Table I)"))
    d1: float = field(default=0.0280, metadata=_meta("m", "CD = d1 (Table I)"))
    d2: float = field(default=0.0525, metadata=_meta("m", "DF = d2 (Table I)"))
    d3: float = field(default=0.0525, metadata=_meta("m", "FE = d3, lever of m (Table I)"))
    d4: float = field(default=0.0350, metadata=_meta("m", "EA = d4 (Table I)"))
    d5: float = field(default=0.1180, metadata=_meta("m", "AB = d5 (Table I)"))
    zeta: float = field(default=47.535, metadata=_meta("1/s", "SEA velocity coefficient zeta (Eqs. 20-22)"))
    g: float = field(default=9.81, metadata=_meta("m/s2", "gravitational acceleration g"))
    m_C: Optional[float] = field(default=None, metadata=_meta("kg", "SEA pseudo-mass m_C (Eq. 6)", derived="m"))
    d6: Optional[float] = field(default=None, metadata=_meta("m", "CE = d6", derived="sqrt(d1^2+(d2+d3)^2)"))
    d7: Optional[float] = field(default=None, metadata=_meta("m", "EB = d7", derived="sqrt(d4^2+d5^2)"))
    alpha: Optional[float] = field(default=None, metadata=_meta("rad", "fixed angle alpha", derived="atan2(d1, d2+d3)"))
    sigma: Optional[float] = field(default=None, metadata=_meta("rad", "fixed angle sigma", derived="atan2(d5, d4)"))

    def __post_init__(self):
        for name in ("m", "D", "k", "d1", "d2", "d3", "d4", "d5", "g"):
            object.__setattr__(self, name, _check_number(name, getattr(self, name),
                                                         positive=name not in ("D", "g"),
                                                         nonnegative=True))
        object.__setattr__(self, "zeta", _check_number("zeta", self.zeta, nonnegative=True))
        for name in ("m_C", "d6", "d7"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _check_number(name, v, positive=True))
        for name in ("alpha", "sigma"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _check_number(name, v))
        d = self.derived()
        # the SEA must have a length and a lever arm at phi = 0 (Eqs. 3, 10)
        if not d.L0 > 0.0 or abs(math.sin(d.alpha + 0.5 * math.pi - d.sigma)) < 1e-9:
            raise ParameterError(
                f"geometry (d1..d7, alpha, sigma) gives a degenerate SEA at phi=0 "
                f"(L_SEA={d.L0!r}); check the lengths")

    def derived(self) -> "PlantConstants":
        """Resolved constants used by the right-hand side (all floats)."""
        d6 = self.d6 if self.d6 is not None else math.hypot(self.d1, self.d2 + self.d3)
        d7 = self.d7 if self.d7 is not None else math.hypot(self.d4, self.d5)
        alpha = self.alpha if self.alpha is not None else math.atan2(self.d1, self.d2 + self.d3)
        sigma = self.sigma if self.sigma is not None else math.atan2(self.d5, self.d4)
        m_C = self.m_C if self.m_C is not None else self.m
        L0sq = self.d4 ** 2 + self.d5 ** 2 + d6 ** 2 + 2.0 * d6 * (
            self.d4 * math.sin(alpha) - self.d5 * math.cos(alpha))
        return PlantConstants(
            m=self.m, D=self.D, k=self.k, d3=self.d3, d4=self.d4, d5=self.d5,
            d6=d6, d7=d7, alpha=alpha, sigma=sigma, m_C=m_C, zeta=self.zeta, g=self.g,
            J=self.m * self.d3 ** 2, omega2=self.k / m_C,
            L0=math.sqrt(L0sq) if L0sq > 0.0 else 0.0)


@dataclass(frozen=True)
class PlantConstants:
    """Flat, resolved plant constants (fast attribute access in the RHS).

    ``J = m d3^2`` is the link inertia of Eq. (1); ``omega2 = k / m_C`` the
    squared SEA natural frequency of Eqs. (21)-(22) (docs/model.md).
    """
    m: float
    D: float
    k: float
    d3: float
    d4: float
    d5: float
    d6: float
    d7: float
    alpha: float
    sigma: float
    m_C: float
    zeta: float
    g: float
    J: float
    omega2: float
    L0: float


F2_MODES = ("eq30", "eq55")
DERIVATIVE_MODES = ("model", "difference", "filtered")


@dataclass(frozen=True)
class ControllerParams(_Validated):
    """MRAC + back-stepping controller (Section 3, gains of Section 4).

    ``nominal`` is the controller's own model of the plant (Lambda, G and the
    gravity term of f2 are computed from it), so that it can differ from the
    simulated plant. ``P`` is solved from ``Q`` by Eq. (40) unless given
    (docs/model.md, "Lyapunov matrix").
    """
    gamma_x: Matrix2 = field(default=((4000.0, 0.0), (0.0, 50.0)),
                             metadata=_meta("1", "adaptation gain gamma_x (Eq. 45)"))
    gamma_r: float = field(default=2000.0, metadata=_meta("1", "adaptation gain gamma_r (Eq. 45)"))
    gamma_theta: Matrix2 = field(default=((50.0, 0.0), (0.0, 50.0)),
                                 metadata=_meta("1", "adaptation gain gamma_theta (Eq. 45)"))
    k1: float = field(default=30.0, metadata=_meta("1/s", "back-stepping gain k1 (Eq. 54)"))
    k2: float = field(default=10.0, metadata=_meta("1/s", "back-stepping gain k2 (Eq. 58)"))
    Am: Matrix2 = field(default=((0.0, 1.0), (-6.0, -4.0)),
                        metadata=_meta("1", "reference model A_m (Eq. 34)"))
    Bm: Vector2 = field(default=(0.0, 6.0), metadata=_meta("1", "reference model B_m (Eq. 34)"))
    Q: Matrix2 = field(default=((3.0, 0.0), (0.0, 1.0)),
                       metadata=_meta("1", "Lyapunov weight Q (Eq. 40)"))
    P: Optional[Matrix2] = field(default=None, metadata=_meta(
        "1", "Lyapunov matrix P", derived="solve Eq. (40) from Q", shape=(2, 2), symmetric=True))
    nominal: PlantParams = field(default_factory=PlantParams,
                                 metadata=_meta("", "controller's nominal plant model", prefix="controller's nominal "))
    f2_mode: str = field(default="eq30", metadata=_meta(
        "", "f2 of Eq. (30) 'eq30' (model-consistent, with zeta terms) or Eq. (55) 'eq55'"))
    derivative_mode: str = field(default="difference", metadata=_meta(
        "", "phi'' for v_x', v_1', G'': 'model' (nominal Eq. 28), 'difference' or 'filtered' (of x2)"))
    derivative_tau: float = field(default=0.002, metadata=_meta(
        "s", "time constant of the filtered derivative (derivative_mode='filtered')"))
    Kx0: Vector2 = field(default=(0.0, 0.0), metadata=_meta("1", "initial K_x estimate", variability="fixed"))
    Kr0: float = field(default=0.0, metadata=_meta("1", "initial K_r estimate"))
    Theta0: Vector2 = field(default=(0.0, 0.0), metadata=_meta("1", "initial Theta estimate", variability="fixed"))
    xm0: Vector2 = field(default=(0.0, 0.0), metadata=_meta(("rad", "rad/s"), "reference model initial state",
                                                            variability="fixed"))
    # robust adaptation (legsea_core.adaptation, docs/model.md "Robust adaptation"); all off = Eq. (45)
    sigma_mod: float = field(default=0.0, metadata=_meta(
        "1/s", "sigma-modification leakage sigma: theta' = -Gamma (psi e^T P B + sigma (theta - theta0)); 0 = off"))
    e_mod: float = field(default=0.0, metadata=_meta(
        "1", "e-modification weight nu: theta' = -Gamma (psi e^T P B + nu |e^T P B| (theta - theta0)); 0 = off"))
    dead_zone: float = field(default=0.0, metadata=_meta(
        "rad/s", "dead-zone width g0 on the adaptation error e^T P B (no adaptation while |e^T P B| <= g0); 0 = off"))
    projection: str = field(default="off", metadata=_meta(
        "", "parameter projection of the adaptive gains: 'off' or 'box' (bounds proj_<gain>_min/max)"))
    proj_Kx1_min: float = field(default=-5.0, metadata=_meta("1", "projection: lower bound of Kx1 (projection='box')"))
    proj_Kx1_max: float = field(default=5.0, metadata=_meta("1", "projection: upper bound of Kx1 (projection='box')"))
    proj_Kx2_min: float = field(default=-1.0, metadata=_meta("1", "projection: lower bound of Kx2 (projection='box')"))
    proj_Kx2_max: float = field(default=1.0, metadata=_meta("1", "projection: upper bound of Kx2 (projection='box')"))
    proj_Kr_min: float = field(default=-5.0, metadata=_meta("1", "projection: lower bound of Kr (projection='box')"))
    proj_Kr_max: float = field(default=5.0, metadata=_meta("1", "projection: upper bound of Kr (projection='box')"))
    proj_Theta1_min: float = field(default=-5.0, metadata=_meta("1", "projection: lower bound of Theta1 (projection='box')"))
    proj_Theta1_max: float = field(default=5.0, metadata=_meta("1", "projection: upper bound of Theta1 (projection='box')"))
    proj_Theta2_min: float = field(default=-1.0, metadata=_meta("1", "projection: lower bound of Theta2 (projection='box')"))
    proj_Theta2_max: float = field(default=1.0, metadata=_meta("1", "projection: upper bound of Theta2 (projection='box')"))
    tracking: str = field(default="off", metadata=_meta(
        "", "tracking mode: 'off' (reference model driven by r, the paper) or 'prefilter' (driven by "
        "r_c = (r'' + a1 r' + a0 r)/b so that x_m reproduces r; needs the r_dddot input)"))
    # a sample interval below this holds the last phi'' estimate instead of dividing by it
    derivative_min_step: float = field(default=1e-9, metadata=_meta(
        "s", "shortest sample interval the backward differences divide by (phi'' in 'difference' and "
        "'filtered' mode, the 4th derivative of r in tracking mode); below it the last estimate is "
        "held; 0 = never hold"))
    # the non-adaptive back-stepping beside MRAC (0 with Kx0, Kr0, Theta0 = ideal_gains())
    adaptation_scale: float = field(default=1.0, metadata=_meta(
        "1", "factor on every adaptive law (Eq. 45 and its robust modifications): 1 = the paper's MRAC, "
        "0 = non-adaptive back-stepping with the gains fixed at Kx0, Kr0, Theta0"))
    # robust laws that keep their precision (legsea_core.adaptation)
    sigma_switch: float = field(default=0.0, metadata=_meta(
        "1/s", "switching-sigma leakage sigma0 (Ioannou & Sun 8.5.2): none while |theta - prior| <= "
        "sigma_switch_M0, sigma0 beyond 2 M0, linear between; 0 = off"))
    sigma_switch_M0: float = field(default=1.0, metadata=_meta(
        "1", "switching-sigma: radius M0 of the ball around the prior (Euclidean, over the five gains)"))
    prior_Kx1: Optional[float] = field(default=None, metadata=_meta(
        "1", "leakage target (prior) of Kx1", derived="the initial Kx1"))
    prior_Kx2: Optional[float] = field(default=None, metadata=_meta(
        "1", "leakage target (prior) of Kx2", derived="the initial Kx2"))
    prior_Kr: Optional[float] = field(default=None, metadata=_meta(
        "1", "leakage target (prior) of Kr", derived="the initial Kr"))
    prior_Theta1: Optional[float] = field(default=None, metadata=_meta(
        "1", "leakage target (prior) of Theta1", derived="the initial Theta1"))
    prior_Theta2: Optional[float] = field(default=None, metadata=_meta(
        "1", "leakage target (prior) of Theta2", derived="the initial Theta2"))
    proj_epsilon: float = field(default=0.1, metadata=_meta(
        "1", "smooth projection (projection='smooth'): boundary-layer tolerance epsilon (Lavretsky & Wise)"))

    def __post_init__(self):
        for name in ("gamma_x", "gamma_theta", "Am", "Q"):
            object.__setattr__(self, name, _check_matrix(name, getattr(self, name)))
        _check_spd("gamma_x", self.gamma_x)
        _check_spd("gamma_theta", self.gamma_theta)
        _check_spd("Q", self.Q)
        object.__setattr__(self, "gamma_r", _check_number("gamma_r", self.gamma_r, positive=True))
        object.__setattr__(self, "k1", _check_number("k1", self.k1, positive=True))
        object.__setattr__(self, "k2", _check_number("k2", self.k2, positive=True))
        object.__setattr__(self, "derivative_tau",
                           _check_number("derivative_tau", self.derivative_tau, positive=True))
        for name in ("Bm", "Kx0", "Theta0", "xm0"):
            object.__setattr__(self, name, _check_vector(name, getattr(self, name)))
        object.__setattr__(self, "Kr0", _check_number("Kr0", self.Kr0))
        if not isinstance(self.nominal, PlantParams):
            raise ParameterError(f"`nominal` must be a PlantParams, got {type(self.nominal).__name__}")
        if self.f2_mode not in F2_MODES:
            raise ParameterError(f"`f2_mode` must be one of {F2_MODES}, got {self.f2_mode!r}")
        if self.derivative_mode not in DERIVATIVE_MODES:
            raise ParameterError(
                f"`derivative_mode` must be one of {DERIVATIVE_MODES}, got {self.derivative_mode!r}")
        # Am must be Hurwitz (Eq. 34): trace < 0 and det > 0 for 2x2
        a = self.Am
        if not (a[0][0] + a[1][1] < 0.0 and a[0][0] * a[1][1] - a[0][1] * a[1][0] > 0.0):
            raise ParameterError(f"`Am` must be Hurwitz (trace < 0, det > 0), got {a!r}")
        if self.P is not None:
            object.__setattr__(self, "P", _check_matrix("P", self.P))
            _check_spd("P", self.P)
        # robust adaptation and tracking mode
        for name in ("sigma_mod", "e_mod", "dead_zone", "derivative_min_step", "adaptation_scale", "sigma_switch"):
            object.__setattr__(self, name, _check_number(name, getattr(self, name), nonnegative=True))
        from .adaptation import GAINS, PROJECTIONS
        from .prefilter import TRACKING_MODES, coefficients
        if self.projection not in PROJECTIONS:
            raise ParameterError(f"`projection` must be one of {PROJECTIONS}, got {self.projection!r}")
        for g in GAINS:
            lo = _check_number(f"proj_{g}_min", getattr(self, f"proj_{g}_min"))
            hi = _check_number(f"proj_{g}_max", getattr(self, f"proj_{g}_max"))
            object.__setattr__(self, f"proj_{g}_min", lo)
            object.__setattr__(self, f"proj_{g}_max", hi)
            if not lo < hi:
                raise ParameterError(f"`proj_{g}_min` must be less than `proj_{g}_max`, got {lo!r} >= {hi!r}")
        for name in ("sigma_switch_M0", "proj_epsilon"):
            object.__setattr__(self, name, _check_number(name, getattr(self, name), positive=True))
        for g in GAINS:
            if getattr(self, f"prior_{g}") is not None:
                object.__setattr__(self, f"prior_{g}", _check_number(f"prior_{g}", getattr(self, f"prior_{g}")))
        if self.projection != "off":
            for name in ("gamma_x", "gamma_theta"):
                m = getattr(self, name)
                if m[0][1] != 0.0 or m[1][0] != 0.0:
                    raise ParameterError(f"projection={self.projection!r} needs a diagonal `{name}` (the box is the "
                                         f"Gamma-metric projection only then), got {m!r}")
            g0 = (self.Kx0[0], self.Kx0[1], self.Kr0, self.Theta0[0], self.Theta0[1])
            for g, v in zip(GAINS, g0):
                if not getattr(self, f"proj_{g}_min") <= v <= getattr(self, f"proj_{g}_max"):
                    raise ParameterError(f"projection={self.projection!r}: the initial {g} = {v!r} must lie in "
                                         f"[proj_{g}_min, proj_{g}_max]")
        if self.tracking not in TRACKING_MODES:
            raise ParameterError(f"`tracking` must be one of {TRACKING_MODES}, got {self.tracking!r}")
        if self.tracking != "off":
            try:
                coefficients(self.Am, self.Bm)
            except ValueError as exc:
                raise ParameterError(f"`tracking`={self.tracking!r}: {exc}") from None

    def lyapunov_P(self) -> Matrix2:
        """P of Eq. (40): the given one, or the solution for Q."""
        return self.P if self.P is not None else solve_lyapunov(self.Am, self.Q)


@dataclass(frozen=True)
class ReferenceParams(_Validated):
    """Hip-angle gait reference (docs/model.md, "Reference trajectory").

    theta(t) [deg] = c0 + sum_n a_n cos(2 pi n s) + b_n sin(2 pi n s), s = t/T,
    then r = offset + scale * radians(theta).
    """
    period: float = field(default=1.0, metadata=_meta("s", "gait cycle period T"))
    scale: float = field(default=1.0, metadata=_meta("1", "amplitude scale of the hip angle"))
    offset: float = field(default=0.0, metadata=_meta("rad", "offset added to the hip angle"))
    c0: float = field(default=15.39888, metadata=_meta("deg", "Fourier mean of the hip angle"))
    a: Tuple[float, ...] = field(default=(22.20865, -2.66477, -1.15822, 0.26384),
                                 metadata=_meta("deg", "Fourier cosine coefficient", sep=""))
    b: Tuple[float, ...] = field(default=(-0.62615, -2.63287, 1.49471, -0.07066),
                                 metadata=_meta("deg", "Fourier sine coefficient", sep=""))

    def __post_init__(self):
        object.__setattr__(self, "period", _check_number("period", self.period, positive=True))
        object.__setattr__(self, "scale", _check_number("scale", self.scale))
        object.__setattr__(self, "offset", _check_number("offset", self.offset))
        object.__setattr__(self, "c0", _check_number("c0", self.c0))
        a = tuple(_check_number(f"a[{i}]", v) for i, v in enumerate(self.a))
        b = tuple(_check_number(f"b[{i}]", v) for i, v in enumerate(self.b))
        if len(a) != len(b):
            raise ParameterError(f"`a` and `b` must have the same length, got {len(a)} and {len(b)}")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)


@dataclass(frozen=True)
class PlantSetup(_Validated):
    """How the plant FMU starts and integrates: initial values (Section 4) and the RK4 substep."""
    phi0: float = field(default=0.2, metadata=_meta("rad", "initial link angle x1(0) (Section 4)",
                                                    variability="fixed"))
    phi_dot0: float = field(default=0.0, metadata=_meta("rad/s", "initial link rate x2(0)", variability="fixed"))
    tau0: float = field(default=0.0, metadata=_meta("N.m", "initial SEA torque z1(0)", variability="fixed"))
    tau_dot0: float = field(default=0.0, metadata=_meta("N.m/s", "initial SEA torque rate z2(0)",
                                                        variability="fixed"))
    max_internal_step: float = field(default=1e-3, metadata=_meta("s", "largest RK4 substep", variability="fixed"))

    def __post_init__(self):
        for name in ("phi0", "phi_dot0", "tau0", "tau_dot0"):
            object.__setattr__(self, name, _check_number(name, getattr(self, name)))
        if not (isinstance(self.max_internal_step, (int, float)) and self.max_internal_step > 0.0):
            raise ParameterError(f"`max_internal_step` must be positive, got {self.max_internal_step!r}")
