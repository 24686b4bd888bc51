"""FMU slave `PidController`: cascade joint-angle / SEA-torque PID, declared in legsea_core.components.PID.

The same inputs as MracBacksteppingController (r, r_dot, r_ddot, x1, x2, z1, z2)
and its U_eq output, so walking_pid.ssd swaps it in with the same connections.
"""
import legsea_fmi

legsea_fmi.use_bundle(__file__)   # this FMU's own copies, even after another FMU's (legsea_fmi)

from legsea_core.components import PID  # noqa: E402
from legsea_fmi import ComponentSlave  # noqa: E402


class PidController(ComponentSlave):
    component = PID
