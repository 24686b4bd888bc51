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
- switching-sigma (``sigma_switch`` = sigma0 > 0, radius ``sigma_switch_M0``), I&S Sec. 8.5.2: the
  sigma-modification's leakage only outside a ball of radius M0 around the prior (:func:`switching_sigma`);
- the leakage target theta_0 is the prior ``prior_<gain>`` (default: the initial estimates);
- smooth projection (``projection = 'smooth'``, tolerance ``proj_epsilon``), Lavretsky & Wise 2013
  Sec. 11.4: :func:`smooth_projection` onto the same bounds;
- projection (``projection = 'box'`` with per-gain bounds ``proj_<gain>_min``,
  ``proj_<gain>_max``), I&S Sec. 8.5.5: a gain at a bound whose law points
  out of the box gets theta' = 0; the integrated gain is clipped to the box
  (:func:`clip`), which is the exact projection for the forward Euler step.
  The box is the Gamma-metric projection only for diagonal Gamma, so
  ControllerParams refuses projection with a non-diagonal gamma_x/gamma_theta.

theta_0 are the priors (prior_<gain>; by default the initial estimates Kx0, Kr0, Theta0, zero: the
textbook leakage to zero). Leakage and dead zone act on s as the laws see it
(the e-modification weight is |s_dz|). The back-stepping of Eqs. (54), (58)
needs theta'' as well (v_x''); :func:`modify` returns the time derivative of
the modified law, consistent with the one the controller forms for Eq. 45.

Plain ``math`` only (layer 1). Written once over a number type (legsea_core.complexstep): the
comparisons on the error s and on the laws' rates (which carry a complex step's seed) are on their
real parts, |s| is ``m.fabs`` (``math`` for floats), so the controller's complex-step derivatives
take the branch the float evaluation is on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

GAINS = ("Kx1", "Kx2", "Kr", "Theta1", "Theta2")
PROJECTIONS = ("off", "box", "smooth")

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
    sigma_s: float = 0.0          # switching-sigma sigma0 (0: off)
    M0: float = 1.0               # switching-sigma radius
    smooth: bool = False          # projection='smooth' (Lavretsky & Wise) instead of the box
    eps: float = 0.1              # its boundary layer

    @property
    def leaks(self) -> bool:
        return self.sigma > 0.0 or self.nu > 0.0 or self.sigma_s > 0.0


def from_params(p) -> Optional[Robust]:
    """The settings of a ControllerParams, or None when every modification is off (Eq. 45)."""
    project = p.projection != "off"
    if not (p.sigma_mod > 0.0 or p.e_mod > 0.0 or p.dead_zone > 0.0 or p.sigma_switch > 0.0 or project):
        return None
    lo = tuple(getattr(p, f"proj_{g}_min") for g in GAINS)
    hi = tuple(getattr(p, f"proj_{g}_max") for g in GAINS)
    initial = (p.Kx0[0], p.Kx0[1], p.Kr0, p.Theta0[0], p.Theta0[1])
    prior = tuple(v if getattr(p, f"prior_{g}") is None else getattr(p, f"prior_{g}") for g, v in zip(GAINS, initial))
    return Robust(sigma=p.sigma_mod, nu=p.e_mod, g0=p.dead_zone, project=project, lo=lo, hi=hi,
                  theta0=prior, gamma_x=p.gamma_x, gamma_r=p.gamma_r, gamma_theta=p.gamma_theta,
                  sigma_s=p.sigma_switch, M0=p.sigma_switch_M0, smooth=p.projection == "smooth",
                  eps=p.proj_epsilon)


def switching_sigma(sigma0: float, M0: float, n: float) -> float:
    """The switching-sigma weight (Ioannou & Sun 1996, Sec. 8.5.2, Eq. 8.5.28 form) at n = |theta - theta0|:
    0 for n <= M0, sigma0 (n / M0 - 1) for M0 < n <= 2 M0, sigma0 beyond: continuous, no leakage
    (and so no bias) while the gains stay within M0 of the prior."""
    if n <= M0:
        return 0.0
    if n <= 2.0 * M0:
        return sigma0 * (n / M0 - 1.0)
    return sigma0


