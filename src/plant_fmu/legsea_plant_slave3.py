"""FMI 3.0 FMU slave `LegSeaPlant`: the same declaration as the FMI 2 one (legsea_core.components.PLANT),
through legsea_fmi.fmi3.ComponentSlave3. No physics and no FMI code here."""
from pythonfmu3 import Fmi3Slave

from legsea_core.components import PLANT
from legsea_fmi.fmi3 import ComponentSlave3


class LegSeaPlant(ComponentSlave3, Fmi3Slave):
    component = PLANT
