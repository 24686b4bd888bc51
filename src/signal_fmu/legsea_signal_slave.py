"""FMU slave `SignalSource`: y(t) = offset + step_height (t >= step_time) + amplitude sin(2 pi f t + phase).

A generic test signal, here the disturbance torque tau_D of the comparison
scenarios (a step, a periodic disturbance); declared in legsea_core.components.SIGNAL.
"""
import legsea_fmi

legsea_fmi.use_bundle(__file__)   # this FMU's own copies, even after another FMU's (legsea_fmi)

from legsea_core.components import SIGNAL  # noqa: E402
from legsea_fmi import ComponentSlave  # noqa: E402


class SignalSource(ComponentSlave):
    component = SIGNAL