def smooth_projection(theta: float, y: float, y_d: float, lo: float, hi: float, eps: float) -> Tuple[float, float]:
    """(theta', theta'') of the scalar smooth projection (Lavretsky & Wise 2013, Sec. 11.4, Eq. 11.37)
    of the law y (y_d its time derivative) onto [lo, hi]: with c, h the box's centre and half-width,
    f = ((1 + eps)(theta - c)^2 - h^2) / (eps h^2) (f <= 0 inside |theta - c| <= h / sqrt(1 + eps),
    f = 1 on the bounds), theta' = y (1 - f) where f > 0 and y f' > 0, else y. theta'' is the time
    derivative of that: y_d (1 - f) - y f' theta'. For a diagonal Gamma the Gamma-weighted operator is
    this per gain. ``theta`` is a state (real); ``y`` may carry a complex step (its real part decides)."""
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    f = ((1.0 + eps) * (theta - c) ** 2 - h * h) / (eps * h * h)
    fp = 2.0 * (1.0 + eps) * (theta - c) / (eps * h * h)
    if f > 0.0 and (y * fp).real > 0.0:
        d = y * (1.0 - f)
        return d, y_d * (1.0 - f) - y * fp * d
    return y, y_d


def dead_zone(g0: float, s: float, s_d: float) -> Tuple[float, float]:
    """(s_dz, s_dz') of the continuous dead zone of width g0 on s = e^T P B (I&S 8.5.4); the edge
    taken on the real part of s (a complex step keeps the branch)."""
    if s.real > g0:
        return s - g0, s_d
    if s.real < -g0:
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
           s: float, s_d: float, m=math) -> Tuple[List[float], List[float]]:
    """Leakage and projection applied to the laws' rates.

    ``theta`` the five gains, ``d`` = -Gamma psi s (Eq. 45 with the error the
    laws use, ``s``) and ``dd`` its time derivative; returns (theta', theta'')
    of the modified law:

        w = sigma + nu |s|,  theta' = d - Gamma w (theta - theta_0),
        theta'' = dd - Gamma (w' (theta - theta_0) + w theta'),  w' = nu sign(s) s' (+ w_s'),

    with theta' there the rate after the projection (the one the gains follow).

    Then projection: theta'_i = theta''_i = 0 where theta_i is at (or beyond)
    a bound and theta'_i points outwards.

    ``m``: :mod:`math`, or legsea_core.complexstep.COMPLEX when ``d``, ``dd``, ``s``, ``s_d`` carry a
    complex step (``theta`` is the state: real); sign(s) and the projections' switches are taken on
    the real parts.
    """
    d = list(d)
    dd = list(dd)
    if rb.leaks:
        dev = [theta[i] - rb.theta0[i] for i in range(5)]
        n = sum(x * x for x in dev) ** 0.5
        ws = switching_sigma(rb.sigma_s, rb.M0, n) if rb.sigma_s > 0.0 else 0.0
        w = rb.sigma + rb.nu * m.fabs(s) + ws
        w_d = rb.nu * s_d * (1.0 if s.real > 0.0 else -1.0 if s.real < 0.0 else 0.0)
        leak = _gamma_times(rb, [w * x for x in dev])
        d = [d[i] - leak[i] for i in range(5)]
        # dev' = theta' is the rate after the projection below (the one the gains follow)
        th_d = [_projected_rate(rb, theta, i, d[i]) for i in range(5)] if rb.project else d
        if rb.sigma_s > 0.0 and rb.M0 < n <= 2.0 * rb.M0:   # w_s' = sigma0 / M0 * n', n' = dev . theta' / n
            w_d += rb.sigma_s / rb.M0 * sum(dev[i] * th_d[i] for i in range(5)) / n
        leak_d = _gamma_times(rb, [w_d * dev[i] + w * th_d[i] for i in range(5)])
        dd = [dd[i] - leak_d[i] for i in range(5)]
    if rb.smooth:
        for i in range(5):
            d[i], dd[i] = smooth_projection(theta[i], d[i], dd[i], rb.lo[i], rb.hi[i], rb.eps)
    elif rb.project:
        for i in range(5):
            if (theta[i] >= rb.hi[i] and d[i].real > 0.0) or (theta[i] <= rb.lo[i] and d[i].real < 0.0):
                d[i] = 0.0
                dd[i] = 0.0
    return d, dd


def _projected_rate(rb: Robust, theta: Sequence[float], i: int, y: float) -> float:
    """theta'_i after the projection (smooth or box) of the law y."""
    if rb.smooth:
        return smooth_projection(theta[i], y, 0.0, rb.lo[i], rb.hi[i], rb.eps)[0]
    if (theta[i] >= rb.hi[i] and y.real > 0.0) or (theta[i] <= rb.lo[i] and y.real < 0.0):
        return 0.0
    return y


def clip(rb: Robust, theta: Sequence[float]) -> List[float]:
    """The gains clipped to the projection box (after an integration step)."""
    return [min(rb.hi[i], max(rb.lo[i], theta[i])) for i in range(5)]
