"""FMI 3.0 FMU slave `SignalSource`: the same declaration as the FMI 2 one (legsea_core.components.SIGNAL),
through legsea_fmi.fmi3.ComponentSlave3. No physics and no FMI code here."""
from pythonfmu3 import Fmi3Slave

from legsea_core.components import SIGNAL
from legsea_fmi.fmi3 import ComponentSlave3


class SignalSource(ComponentSlave3, Fmi3Slave):
    component = SIGNAL
