"""FMU slave `SignalSource`: y(t) = offset + step_height (t >= step_time) + amplitude sin(2 pi f t + phase).

A generic test signal, here the disturbance torque tau_D of the comparison
scenarios (a step, a periodic disturbance); declared in legsea_core.components.SIGNAL.
"""
from legsea_core.components import SIGNAL
from legsea_fmi import ComponentSlave


class SignalSource(ComponentSlave):
    component = SIGNAL
