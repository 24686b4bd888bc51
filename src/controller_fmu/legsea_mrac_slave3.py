"""FMI 3.0 FMU slave `MracBacksteppingController`: the same declaration as the FMI 2 one (legsea_core.components.MRAC),
through legsea_fmi.fmi3.ComponentSlave3. No physics and no FMI code here."""
from pythonfmu3 import Fmi3Slave

from legsea_core.components import MRAC
from legsea_fmi.fmi3 import ComponentSlave3


class MracBacksteppingController(ComponentSlave3, Fmi3Slave):
    component = MRAC
