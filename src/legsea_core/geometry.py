"""Geometry of the L-shaped link and the linear SEA (Eqs. (2)-(4), (10), (24), (25)).

All functions take resolved :class:`~legsea_core.params.PlantConstants`
``c`` and the link angle ``phi`` [rad]. Derivatives are with respect to phi
(the chain rule in time is applied in :func:`G_time_derivatives`).
"""
from __future__ import annotations

import math
from typing import Tuple

from .params import PlantConstants

HALF_PI = 0.5 * math.pi


def beta(c: PlantConstants, phi: float) -> float:
    """beta = alpha + phi, angle of CE to the y axis (Section 2.1)."""
    return c.alpha + phi


def delta(c: PlantConstants, phi: float) -> float:
    """delta(phi) = phi + alpha + pi/2 - sigma (definition after Eq. (3))."""
    return phi + c.alpha + HALF_PI - c.sigma


def singular_angle(c: PlantConstants) -> float:
    """The angle where delta = 0: the SEA lines up with CE, its lever arm (Eq. 4) vanishes
    and G (Eq. 24) is infinite. About -0.549 rad with Table I; the model holds above it."""
    return c.sigma - c.alpha - 0.5 * math.pi


def kernel(c: PlantConstants, phi: float, order: int = 2, m=math):
    """The geometry kernel: every geometric quantity of the model, computed in one place.

    ``order=0`` gives ``(L, sin delta)`` -- what the plant's right-hand side needs;
    ``order=2`` gives ``(L, L', L'', sin delta, cos delta, G, G', G'')`` (derivatives with
    respect to phi). With b = alpha + phi and delta = phi + alpha + pi/2 - sigma:

    - Eq. (10): L^2 = d4^2 + d5^2 + d6^2 + 2 d6 (d4 sin b - d5 cos b), so
      L L' = d6 (d4 cos b + d5 sin b) and L'^2 + L L'' = d6 (d5 cos b - d4 sin b);
    - Eq. (24): G = kappa L / sin(delta), kappa = -1/(k d6 d7); with s = sin(delta),
      q = cos(delta) and n = L' s - L q: G' = kappa n / s^2 and
      G'' = kappa ((L'' + L) s^2 - 2 q n) / s^3 (d delta / d phi = 1).

    The plant (``rhs``, ``outputs``, ``initial_state``), the MRAC controller, the PID
    controller and the functions below all take their geometry from here, and the C plant
    mirrors it once (``sea_kernel`` in src/plant_native/legsea_plant_native.c, checked
    against this function in tests/test_geometry.py). The operation order is part of the
    contract: the regression reference is bit-identical to it.

    ``m`` is the namespace of the elementary functions: :mod:`math` (floats), or
    :data:`legsea_core.complexstep.COMPLEX` for the complex-step twin of the controller's
    derivatives (no branch here depends on phi).
    """
    b = c.alpha + phi
    sb, cb = m.sin(b), m.cos(b)
    L = m.sqrt(c.d4 * c.d4 + c.d5 * c.d5 + c.d6 * c.d6 + 2.0 * c.d6 * (c.d4 * sb - c.d5 * cb))
    d = phi + c.alpha + HALF_PI - c.sigma
    sd = m.sin(d)
    if order == 0:
        return L, sd
    qd = m.cos(d)
    L1 = c.d6 * (c.d4 * cb + c.d5 * sb) / L
    L2 = (c.d6 * (c.d5 * cb - c.d4 * sb) - L1 * L1) / L
    kappa = -1.0 / (c.k * c.d6 * c.d7)
    nn = L1 * sd - L * qd
    G0 = kappa * L / sd
    G1 = kappa * nn / (sd * sd)
    G2 = kappa * ((L2 + L) * sd * sd - 2.0 * qd * nn) / (sd * sd * sd)
    return L, L1, L2, sd, qd, G0, G1, G2


def L_sea(c: PlantConstants, phi: float) -> float:
    """Total SEA length L_SEA(phi), Eq. (10)."""
    return kernel(c, phi, 0)[0]


def L_sea_derivatives(c: PlantConstants, phi: float) -> Tuple[float, float, float]:
    """(L, dL/dphi, d2L/dphi2) from Eq. (10) in closed form (see :func:`kernel`)."""
    k = kernel(c, phi)
    return k[0], k[1], k[2]


def sin_gamma(c: PlantConstants, phi: float) -> float:
    """sin(gamma) = d7 sin(delta) / L_SEA, law of sines, Eq. (3)."""
    L, sd = kernel(c, phi, 0)
    return c.d7 * sd / L


def lever(c: PlantConstants, phi: float) -> float:
    """Moment arm tau_SEA / F_SEA = d6 d7 sin(delta) / L_SEA, Eq. (4)."""
    L, sd = kernel(c, phi, 0)
    return c.d6 * c.d7 * sd / L


def G(c: PlantConstants, phi: float) -> float:
    """G(phi) = -L_SEA / (k d6 d7 sin delta), Eq. (24): Delta = tau_SEA * G."""
    return kernel(c, phi)[5]


def G_derivatives(c: PlantConstants, phi: float) -> Tuple[float, float, float]:
    """(G, dG/dphi, d2G/dphi2) of Eq. (24) in closed form (see :func:`kernel`)."""
    k = kernel(c, phi)
    return k[5], k[6], k[7]


def G_time_derivatives(c: PlantConstants, phi: float, phi_dot: float,
                       phi_ddot: float) -> Tuple[float, float, float]:
    """(G, dG/dt, d2G/dt2) along a trajectory: G' phi_dot and G'' phi_dot^2 + G' phi_ddot."""
    g0, g1, g2 = G_derivatives(c, phi)
    return g0, g1 * phi_dot, g2 * phi_dot * phi_dot + g1 * phi_ddot


def gravity_force_term(c: PlantConstants, phi: float) -> float:
    """F_R / m_C, with F_R of Eq. (9): m g d3 sin(phi) L_SEA / (d6 d7 sin delta) / m_C.

    With m_C = m this is g d3 sin(phi) / (d6 sin gamma), the term of Eq. (27).
    """
    L, sd = kernel(c, phi, 0)
    return gravity_term(c, math.sin(phi), L, sd)


def gravity_term(c: PlantConstants, sin_phi: float, L: float, sin_delta: float) -> float:
    """:func:`gravity_force_term` from the kernel's L and sin(delta) (the controller's hot path)."""
    return (c.m / c.m_C) * c.g * c.d3 * sin_phi * L / (c.d6 * c.d7 * sin_delta)
