"""Cascade PID for the SEA-driven leg: the classical alternative the paper's introduction names.

Same inputs as the MRAC controller (r, r', r'', x1, x2, z1, z2) and output U_eq.

- Target: by default the output of the same reference model as the MRAC
  (Eq. 34, ``track="reference_model"``), so both controllers are asked for the
  same motion; ``track="reference"`` follows r itself.
- Outer loop, joint angle -> torque demand [N.m]:
  tau_ref = Kp_a e + Ki_a int(e) + Kd_a e' + g_ff m g d3 sin(x1),
  e = theta_d - x1, e' = theta_d' - x2 (no differentiation of a measurement),
  limited to +-tau_max.
- Inner loop, SEA torque -> U_eq. At rest with U_eq = 0 the spring holds the
  gravity torque (docs/model.md), and U_eq shifts the torque by U_eq / (G omega^2),
  so with k_u = G(x1) omega^2 of the nominal model (negative):
  U_eq = k_u [(tau_ref - m g d3 sin x1) + Kp_t e_t + Ki_t int(e_t) - Kd_t z2],
  e_t = tau_ref - z1, derivative on the measured torque rate, limited to +-U_max.
- Anti-windup by conditional integration: an integrator stops while its
  loop's output is saturated in the direction of its error.

Integrators and the reference model advance by forward Euler per sample, like
the MRAC controller's states.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, NamedTuple, Sequence

from .geometry import G
from .params import Matrix2, PlantParams, Vector2, _Validated, _check_matrix, _check_number, _check_vector, _meta
from .errors import ParameterError

TRACKS = ("reference_model", "reference")

XM1, XM2, I_ANGLE, I_TORQUE = range(4)
STATE_NAMES = ("xm1", "xm2", "I_angle", "I_torque")


@dataclass(frozen=True)
class PidParams(_Validated):
    Kp_angle: float = field(default=8.0, metadata=_meta("N.m/rad", "angle loop proportional gain"))
    Ki_angle: float = field(default=40.0, metadata=_meta("N.m/(rad.s)", "angle loop integral gain"))
    Kd_angle: float = field(default=0.1, metadata=_meta("N.m.s/rad", "angle loop derivative gain"))
    Kp_torque: float = field(default=1.0, metadata=_meta("1", "torque loop proportional gain"))
    Ki_torque: float = field(default=60.0, metadata=_meta("1/s", "torque loop integral gain"))
    Kd_torque: float = field(default=0.003, metadata=_meta("s", "torque loop derivative gain (on z2)"))
    gravity_ff: float = field(default=1.0, metadata=_meta("1", "weight of the gravity feed-forward, 0..1"))
    tau_max: float = field(default=5.0, metadata=_meta("N.m", "limit of the torque demand"))
    U_max: float = field(default=200.0, metadata=_meta("m/s2", "limit of U_eq"))
    track: str = field(default="reference_model", metadata=_meta(
        "", "follow 'reference_model' (Eq. 34, as the MRAC) or 'reference' r"))
    Am: Matrix2 = field(default=((0.0, 1.0), (-6.0, -4.0)), metadata=_meta("1", "reference model A_m (Eq. 34)"))
    Bm: Vector2 = field(default=(0.0, 6.0), metadata=_meta("1", "reference model B_m (Eq. 34)"))
    xm0: Vector2 = field(default=(0.0, 0.0), metadata=_meta(("rad", "rad/s"), "reference model initial state",
                                                            variability="fixed"))
    nominal: PlantParams = field(default_factory=PlantParams, metadata=_meta(
        "", "nominal plant model", prefix="controller's nominal "))

    def __post_init__(self):
        for name in ("Kp_angle", "Ki_angle", "Kd_angle", "Kp_torque", "Ki_torque", "Kd_torque"):
            object.__setattr__(self, name, _check_number(name, getattr(self, name), nonnegative=True))
        object.__setattr__(self, "gravity_ff", _check_number("gravity_ff", self.gravity_ff, nonnegative=True))
        object.__setattr__(self, "tau_max", _check_number("tau_max", self.tau_max, positive=True))
        object.__setattr__(self, "U_max", _check_number("U_max", self.U_max, positive=True))
        if self.track not in TRACKS:
            raise ParameterError(f"`track` must be one of {TRACKS}, got {self.track!r}")
        object.__setattr__(self, "Am", _check_matrix("Am", self.Am))
        object.__setattr__(self, "Bm", _check_vector("Bm", self.Bm))
        object.__setattr__(self, "xm0", _check_vector("xm0", self.xm0))
        if not isinstance(self.nominal, PlantParams):
            raise ParameterError(f"`nominal` must be a PlantParams, got {type(self.nominal).__name__}")


@dataclass(frozen=True)
class PidConstants:
    """Resolved PID constants (``kc`` in the functions below; ``pc`` is the plant's elsewhere)."""
    params: PidParams
    nominal: object   # PlantConstants


def constants(p: PidParams) -> PidConstants:
    return PidConstants(p, p.nominal.derived())


def initial_state(p: PidParams) -> List[float]:
    return [p.xm0[0], p.xm0[1], 0.0, 0.0]


class PidOutputs(NamedTuple):
    U_eq: float
    tau_ref: float
    xm1: float
    xm2: float
    e1: float          # x1 - xm1, as the MRAC controller's
    e2: float
    I_angle: float
    I_torque: float


class _Eval(NamedTuple):
    out: PidOutputs
    dstate: tuple


def evaluate(kc: PidConstants, s: Sequence[float], u: Sequence[float]) -> _Eval:
    p, c = kc.params, kc.nominal
    r, rd, x1, x2, z1, z2 = u[0], u[1], u[3], u[4], u[5], u[6]
    xm1, xm2 = s[XM1], s[XM2]
    (a11, a12), (a21, a22) = p.Am
    xmd1 = a11 * xm1 + a12 * xm2 + p.Bm[0] * r
    xmd2 = a21 * xm1 + a22 * xm2 + p.Bm[1] * r
    if p.track == "reference_model":
        th, thd = xm1, xm2
    else:
        th, thd = r, rd
    e, ed = th - x1, thd - x2
    tau_grav = c.m * c.g * c.d3 * math.sin(x1)
    raw = p.Kp_angle * e + p.Ki_angle * s[I_ANGLE] + p.Kd_angle * ed + p.gravity_ff * tau_grav
    tau_ref = max(-p.tau_max, min(p.tau_max, raw))
    et = tau_ref - z1
    k_u = G(c, x1) * c.omega2
    U_raw = k_u * ((tau_ref - tau_grav) + p.Kp_torque * et + p.Ki_torque * s[I_TORQUE] - p.Kd_torque * z2)
    U = max(-p.U_max, min(p.U_max, U_raw))
    # conditional integration: hold an integrator that would push further into its limit
    ia = 0.0 if (raw != tau_ref and e * raw > 0) else e
    sat_dir = U_raw - U
    it = 0.0 if (sat_dir != 0 and (k_u * et) * sat_dir > 0) else et
    out = PidOutputs(U, tau_ref, xm1, xm2, x1 - xm1, x2 - xm2, s[I_ANGLE], s[I_TORQUE])
    return _Eval(out, (xmd1, xmd2, ia, it))


def outputs(kc: PidConstants, s: Sequence[float], u: Sequence[float]) -> PidOutputs:
    return evaluate(kc, s, u).out


def step(kc: PidConstants, s: Sequence[float], u: Sequence[float], h: float) -> List[float]:
    return step_with(s, h, evaluate(kc, s, u))


def step_with(s: Sequence[float], h: float, ev: _Eval) -> List[float]:
    """:func:`step` from an evaluation at (s, u) already made (the FMU reuses its output evaluation)."""
    return [s[i] + h * d for i, d in enumerate(ev.dstate)]


def latch(s: Sequence[float], previous_inputs: Sequence[float]) -> List[float]:
    """No memory of past samples is needed (same interface as the MRAC controller)."""
    return list(s)
