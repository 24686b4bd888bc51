"""Command prefilter of the tracking mode (docs/model.md, "Tracking mode").

With the reference model of Eq. (34) in companion form,
A_m = [[0, 1], [-a0, -a1]], B_m = [0, b], driving it with

    r_c = (r'' + a1 r' + a0 r) / b

makes X_m = (r, r') a solution of X_m' = A_m X_m + B_m r_c: the reference
model reproduces the gait instead of lagging it (x_m1 - r then obeys the
homogeneous A_m dynamics and decays from its initial value). The controller's
v_x' (Eq. 54) needs r_c' = (r''' + a1 r'' + a0 r') / b, and v_x'' (in v_1',
Eq. 58) r_c'' = (r'''' + a1 r''' + a0 r'') / b; the gait reference provides
r''' and r'''' is the backward difference of r''' over the sample interval
(zero before a previous sample exists).

Plain ``math`` only (layer 1).
"""
from __future__ import annotations

from typing import Tuple

TRACKING_MODES = ("off", "prefilter")


def coefficients(Am, Bm) -> Tuple[float, float, float]:
    """(a0, a1, b) of a companion-form reference model; ValueError otherwise."""
    (a11, a12), (a21, a22) = Am
    if a11 != 0.0 or a12 != 1.0 or Bm[0] != 0.0 or Bm[1] == 0.0:
        raise ValueError("tracking mode needs A_m = [[0, 1], [-a0, -a1]] and B_m = [0, b] with b != 0, "
                         f"got Am={Am!r}, Bm={Bm!r}")
    return -a21, -a22, Bm[1]


def command(coef: Tuple[float, float, float], r: float, r_d: float, r_dd: float, r_ddd: float,
            r_dddd: float) -> Tuple[float, float, float]:
    """(r_c, r_c', r_c'') from r and its first four time derivatives."""
    a0, a1, b = coef
    return ((r_dd + a1 * r_d + a0 * r) / b, (r_ddd + a1 * r_dd + a0 * r_d) / b,
            (r_dddd + a1 * r_ddd + a0 * r_dd) / b)
