"""MRAC with back-stepping (Section 3): reference model, adaptive law, control.

The controller is a sampled-data system. Per sample it reads the inputs
(r, r', r'', x1, x2, z1, z2), computes U_eq from its state and the inputs
(direct feedthrough), and on :func:`step` advances its own state over the
communication step by forward Euler with the inputs held:

- reference model X_m' = A_m X_m + B_m r, Eq. (34);
- adaptive gains K_x' = -gamma_x X e^T P B, K_r' = -gamma_r r e^T P B,
  Theta' = -gamma_theta Phi(X) e^T P B, Eq. (45), e = X - X_m (Eq. 39);
- MRAC law v_x = K_x^T X + K_r r + Theta^T Phi(X), Eq. (35), Phi = [sin x1, 1];
- pseudo-control v_1 = v_x' - 2 e^T P B Lambda - k1 (z1 - v_x), Eq. (54);
- control U_eq = G [-f2 + v_1' - k2 (z2 - v_1) - (z1 - v_x)], Eq. (58),
  1/g2 = G (Eq. 55), f2 of Eq. (30) or of Eq. (55).

The time derivatives v_x', v_1', G', G'' are computed analytically by the
chain rule (docs/model.md, "Implicit terms"); they need phi'' and phi''',
phi'' by default from a backward difference of the measured x2
(``difference``; ``filtered`` adds a low pass), or from the controller's
*nominal* plant model (``model``, Eq. 28 with tau_D = 0), chosen by
``ControllerParams.derivative_mode``; phi''' from the nominal model's time
derivative. docs/model.md says why the default measures phi''.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, NamedTuple, Optional, Sequence, Tuple

from . import adaptation, complexstep, prefilter
from .geometry import gravity_term, kernel
from .lyapunov import solve_lyapunov  # noqa: F401  (public name: legsea_core.controller.solve_lyapunov)
from .params import ControllerParams, Matrix2, PlantConstants

# input indices
R, R_DOT, R_DDOT, X1, X2, Z1, Z2 = range(7)
INPUT_NAMES = ("r", "r_dot", "r_ddot", "x1", "x2", "z1", "z2")
# r_dddot (tracking mode only), appended so that the indices above stay; 7 inputs are accepted
R_DDDOT = 7
INPUT_NAMES = INPUT_NAMES + ("r_dddot",)

# state indices
XM1, XM2, KX1, KX2, KR, TH1, TH2, MEM_X2, MEM_VALID, FILT_X2DOT, FILT_PENDING, DT = range(12)
STATE_NAMES = ("xm1", "xm2", "Kx1", "Kx2", "Kr", "Theta1", "Theta2",
               "mem_x2", "mem_valid", "filt_x2dot", "filt_pending", "dt")
# previous r_dddot, for the backward difference (4th derivative of r) of the tracking mode (appended)
MEM_R3 = 12
STATE_NAMES = STATE_NAMES + ("mem_r3",)


@dataclass(frozen=True)
class ControllerConstants:
    """Resolved constants: P B, Lambda = 1/(m d3^2) (Section 3.1) and the nominal plant."""
    params: ControllerParams
    nominal: PlantConstants
    PB: Tuple[float, float]
    Lam: float
    P: Matrix2
    robust: Optional[adaptation.Robust] = None           # None: the laws of Eq. (45)
    track: Optional[Tuple[float, float, float]] = None   # (a0, a1, b) in tracking mode


def constants(p: ControllerParams) -> ControllerConstants:
    nominal = p.nominal.derived()
    P = p.lyapunov_P()
    return ControllerConstants(params=p, nominal=nominal, PB=(P[0][1], P[1][1]),
                               Lam=1.0 / nominal.J, P=P, robust=adaptation.from_params(p),
                               track=prefilter.coefficients(p.Am, p.Bm) if p.tracking != "off" else None)


def ideal_gains(nominal: PlantConstants, Am: Matrix2, Bm: Tuple[float, float]) -> Tuple[float, ...]:
    """theta* = (Kx1*, Kx2*, Kr*, Theta1*, Theta2*): the gains with which the torque v_x of Eq. (35)
    makes the nominal link, Eq. (28) with tau_SEA = v_x and tau_D = 0, J x2' = -D x2 - m g d3 sin x1 + v_x,
    equal to the reference model's second row, Eq. (34), x2' = a21 x1 + a22 x2 + b2 r (matching
    conditions, Ioannou & Sun 1996 Sec. 6.3): Kx1 = J a21, Kx2 = D + J a22, Kr = J b2, Theta1 = m g d3,
    Theta2 = 0. Needs Am's first row (0, 1) and b1 = 0 (x1' = x2, as the plant's)."""
    (a11, a12), (a21, a22) = Am
    if (a11, a12, Bm[0]) != (0.0, 1.0, 0.0):
        raise ValueError("ideal gains need A_m = [[0, 1], [a21, a22]] and B_m = [0, b2]")
    J = nominal.J
    return (J * a21, nominal.D + J * a22, J * Bm[1], nominal.m * nominal.g * nominal.d3, 0.0)


