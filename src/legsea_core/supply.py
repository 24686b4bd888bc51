"""The motor's supply limit: saturation of the SEA motor's voltage (Eqs. (17)-(22)).

The paper's control input U_eq (Eq. 22) is a scaled voltage: Eq. (19) identifies the motor as
U_v* = 5.68 v0' + 270 v0, Eq. (20) divides by 5.68, U_v = U_v*/5.68 = x0'' + zeta x0', and
Eq. (22) defines U_eq = zeta x_C' - U_v. Back to volts:

    U_v* = 5.68 (zeta x_C' - U_eq)                                   Eqs. (19)-(22)

U_v* is the virtual voltage of Eq. (17), V_IN - (R T_L - L T_L')/K_T: the supply voltage V_IN
less the load-torque term, which the paper's model does not carry (no T_L); we limit U_v*,
i.e. the voltage the motor needs beyond the load term (docs/model.md, "Motor voltage limit").

x_C' is the speed of the SEA's end C along its axis. The model gives x_C no state of its own
(docs/model.md, "The spring never filters the link"); geometrically C moves with the SEA's
length, so we take x_C' = L_SEA'(phi) phi' (Eq. 10 differentiated; ``geometry.kernel``'s L').

With a limit U_v_max > 0, a voltage beyond +-U_v_max is clipped and the plant sees the U_eq that
the clipped voltage gives, U_eq = zeta x_C' - sat(U_v*)/5.68, evaluated in every RK4 stage (the
voltage depends on phi'). U_v_max = 0 (the default) means no limit: the plant sees U_eq as given,
the same floating-point operations as without this module.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Tuple

from .geometry import kernel
from .params import PlantConstants, _check_number, _meta, _Validated

Supply = Optional[Tuple[float, float]]   # (U_v_max, U_v_scale), None = no limit


@dataclass(frozen=True)
class MotorSupply(_Validated):
    """The supply limit of the SEA motor (a plant parameter group; off by default)."""
    U_v_max: float = field(default=0.0, metadata=_meta(
        "V", "supply limit of the motor voltage U_v* (Eqs. 17-19): |U_v*| <= U_v_max; 0 = no limit"))
    U_v_scale: float = field(default=5.68, metadata=_meta(
        "V.s2/m", "volts per unit of U_eq: U_v* = U_v_scale U_v (Eq. 20's 5.68)"))

    def __post_init__(self):
        object.__setattr__(self, "U_v_max", _check_number("U_v_max", self.U_v_max, nonnegative=True))
        object.__setattr__(self, "U_v_scale", _check_number("U_v_scale", self.U_v_scale, positive=True))

    def limit(self) -> Supply:
        """What the plant's right-hand side takes: None without a limit."""
        return (self.U_v_max, self.U_v_scale) if self.U_v_max > 0.0 else None


def xc_rate(c: PlantConstants, phi: float, phi_dot: float) -> float:
    """x_C' = L_SEA'(phi) phi' (Eq. 10 differentiated; the choice of the module docstring)."""
    return kernel(c, phi)[1] * phi_dot


def motor_voltage(c: PlantConstants, phi: float, phi_dot: float, u_eq: float,
                  scale: float = 5.68) -> float:
    """U_v* = scale (zeta x_C' - U_eq), Eqs. (19)-(22), without a limit."""
    return scale * (c.zeta * xc_rate(c, phi, phi_dot) - u_eq)


def applied_voltage(c: PlantConstants, phi: float, phi_dot: float, u_eq: float, supply: Supply,
                    scale: float = 5.68) -> float:
    """The voltage the motor gets: U_v* clipped to +-U_v_max (unclipped without a limit)."""
    if supply is None:
        return motor_voltage(c, phi, phi_dot, u_eq, scale)
    vmax, scale = supply
    v = motor_voltage(c, phi, phi_dot, u_eq, scale)
    return vmax if v > vmax else (-vmax if v < -vmax else v)


def supplied_input(c: PlantConstants, phi: float, phi_dot: float, u_eq: float, supply: Supply) -> float:
    """The U_eq the SEA sees (Eq. 22) when the voltage is limited: u_eq itself while
    |U_v*| <= U_v_max, else zeta x_C' -+ U_v_max/scale (the clipped voltage through Eq. 22)."""
    if supply is None:
        return u_eq
    vmax, scale = supply
    zx = c.zeta * xc_rate(c, phi, phi_dot)
    v = scale * (zx - u_eq)
    if v > vmax:
        return zx - vmax / scale
    if v < -vmax:
        return zx + vmax / scale
    return u_eq
