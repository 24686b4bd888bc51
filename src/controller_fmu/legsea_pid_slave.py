"""FMU slave `PidController`: cascade joint-angle / SEA-torque PID, declared in legsea_core.components.PID.

The same inputs as MracBacksteppingController (r, r_dot, r_ddot, x1, x2, z1, z2)
and its U_eq output, so walking_pid.ssd swaps it in with the same connections.
"""
from legsea_core.components import PID
from legsea_fmi import ComponentSlave


class PidController(ComponentSlave):
    component = PID