def initial_state(p: ControllerParams) -> List[float]:
    return [p.xm0[0], p.xm0[1], p.Kx0[0], p.Kx0[1], p.Kr0, p.Theta0[0], p.Theta0[1],
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0]


class ControllerOutputs(NamedTuple):
    U_eq: float
    v_x: float
    v_1: float
    xm1: float
    xm2: float
    e1: float
    e2: float
    Kx1: float
    Kx2: float
    Kr: float
    Theta1: float
    Theta2: float


class _Eval(NamedTuple):
    out: ControllerOutputs
    dstate: Tuple[float, ...]   # derivatives of xm1, xm2, Kx1, Kx2, Kr, Th1, Th2
    x2dot: float                # phi'' estimate used
    v_x_dot: float              # analytic time derivative of v_x (Eq. 54 needs it)
    v_1_dot: float              # analytic time derivative of v_1 (Eq. 58 needs it)
    f2: float                   # f2 of Eq. (30) or (55); z1'' = f2 + U_eq / G


def evaluate(cc: ControllerConstants, s: Sequence[float], u: Sequence[float], h: float, m=math) -> _Eval:
    """Outputs and state derivatives at the current sample.

    ``h`` is the sample interval for the difference estimate of phi'' before
    the first step; after it the interval is the last step (state ``dt``), the
    time between the two samples differenced. An interval below
    ``derivative_min_step`` holds the last estimate. Ignored in
    ``model`` mode and while no previous sample exists.
    Written out scalar by scalar: this is the hot path of the co-simulation.

    Written once over a number type (legsea_core.complexstep): ``m`` is :mod:`math` for float
    inputs (the FMU's outputs) or ``complexstep.COMPLEX`` for inputs u + i eps du (the exact
    derivatives of the outputs with respect to the inputs, :func:`directional`); the branches
    here are on the state and ``h`` only, those on values that carry the seed are in
    ``adaptation`` (on the real parts).
    """
    p = cc.params
    c = cc.nominal
    r, rd, rdd, x1, x2, z1, z2 = u[0], u[1], u[2], u[3], u[4], u[5], u[6]
    # the backward differences span the last step (state dt), not the step about to be taken;
    # ``h`` only before the first step (docs/model.md, "Tiny steps")
    if s[DT] > 0.0:
        h = s[DT]
    hold = h < p.derivative_min_step   # a remnant step: hold the last estimate, never divide by it
    # ---- tracking-mode hook (legsea_core.prefilter): from here on r is the command r_c ----
    if cc.track is not None:
        r4 = (u[R_DDDOT] - s[MEM_R3]) / h if (s[MEM_VALID] > 0.5 and h > 0.0 and not hold) else 0.0
        r, rd, rdd = prefilter.command(cc.track, r, rd, rdd, u[R_DDDOT], r4)
    # ---- end of the tracking-mode hook ----
    xm1, xm2 = s[XM1], s[XM2]
    kx1, kx2, kr, t1, t2 = s[KX1], s[KX2], s[KR], s[TH1], s[TH2]
    PB0, PB1 = cc.PB
    Lam = cc.Lam
    sx, cx = m.sin(x1), m.cos(x1)
    mgd = c.m * c.g * c.d3

    # phi'' from the nominal model, Eq. (28) with tau_D = 0, or from the measured x2
    x2dot = (-c.D * x2 - mgd * sx + z1) / c.J
    mode = p.derivative_mode
    if mode != "model" and s[MEM_VALID] > 0.5 and h > 0.0 and hold:
        if s[DT] > 0.0:            # the estimate of the last step (equal to the filter state after latch)
            x2dot = s[FILT_PENDING]
    elif mode != "model" and s[MEM_VALID] > 0.5 and h > 0.0:
        raw = (x2 - s[MEM_X2]) / h
        if mode == "difference":
            x2dot = raw
        else:  # filtered: first-order low pass, time constant derivative_tau
            f = s[FILT_X2DOT]
            x2dot = f + h / (p.derivative_tau + h) * (raw - f)
    # phi''' from the time derivative of Eq. (28)
    x2ddot = (-c.D * x2dot - mgd * cx * x2 + z2) / c.J

    # reference model, Eq. (34): X_m' (enough for e' and sig'; no higher derivative is needed)
    (a11, a12), (a21, a22) = p.Am
    b1, b2 = p.Bm
    xmd1 = a11 * xm1 + a12 * xm2 + b1 * r
    xmd2 = a21 * xm1 + a22 * xm2 + b2 * r

    # tracking error, Eq. (39), and sig = e^T P B with its derivative
    e1, e2 = x1 - xm1, x2 - xm2
    sig = PB0 * e1 + PB1 * e2
    sig_d = PB0 * (x2 - xmd1) + PB1 * (x2dot - xmd2)

    # ---- robust-adaptation hook 1 (legsea_core.adaptation): the error the laws use ----
    rb = cc.robust
    sa, sa_d = (sig, sig_d) if rb is None else adaptation.error_signal(rb, sig, sig_d)
    # ---- end of hook 1 (sa is sig itself for the paper's laws) ----

    # adaptation laws, Eq. (45) (theta' = -Gamma psi sig), and their derivatives
    (gx11, gx12), (gx21, gx22) = p.gamma_x
    (gt11, gt12), (gt21, gt22) = p.gamma_theta
    gr = p.gamma_r
    kx1_d = -(gx11 * x1 + gx12 * x2) * sa
    kx2_d = -(gx21 * x1 + gx22 * x2) * sa
    kr_d = -gr * r * sa
    t1_d = -(gt11 * sx + gt12) * sa
    t2_d = -(gt21 * sx + gt22) * sa
    # d/dt (psi sig) for psi = (x1, x2, r, sin x1, 1)
    q1 = x2 * sa + x1 * sa_d
    q2 = x2dot * sa + x2 * sa_d
    q4 = cx * x2 * sa + sx * sa_d
    kx1_dd = -(gx11 * q1 + gx12 * q2)
    kx2_dd = -(gx21 * q1 + gx22 * q2)
    kr_dd = -gr * (rd * sa + r * sa_d)
    t1_dd = -(gt11 * q4 + gt12 * sa_d)
    t2_dd = -(gt21 * q4 + gt22 * sa_d)
    # ---- robust-adaptation hook 2 (legsea_core.adaptation): leakage and projection ----
    if rb is not None:
        (kx1_d, kx2_d, kr_d, t1_d, t2_d), (kx1_dd, kx2_dd, kr_dd, t1_dd, t2_dd) = adaptation.modify(
            rb, (kx1, kx2, kr, t1, t2), (kx1_d, kx2_d, kr_d, t1_d, t2_d),
            (kx1_dd, kx2_dd, kr_dd, t1_dd, t2_dd), sa, sa_d, m)
    # ---- end of hook 2 ----
    a = p.adaptation_scale   # 1: the laws as above; 0: non-adaptive back-stepping (fixed gains)
    if a != 1.0:
        kx1_d, kx2_d, kr_d, t1_d, t2_d = a * kx1_d, a * kx2_d, a * kr_d, a * t1_d, a * t2_d
        kx1_dd, kx2_dd, kr_dd, t1_dd, t2_dd = a * kx1_dd, a * kx2_dd, a * kr_dd, a * t1_dd, a * t2_dd

    # MRAC law, Eq. (35): v_x = theta . psi, and its first two time derivatives
    p4d = cx * x2
    p4dd = -sx * x2 * x2 + cx * x2dot
    v_x = kx1 * x1 + kx2 * x2 + kr * r + t1 * sx + t2
    v_x_d = (kx1_d * x1 + kx2_d * x2 + kr_d * r + t1_d * sx + t2_d
             + kx1 * x2 + kx2 * x2dot + kr * rd + t1 * p4d)
    v_x_dd = (kx1_dd * x1 + kx2_dd * x2 + kr_dd * r + t1_dd * sx + t2_dd
              + 2.0 * (kx1_d * x2 + kx2_d * x2dot + kr_d * rd + t1_d * p4d)
              + kx1 * x2dot + kx2 * x2ddot + kr * rdd + t1 * p4dd)

    # back-stepping, Eq. (54) and its derivative
    v_1 = v_x_d - 2.0 * sig * Lam - p.k1 * (z1 - v_x)
    v_1_d = v_x_dd - 2.0 * sig_d * Lam - p.k1 * (z2 - v_x_d)

    # G, G', G'' (Eq. 24) and F_R/m_C (Eq. 9) of the nominal geometry, in one pass
    L, _, _, sd, _, G0, G1, G2 = kernel(c, x1, 2, m)
    grav = gravity_term(c, sx, L, sd)
    Gd = G1 * x2
    Gdd = G2 * x2 * x2 + G1 * x2dot

    # f2 of Eq. (30) (default) or Eq. (55)
    if p.f2_mode == "eq30":
        f2 = (-z2 * (2.0 * Gd + c.zeta * G0)
              - z1 * (Gdd + c.omega2 * G0 + c.zeta * Gd) - grav) / G0
    else:
        f2 = (-2.0 * z2 * Gd - z1 * (Gdd + c.omega2 * G0) - grav) / G0
    # final law, Eq. (58), with 1/g2 = G
    U = G0 * (-f2 + v_1_d - p.k2 * (z2 - v_1) - (z1 - v_x))

    out = ControllerOutputs(U, v_x, v_1, xm1, xm2, e1, e2, kx1, kx2, kr, t1, t2)
    return _Eval(out, (xmd1, xmd2, kx1_d, kx2_d, kr_d, t1_d, t2_d), x2dot, v_x_d, v_1_d, f2)


