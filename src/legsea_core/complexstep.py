"""Exact partial derivatives by complex step through the core's evaluations (layer 1, standard library only).

For a function y(u) that is real-analytic where it is evaluated,

    y(u + i eps du) = y(u) + i eps (dy/du) du + O(eps^2),

so Im y(u + i eps du) / eps is the directional derivative (dy/du) du with no subtraction: with
eps = 1e-100 it is exact to rounding (Squire & Trapp, SIAM Review 40, 1998). The functions a
complex step goes through (:func:`legsea_core.controller.evaluate`, :func:`legsea_core.geometry.kernel`,
:func:`~legsea_core.geometry.gravity_term`, :func:`legsea_core.adaptation.error_signal` and
:func:`~legsea_core.adaptation.modify`, :func:`legsea_core.prefilter.command`) are written once over
a number type, as the C controller's evaluation is (src/controller_fmu/legsea_mrac_eval.h):

- their elementary functions come from a namespace argument ``m``: the module :mod:`math` for
  floats (the default: the evaluation the FMUs serve, the same operations in the same order), or
  :data:`COMPLEX` for the complex-step twin (``cmath``'s ``sin``, ``cos``, ``sqrt``, and ``fabs``
  the analytic continuation of the branch |x| is on);
- every comparison on a value that can carry the seed (the dead zone's edges, sign(s), a
  projection switching) is taken on its real part (``x.real``, the float itself for a float),
  so the complex twin is on the branch the float evaluation is on, and at a kink its derivative
  is that of that branch (one-sided).

:func:`directional` is the one call the FMUs' ``directional`` declarations make.
"""
from __future__ import annotations

import cmath
from types import SimpleNamespace
from typing import Callable, List, Sequence

EPS = 1e-100


def _fabs(z: complex) -> complex:
    """|x| continued analytically from the branch of the real part: -z where Re z < 0, else z."""
    return -z if z.real < 0.0 else z


# the complex twin of the math functions the core's evaluations use
COMPLEX = SimpleNamespace(sin=cmath.sin, cos=cmath.cos, sqrt=cmath.sqrt, fabs=_fabs)


def directional(f: Callable[[Sequence[complex]], Sequence], u: Sequence[float], du: Sequence[float]) -> List[float]:
    """(dy/du) du of ``f`` (its outputs as a sequence; ``f`` evaluated over :data:`COMPLEX`) at ``u``,
    by one complex evaluation at u + i EPS du. Outputs that do not depend on ``u`` (floats) give 0."""
    z = [complex(a, EPS * d) for a, d in zip(u, du)]
    return [v.imag / EPS for v in f(z)]
