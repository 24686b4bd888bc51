"""FMI 3.0 FMU slave `GaitReference`: the same declaration as the FMI 2 one (legsea_core.components.GAIT),
through legsea_fmi.fmi3.ComponentSlave3. No physics and no FMI code here."""
from pythonfmu3 import Fmi3Slave

from legsea_core.components import GAIT
from legsea_fmi.fmi3 import ComponentSlave3


class GaitReference(ComponentSlave3, Fmi3Slave):
    component = GAIT
