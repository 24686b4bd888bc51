"""FMU slave `MracBacksteppingController`, declared in legsea_core.components.MRAC.

Inputs r, r_dot, r_ddot, r_dddot (reference; r_dddot only for the tracking mode) and x1 = phi, x2 = phi_dot, z1 = tau_SEA,
z2 = tau_SEA_dot (measurements); outputs U_eq and the controller's signals.
U_eq depends directly on the inputs (direct feedthrough, declared in the
ModelStructure). Its states are advanced per communication step.
"""
import legsea_fmi

legsea_fmi.use_bundle(__file__)   # this FMU's own copies, even after another FMU's (legsea_fmi)

from legsea_core.components import MRAC  # noqa: E402
from legsea_fmi import ComponentSlave  # noqa: E402


class MracBacksteppingController(ComponentSlave):
    component = MRAC
