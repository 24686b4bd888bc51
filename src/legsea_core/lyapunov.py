"""The Lyapunov equation of Eq. (40), 2x2 in closed form (used by params and controller).

Its own module so that ``params`` (which solves P from Q) and ``controller`` do not
import each other.
"""
from __future__ import annotations

from typing import Tuple

Matrix2 = Tuple[Tuple[float, float], Tuple[float, float]]


def solve_lyapunov(Am: Matrix2, Q: Matrix2) -> Matrix2:
    """Solve Am^T P + P Am = -Q for symmetric P (Eq. 40), 2x2 in closed form.

    Unknowns (p11, p12, p22) satisfy the 3x3 linear system
    2 a p11 + 2 c p12 = -q11; b p11 + (a + d) p12 + c p22 = -q12;
    2 b p12 + 2 d p22 = -q22, with Am = [[a, b], [c, d]].
    """
    (a, b), (c, d) = Am
    M = [[2 * a, 2 * c, 0.0], [b, a + d, c], [0.0, 2 * b, 2 * d]]
    y = [-Q[0][0], -0.5 * (Q[0][1] + Q[1][0]), -Q[1][1]]
    # Gaussian elimination with partial pivoting
    for col in range(3):
        piv = max(range(col, 3), key=lambda r: abs(M[r][col]))
        if abs(M[piv][col]) < 1e-14:
            raise ValueError("Lyapunov equation is singular for this Am")
        M[col], M[piv] = M[piv], M[col]
        y[col], y[piv] = y[piv], y[col]
        for r in range(col + 1, 3):
            f = M[r][col] / M[col][col]
            for k in range(col, 3):
                M[r][k] -= f * M[col][k]
            y[r] -= f * y[col]
    p = [0.0, 0.0, 0.0]
    for r in (2, 1, 0):
        p[r] = (y[r] - sum(M[r][k] * p[k] for k in range(r + 1, 3))) / M[r][r]
    return ((p[0], p[1]), (p[1], p[2]))