def directional(cc: ControllerConstants, s: Sequence[float], u: Sequence[float], h: float,
                du: Sequence[float]) -> List[float]:
    """(d outputs / d inputs) du at the state ``s``, inputs ``u`` and sample interval ``h``: the outputs
    of :func:`evaluate` (Eqs. (35), (39), (54), (58)) differentiated exactly by complex step through the
    same function (legsea_core.complexstep); U_eq, v_x, v_1, e1, e2 depend on the inputs, the reference
    model's state and the gains (the other outputs) do not."""
    return complexstep.directional(lambda z: evaluate(cc, s, z, h, complexstep.COMPLEX).out, u, du)


def outputs(cc: ControllerConstants, s: Sequence[float], u: Sequence[float]) -> ControllerOutputs:
    """Outputs at the current inputs, using the last step size as sample interval."""
    return evaluate(cc, s, u, s[DT]).out


def step(cc: ControllerConstants, s: Sequence[float], u: Sequence[float], h: float) -> List[float]:
    """Advance the controller state over a communication step ``h`` (forward Euler)."""
    return step_with(cc, s, h, evaluate(cc, s, u, h))


def step_with(cc: ControllerConstants, s: Sequence[float], h: float, ev: _Eval) -> List[float]:
    """:func:`step` from ``evaluate(cc, s, u, h)`` already made (the FMU reuses it)."""
    new = list(s)
    for i, d in enumerate(ev.dstate):
        new[i] = s[i] + h * d
    # ---- projection hook (legsea_core.adaptation): the integrated gains stay in their box ----
    if cc.robust is not None and cc.robust.project:
        new[KX1:TH2 + 1] = adaptation.clip(cc.robust, new[KX1:TH2 + 1])
    # ---- end of the projection hook ----
    new[FILT_PENDING] = ev.x2dot   # becomes the filter state at the next latch
    new[DT] = h
    return new


def latch(s: Sequence[float], previous_inputs: Sequence[float]) -> List[float]:
    """Remember the previous sample (the inputs before a new sample is set).

    Called once per sample, before the new inputs overwrite the old ones;
    it feeds the backward difference of x2 (``difference``/``filtered``).
    """
    new = list(s)
    new[MEM_X2] = previous_inputs[X2]
    if len(previous_inputs) > R_DDDOT:   # r_dddot memory of the tracking mode
        new[MEM_R3] = previous_inputs[R_DDDOT]
    new[FILT_X2DOT] = s[FILT_PENDING]
    new[MEM_VALID] = 1.0
    return new
