"""Exact solutions of the coupling benchmarks (monolithic, not split), numpy only.

Every benchmark is linear with constant coefficients, x' = A x + b, so its solution is

    x(t) = x_p + expm(A t) (x0 - x_p),   A x_p = -b        (A invertible)

(variation of constants; e.g. Hirsch, Smale & Devaney, *Differential Equations, Dynamical
Systems*, ch. 6). The matrix exponential is taken here by eigendecomposition,
expm(A t) = V diag(exp(lambda t)) V^-1, valid for the diagonalisable matrices of these
benchmarks (distinct eigenvalues; checked), and independent of the FMUs' own method (a Taylor
series with scaling and squaring in lti_fmu.c). The algebraic loops have closed forms.

Functions return dicts of numpy arrays keyed by the FMUs' variable names as wired in
``cosim.benchmarks.systems`` ("s1.x1", ...), so a run's columns can be compared directly.
"""
from __future__ import annotations

import math
from typing import Dict, Mapping, Optional

import numpy as np

DUALMASS = dict(m1=1.0, m2=1.0, k1=10.0, k2=10.0, k3=20.0, c1=0.2, c2=0.5, c3=0.3,
                x1_start=0.0, v1_start=0.0, x2_start=0.5, v2_start=0.0)
# two masses, three springs (no damping): k1 = k3 = 4 pi^2, coupling k12 = 16 pi^2
SPRINGS = dict(m1=1.0, m2=1.0, k1=4 * math.pi ** 2, k2=16 * math.pi ** 2, k3=4 * math.pi ** 2,
               c1=0.0, c2=0.0, c3=0.0, x1_start=1.0, v1_start=0.0, x2_start=0.0, v2_start=0.0)
QUARTERCAR = dict(m_c=400.0, m_w=40.0, k_c=15e3, d_c=1e3, k_w=150e3, z_road=0.1,
                  x_w_start=0.0, v_w_start=0.0, x_c_start=0.0, v_c_start=0.0)
LOOP = dict(alpha=1.5, beta=-1.0, x_start=1.0)
LINLOOP = dict(a0=1.0, a1=-1.0, c0=0.5, c1=-0.5)


def _params(defaults: Mapping[str, float], given: Optional[Mapping[str, float]]) -> Dict[str, float]:
    p = dict(defaults)
    for k, v in (given or {}).items():
        if k not in p:
            raise KeyError(f"unknown parameter {k!r} (expected one of {', '.join(p)})")
        p[k] = float(v)
    return p


def linear_response(A, x0, t, b=None) -> np.ndarray:
    """x(t) for x' = A x + b, x(0) = x0, at the times ``t`` (rows: times; columns: states)."""
    A = np.asarray(A, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    xp = np.zeros_like(x0) if b is None else np.linalg.solve(A, -np.asarray(b, dtype=float))
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) > 1e8:
        raise ValueError("the matrix is not (well) diagonalisable; the eigendecomposition does not apply")
    c = np.linalg.solve(V, (x0 - xp).astype(complex))
    x = (np.exp(np.outer(t, lam)) * c) @ V.T
    return xp + x.real


def dualmass_matrix(p: Mapping[str, float]) -> np.ndarray:
    """The monolithic dual-mass oscillator, state (x1, v1, x2, v2):
    m1 x1'' = -k1 x1 - c1 x1' + F,  m2 x2'' = -k3 x2 - c3 x2' - F,  F = k2 (x2 - x1) + c2 (v2 - v1)."""
    m1, m2, k1, k2, k3, c1, c2, c3 = (p[k] for k in ("m1", "m2", "k1", "k2", "k3", "c1", "c2", "c3"))
    return np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-(k1 + k2) / m1, -(c1 + c2) / m1, k2 / m1, c2 / m1],
        [0.0, 0.0, 0.0, 1.0],
        [k2 / m2, c2 / m2, -(k3 + k2) / m2, -(c3 + c2) / m2],
    ])


def dualmass(t, params: Optional[Mapping[str, float]] = None, defaults=DUALMASS) -> Dict[str, np.ndarray]:
    """Exact x1, v1, x2, v2, the coupling force F and the energies of the dual-mass oscillator
    (``SPRINGS`` gives the two-masses-three-springs case)."""
    p = _params(defaults, params)
    x0 = [p["x1_start"], p["v1_start"], p["x2_start"], p["v2_start"]]
    X = linear_response(dualmass_matrix(p), x0, t)
    x1, v1, x2, v2 = X.T
    F = p["k2"] * (x2 - x1) + p["c2"] * (v2 - v1)
    E1 = 0.5 * p["m1"] * v1 ** 2 + 0.5 * p["k1"] * x1 ** 2
    E2 = 0.5 * p["m2"] * v2 ** 2 + 0.5 * p["k3"] * x2 ** 2 + 0.5 * p["k2"] * (x2 - x1) ** 2
    return {"s1.x1": x1, "s1.v1": v1, "s2.x2": x2, "s2.v2": v2, "s2.F": F, "s1.E1": E1, "s2.E2": E2}


