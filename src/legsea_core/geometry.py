"""Geometry of the L-shaped link and the linear SEA (Eqs. (2)-(4), (10), (24)).

All functions take resolved :class:`~legsea_core.params.PlantConstants`
``c`` and the link angle ``phi`` [rad]. Derivatives are with respect to phi
(the chain rule in time is applied in :func:`G_time_derivatives`).
"""
from __future__ import annotations

import math
from typing import Tuple

from .params import PlantConstants


def beta(c: PlantConstants, phi: float) -> float:
    """beta = alpha + phi, angle of CE to the y axis (Section 2.1)."""
    return c.alpha + phi


def delta(c: PlantConstants, phi: float) -> float:
    """delta(phi) = phi + alpha + pi/2 - sigma (definition after Eq. (3))."""
    return phi + c.alpha + 0.5 * math.pi - c.sigma


def singular_angle(c: PlantConstants) -> float:
    """The angle where delta = 0: the SEA lines up with CE, its lever arm (Eq. 4) vanishes
    and G (Eq. 24) is infinite. About -0.549 rad with Table I; the model holds above it."""
    return c.sigma - c.alpha - 0.5 * math.pi


def L_sea(c: PlantConstants, phi: float) -> float:
    """Total SEA length L_SEA(phi), Eq. (10)."""
    b = c.alpha + phi
    return math.sqrt(c.d4 * c.d4 + c.d5 * c.d5 + c.d6 * c.d6
                     + 2.0 * c.d6 * (c.d4 * math.sin(b) - c.d5 * math.cos(b)))


def L_sea_derivatives(c: PlantConstants, phi: float) -> Tuple[float, float, float]:
    """(L, dL/dphi, d2L/dphi2) from Eq. (10) in closed form.

    L^2 = d4^2 + d5^2 + d6^2 + 2 d6 (d4 sin b - d5 cos b), b = alpha + phi, so
    L L' = d6 (d4 cos b + d5 sin b) and L'^2 + L L'' = d6 (d5 cos b - d4 sin b).
    """
    b = c.alpha + phi
    sb, cb = math.sin(b), math.cos(b)
    L = math.sqrt(c.d4 * c.d4 + c.d5 * c.d5 + c.d6 * c.d6 + 2.0 * c.d6 * (c.d4 * sb - c.d5 * cb))
    L1 = c.d6 * (c.d4 * cb + c.d5 * sb) / L
    L2 = (c.d6 * (c.d5 * cb - c.d4 * sb) - L1 * L1) / L
    return L, L1, L2


def sin_gamma(c: PlantConstants, phi: float) -> float:
    """sin(gamma) = d7 sin(delta) / L_SEA, law of sines, Eq. (3)."""
    return c.d7 * math.sin(delta(c, phi)) / L_sea(c, phi)


def lever(c: PlantConstants, phi: float) -> float:
    """Moment arm tau_SEA / F_SEA = d6 d7 sin(delta) / L_SEA, Eq. (4)."""
    return c.d6 * c.d7 * math.sin(delta(c, phi)) / L_sea(c, phi)


def G(c: PlantConstants, phi: float) -> float:
    """G(phi) = -L_SEA / (k d6 d7 sin delta), Eq. (24): Delta = tau_SEA * G."""
    return -L_sea(c, phi) / (c.k * c.d6 * c.d7 * math.sin(delta(c, phi)))


def G_derivatives(c: PlantConstants, phi: float) -> Tuple[float, float, float]:
    """(G, dG/dphi, d2G/dphi2) of Eq. (24) in closed form.

    G = kappa * h with kappa = -1/(k d6 d7) and h = L / sin(delta). With
    s = sin(delta), q = cos(delta) (d delta / d phi = 1):
    h' = (L' s - L q) / s^2 and h'' = ((L'' + L) s^2 - 2 q (L' s - L q)) / s^3.
    """
    L, L1, L2 = L_sea_derivatives(c, phi)
    d = phi + c.alpha + 0.5 * math.pi - c.sigma
    s, q = math.sin(d), math.cos(d)
    kappa = -1.0 / (c.k * c.d6 * c.d7)
    n = L1 * s - L * q
    h = L / s
    h1 = n / (s * s)
    h2 = ((L2 + L) * s * s - 2.0 * q * n) / (s * s * s)
    return kappa * h, kappa * h1, kappa * h2


def G_time_derivatives(c: PlantConstants, phi: float, phi_dot: float,
                       phi_ddot: float) -> Tuple[float, float, float]:
    """(G, dG/dt, d2G/dt2) along a trajectory: G' phi_dot and G'' phi_dot^2 + G' phi_ddot."""
    g0, g1, g2 = G_derivatives(c, phi)
    return g0, g1 * phi_dot, g2 * phi_dot * phi_dot + g1 * phi_ddot


def gravity_force_term(c: PlantConstants, phi: float) -> float:
    """F_R / m_C, with F_R of Eq. (9): m g d3 sin(phi) L_SEA / (d6 d7 sin delta) / m_C.

    With m_C = m this is g d3 sin(phi) / (d6 sin gamma), the term of Eq. (27).
    """
    return (c.m / c.m_C) * c.g * c.d3 * math.sin(phi) * L_sea(c, phi) / (
        c.d6 * c.d7 * math.sin(delta(c, phi)))
