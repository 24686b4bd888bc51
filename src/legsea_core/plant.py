"""Leg + SEA plant: right-hand side, RK4 integration, outputs.

State ``x`` (indices below): link angle phi, its rate, spring deflection
Delta = x_C - x_0 (Eq. 22) and its rate. Inputs ``u``: the SEA control
U_eq (Eq. 22, units m/s^2 after the scaling of Eqs. 19-21) and the
disturbance torque tau_D (Eq. 1).

Equations:
- link, Eq. (28) (= Eq. (5) with Eq. (23)):
  phi'' = (-D phi' - m g d3 sin phi + tau_D + tau_SEA) / (m d3^2)
- SEA, Eq. (22) with F_R of Eq. (9):
  Delta'' = U_eq - F_R/m_C - zeta Delta' - omega^2 Delta, omega^2 = k / m_C
- torque from deflection, Eqs. (23)-(24): tau_SEA = Delta / G(phi),
  and its rate from Eq. (25): tau_SEA' = (Delta' - tau_SEA G' phi') / G.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Sequence, Tuple

from .errors import ParameterError
from .geometry import G_derivatives, kernel
from .params import PlantConstants
from .supply import Supply, supplied_input

# state indices
PHI, PHI_DOT, DELTA, DELTA_DOT = 0, 1, 2, 3
STATE_NAMES = ("phi", "phi_dot", "delta", "delta_dot")
# input indices
U_EQ, TAU_D = 0, 1
INPUT_NAMES = ("U_eq", "tau_D")


def rhs(t: float, x: Sequence[float], u: Sequence[float], c: PlantConstants,
        supply: Supply = None) -> Tuple[float, float, float, float]:
    """dx/dt = f(t, x, u, p): Eqs. (28), (22), (9), (23). ``t`` is unused (autonomous).
    ``supply`` (U_v_max, U_v_scale) limits the motor voltage (legsea_core.supply, Eqs. 19-22);
    None: U_eq as given."""
    phi, w, dl, dld = x[0], x[1], x[2], x[3]
    u_eq = u[0] if supply is None else supplied_input(c, phi, w, u[0], supply)
    L, sd = kernel(c, phi, 0)                                                   # Eqs. (10), (3)
    arm = c.d6 * c.d7 * sd / L                                                  # Eq. (4)
    tau = -c.k * dl * arm                                                       # Eq. (23)
    sphi = math.sin(phi)
    phi_dd = (-c.D * w - c.m * c.g * c.d3 * sphi + u[1] + tau) / c.J            # Eq. (28)
    fr_over_mc = (c.m / c.m_C) * c.g * c.d3 * sphi / arm                         # Eq. (9) / m_C
    dl_dd = u_eq - fr_over_mc - c.zeta * dld - c.omega2 * dl                    # Eq. (22)
    return w, phi_dd, dld, dl_dd


def rk4_step(x: Sequence[float], u: Sequence[float], c: PlantConstants, t: float, h: float,
             supply: Supply = None):
    """One classical Runge-Kutta step of :func:`rhs` with ``u`` held (zero-order hold)."""
    x0, x1, x2, x3 = x[0], x[1], x[2], x[3]
    h2 = 0.5 * h
    a0, a1, a2, a3 = rhs(t, x, u, c, supply)
    b0, b1, b2, b3 = rhs(t + h2, (x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2, x3 + h2 * a3), u, c, supply)
    c0, c1, c2, c3 = rhs(t + h2, (x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2, x3 + h2 * b3), u, c, supply)
    d0, d1, d2, d3 = rhs(t + h, (x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3), u, c, supply)
    h6 = h / 6.0
    return [x0 + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0), x1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            x2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2), x3 + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)]



MAX_SUBSTEPS = 100_000   # per communication step: beyond it a run would hang, not compute
MAX_TOTAL_STEPS = 10 ** 8  # per experiment (about 10 min of RK4 here): refused at initialization


def check_experiment(max_internal_step: float, start: float, stop) -> None:
    """Refuse, at initialization, an experiment that would need more than MAX_TOTAL_STEPS RK4 steps."""
    if stop is None or not stop > start:
        return
    n = (stop - start) / max_internal_step
    if not n <= MAX_TOTAL_STEPS:
        from .errors import ParameterError
        raise ParameterError(f"`max_internal_step` = {max_internal_step!r} would need {n:.3g} RK4 steps "
                             f"over the experiment [{start!r}, {stop!r}] s (at most {MAX_TOTAL_STEPS:.0e}); "
                             "use a larger max_internal_step")


def substeps(step: float, max_internal_step: float) -> int:
    """Number of equal RK4 substeps so that none exceeds ``max_internal_step``
    (refused beyond MAX_SUBSTEPS with a ParameterError naming both values)."""
    n = step / max_internal_step
    if not n <= MAX_SUBSTEPS:
        from .errors import ParameterError
        raise ParameterError(f"`max_internal_step` = {max_internal_step!r} would need {n:.3g} RK4 substeps "
                             f"per communication step of {step!r} s (at most {MAX_SUBSTEPS}); "
                             "use a larger max_internal_step")
    return max(1, int(math.ceil(n - 1e-9)))


def advance(x: Sequence[float], u: Sequence[float], c: PlantConstants, t: float,
            step: float, max_internal_step: float, supply: Supply = None):
    """Integrate over one communication step of any size with inputs held (``supply``: :func:`rhs`)."""
    n = substeps(step, max_internal_step)
    h = step / n
    for i in range(n):
        try:
            x = rk4_step(x, u, c, t + i * h, h, supply)
        except (ValueError, OverflowError, ZeroDivisionError) as exc:
            # the state left the floats (math.sin(inf) is 'math domain error'): name what makes
            # the dynamics too fast for the substep, RK4 being stable for |lambda h| < 2.785
            raise ParameterError(
                f"the plant's state is not finite in the substep from t={t + i * h:.6g} s ({exc}): the link's "
                f"damping D/J = {c.D / c.J:.3g} 1/s (D = {c.D:g}, J = m d3^2 = {c.J:.3g} kg m^2) and its "
                f"spring k/m_C = {c.k / c.m_C:.3g} 1/s^2 need a substep below about "
                f"{min(2.785 * c.J / c.D if c.D > 0 else math.inf, 2.8 / math.sqrt(c.k / c.m_C) if c.k > 0 else math.inf):.3g} s; "
                f"max_internal_step is {max_internal_step:g} s") from None
    return x


class PlantOutputs(NamedTuple):
    """Measured outputs of the plant (the controller's x1, x2, z1, z2 and more)."""
    phi: float          # x1, rad
    phi_dot: float      # x2, rad/s
    tau_sea: float      # z1, N.m (Eq. 24)
    tau_sea_dot: float  # z2, N.m/s (Eq. 25)
    delta: float        # spring deflection Delta = x_C - x_0, m
    L_sea: float        # SEA length, m (Eq. 10)
    F_sea: float        # SEA force -k Delta, N (Eq. 7)


def outputs(x: Sequence[float], c: PlantConstants) -> PlantOutputs:
    """Outputs from the state: Eqs. (7), (10), (23)-(25), in one pass over the geometry."""
    phi, w, dl, dld = x[0], x[1], x[2], x[3]
    L, _, _, _, _, g0, g1, _ = kernel(c, phi)         # Eqs. (10), (24) and dG/dphi
    tau = dl / g0
    tau_dot = (dld - tau * g1 * w) / g0               # Eq. (25)
    return PlantOutputs(phi, w, tau, tau_dot, dl, L, -c.k * dl)


def initial_state(c: PlantConstants, phi0: float, phi_dot0: float, tau0: float,
                  tau_dot0: float):
    """State from the paper's initial values (x1, x2, z1, z2), Eqs. (24)-(25) forward."""
    g0, g1, _ = G_derivatives(c, phi0)
    return [phi0, phi_dot0, tau0 * g0, tau_dot0 * g0 + tau0 * g1 * phi_dot0]