def springs(t, params: Optional[Mapping[str, float]] = None) -> Dict[str, np.ndarray]:
    """Two masses, three springs (m1 u1'' = -k1 u1 - k12 (u1 - u2), m2 u2'' = -k3 u2 - k12 (u2 - u1)):
    the dual-mass oscillator undamped, with k2 = k12; columns of the springs_s1/s2 FMUs and
    the total energy E."""
    p = dict(params or {})
    if "k12" in p:
        p["k2"] = p.pop("k12")
    for a, b in (("u1_start", "x1_start"), ("u2_start", "x2_start")):
        if a in p:
            p[b] = p.pop(a)
    r = dualmass(t, p, SPRINGS)
    return {"s1.u1": r["s1.x1"], "s1.v1": r["s1.v1"], "s2.u2": r["s2.x2"], "s2.v2": r["s2.v2"],
            "E": r["s1.E1"] + r["s2.E2"]}


def springs_closed_form(t) -> Dict[str, np.ndarray]:
    """The modal solution for SPRINGS: modes at 2 pi (in phase) and 6 pi rad/s
    (omega^2 = k1/m and (k1 + 2 k12)/m): u1 = (cos 2 pi t + cos 6 pi t)/2,
    u2 = (cos 2 pi t - cos 6 pi t)/2; total energy 10 pi^2 (J, with m = 1 kg)."""
    t = np.asarray(t, dtype=float)
    a, b = np.cos(2 * np.pi * t), np.cos(6 * np.pi * t)
    da, db = -2 * np.pi * np.sin(2 * np.pi * t), -6 * np.pi * np.sin(6 * np.pi * t)
    return {"s1.u1": 0.5 * (a + b), "s1.v1": 0.5 * (da + db), "s2.u2": 0.5 * (a - b), "s2.v2": 0.5 * (da - db),
            "E": np.full_like(t, 10 * np.pi ** 2)}


def quartercar_matrix(p: Mapping[str, float]):
    """The monolithic quarter car, state (x_w, v_w, x_c, v_c), road height z:
    m_w x_w'' = -k_w (x_w - z) + F,  m_c x_c'' = -F,  F = k_c (x_c - x_w) + d_c (v_c - v_w).
    Returns (A, b)."""
    mc, mw, kc, dc, kw, z = (p[k] for k in ("m_c", "m_w", "k_c", "d_c", "k_w", "z_road"))
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-(kw + kc) / mw, -dc / mw, kc / mw, dc / mw],
        [0.0, 0.0, 0.0, 1.0],
        [kc / mc, dc / mc, -kc / mc, -dc / mc],
    ])
    b = np.array([0.0, kw * z / mw, 0.0, 0.0])
    return A, b


def quartercar(t, params: Optional[Mapping[str, float]] = None) -> Dict[str, np.ndarray]:
    """Exact response of the quarter car to the road step z_road at t = 0 (the static
    equilibrium is x_w = x_c = z_road)."""
    p = _params(QUARTERCAR, params)
    A, b = quartercar_matrix(p)
    X = linear_response(A, [p["x_w_start"], p["v_w_start"], p["x_c_start"], p["v_c_start"]], t, b)
    x_w, v_w, x_c, v_c = X.T
    F = p["k_c"] * (x_c - x_w) + p["d_c"] * (v_c - v_w)
    return {"wheel.x_w": x_w, "wheel.v_w": v_w, "chassis.x_c": x_c, "chassis.v_c": v_c, "chassis.F": F,
            "wheel.F": F}


def loop(t, params: Optional[Mapping[str, float]] = None) -> Dict[str, np.ndarray]:
    """The algebraic loop S1: x' = -x + u1, y1 = x + alpha u1; S2: y2 = beta u2; wired
    u1 = y2, u2 = y1. Then u1 = beta (x + alpha u1), so u1 = beta x / (1 - alpha beta) and
    x' = (-1 + beta / (1 - alpha beta)) x: x = x0 exp((-1 + beta/(1 - alpha beta)) t);
    y1 = x / (1 - alpha beta), y2 = beta y1. Needs alpha beta != 1."""
    p = _params(LOOP, params)
    g = p["alpha"] * p["beta"]
    if g == 1.0:
        raise ValueError("alpha * beta = 1: the loop has no solution")
    t = np.asarray(t, dtype=float)
    x = p["x_start"] * np.exp((-1.0 + p["beta"] / (1.0 - g)) * t)
    y1 = x / (1.0 - g)
    return {"s1.x": x, "s1.y": y1, "s2.y": p["beta"] * y1}


def linloop(params: Optional[Mapping[str, float]] = None) -> Dict[str, float]:
    """The fixed point of the linear loop A: y_a = a0 + a1 u_a, B: y_b = c0 + c1 u_b, wired
    u_a = y_b, u_b = y_a: y_a = (a0 + a1 c0) / (1 - a1 c1), y_b = c0 + c1 y_a. With the
    defaults (x1 = y_a = 1 - x3, x3 = y_b = (1 - x1)/2): x1 = 1, x3 = 0."""
    p = _params(LINLOOP, params)
    den = 1.0 - p["a1"] * p["c1"]
    if den == 0.0:
        raise ValueError("a1 * c1 = 1: the loop has no unique solution")
    ya = (p["a0"] + p["a1"] * p["c0"]) / den
    return {"a.y": ya, "b.y": p["c0"] + p["c1"] * ya}
