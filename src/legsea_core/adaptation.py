"""Robust modifications of the adaptive laws of Eq. (45) (docs/model.md, "Robust adaptation").

The paper's laws, with e = X - X_m (Eq. 39) and the scalar error s = e^T P B,

    theta' = -Gamma psi s,   theta = (K_x, K_r, Theta), psi = (X, r, Phi(X)),

make V_x' = -e^T Q e <= 0 (Eq. 46): e -> 0, but the gains only stay bounded
while nothing disturbs the loop; under non-persistent excitation and any
unmodelled term they drift (Ioannou & Sun, *Robust Adaptive Control*, 1996,
Ch. 8). Selected by ControllerParams fields, alone or combined (all off is
Eq. 45 exactly and :func:`from_params` returns None):

- dead zone (``dead_zone`` = g0 > 0), I&S Sec. 8.5.4: the laws use
  s_dz = s - g0 sign(s) for |s| > g0, else 0 (continuous dead zone);
- sigma-modification (``sigma_mod`` = sigma > 0), I&S Sec. 8.5.2 (fixed
  sigma): theta' = -Gamma (psi s + sigma (theta - theta_0));
- e-modification (``e_mod`` = nu > 0), Narendra & Annaswamy 1987, I&S
  Sec. 8.5.3: theta' = -Gamma (psi s + nu |s| (theta - theta_0));
- projection (``projection = 'box'`` with per-gain bounds ``proj_<gain>_min``,
  ``proj_<gain>_max``), I&S Sec. 8.5.5: a gain at a bound whose law points
  out of the box gets theta' = 0; the integrated gain is clipped to the box
  (:func:`clip`), which is the exact projection for the forward Euler step.
  The box is the Gamma-metric projection only for diagonal Gamma, so
  ControllerParams refuses projection with a non-diagonal gamma_x/gamma_theta.

theta_0 are the initial estimates (Kx0, Kr0, Theta0; zero by default, the
textbook leakage to zero). Leakage and dead zone act on s as the laws see it
(the e-modification weight is |s_dz|). The back-stepping of Eqs. (54), (58)
needs theta'' as well (v_x''); :func:`modify` returns the time derivative of
the modified law, consistent with the one the controller forms for Eq. 45.

Plain ``math`` only (layer 1).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

GAINS = ("Kx1", "Kx2", "Kr", "Theta1", "Theta2")
PROJECTIONS = ("off", "box")

Five = Tuple[float, float, float, float, float]


@dataclass(frozen=True)
class Robust:
    """Resolved settings of the modifications (built once per parameter set)."""
    sigma: float
    nu: float
    g0: float
    project: bool
    lo: Five
    hi: Five
    theta0: Five
    gamma_x: Tuple[Tuple[float, float], Tuple[float, float]]
    gamma_r: float
    gamma_theta: Tuple[Tuple[float, float], Tuple[float, float]]

    @property
    def leaks(self) -> bool:
        return self.sigma > 0.0 or self.nu > 0.0


def from_params(p) -> Optional[Robust]:
    """The settings of a ControllerParams, or None when every modification is off (Eq. 45)."""
    project = p.projection == "box"
    if not (p.sigma_mod > 0.0 or p.e_mod > 0.0 or p.dead_zone > 0.0 or project):
        return None
    lo = tuple(getattr(p, f"proj_{g}_min") for g in GAINS)
    hi = tuple(getattr(p, f"proj_{g}_max") for g in GAINS)
    theta0 = (p.Kx0[0], p.Kx0[1], p.Kr0, p.Theta0[0], p.Theta0[1])
    return Robust(sigma=p.sigma_mod, nu=p.e_mod, g0=p.dead_zone, project=project, lo=lo, hi=hi,
                  theta0=theta0, gamma_x=p.gamma_x, gamma_r=p.gamma_r, gamma_theta=p.gamma_theta)


def dead_zone(g0: float, s: float, s_d: float) -> Tuple[float, float]:
    """(s_dz, s_dz') of the continuous dead zone of width g0 on s = e^T P B (I&S 8.5.4)."""
    if s > g0:
        return s - g0, s_d
    if s < -g0:
        return s + g0, s_d
    return 0.0, 0.0


def error_signal(rb: Robust, s: float, s_d: float) -> Tuple[float, float]:
    """The error the laws use: s itself, or its dead-zoned value when dead_zone > 0."""
    if rb.g0 > 0.0:
        return dead_zone(rb.g0, s, s_d)
    return s, s_d


def _gamma_times(rb: Robust, v: Sequence[float]) -> List[float]:
    """Gamma v for the block-diagonal Gamma = diag(gamma_x, gamma_r, gamma_theta)."""
    (x11, x12), (x21, x22) = rb.gamma_x
    (t11, t12), (t21, t22) = rb.gamma_theta
    return [x11 * v[0] + x12 * v[1], x21 * v[0] + x22 * v[1], rb.gamma_r * v[2],
            t11 * v[3] + t12 * v[4], t21 * v[3] + t22 * v[4]]


def modify(rb: Robust, theta: Sequence[float], d: Sequence[float], dd: Sequence[float],
           s: float, s_d: float) -> Tuple[List[float], List[float]]:
    """Leakage and projection applied to the laws' rates.

    ``theta`` the five gains, ``d`` = -Gamma psi s (Eq. 45 with the error the
    laws use, ``s``) and ``dd`` its time derivative; returns (theta', theta'')
    of the modified law:

        w = sigma + nu |s|,  theta' = d - Gamma w (theta - theta_0),
        theta'' = dd - Gamma (w' (theta - theta_0) + w theta'),  w' = nu sign(s) s'.

    Then projection: theta'_i = theta''_i = 0 where theta_i is at (or beyond)
    a bound and theta'_i points outwards.
    """
    d = list(d)
    dd = list(dd)
    if rb.leaks:
        w = rb.sigma + rb.nu * abs(s)
        w_d = rb.nu * s_d * (1.0 if s > 0.0 else -1.0 if s < 0.0 else 0.0)
        dev = [theta[i] - rb.theta0[i] for i in range(5)]
        leak = _gamma_times(rb, [w * x for x in dev])
        d = [d[i] - leak[i] for i in range(5)]
        leak_d = _gamma_times(rb, [w_d * dev[i] + w * d[i] for i in range(5)])
        dd = [dd[i] - leak_d[i] for i in range(5)]
    if rb.project:
        for i in range(5):
            if (theta[i] >= rb.hi[i] and d[i] > 0.0) or (theta[i] <= rb.lo[i] and d[i] < 0.0):
                d[i] = 0.0
                dd[i] = 0.0
    return d, dd


def clip(rb: Robust, theta: Sequence[float]) -> List[float]:
    """The gains clipped to the projection box (after an integration step)."""
    return [min(rb.hi[i], max(rb.lo[i], theta[i])) for i in range(5)]
