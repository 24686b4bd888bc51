"""FMI 3.0 FMU slave `PidController`: the same declaration as the FMI 2 one (legsea_core.components.PID),
through legsea_fmi.fmi3.ComponentSlave3. No physics and no FMI code here."""
from pythonfmu3 import Fmi3Slave

import legsea_fmi

legsea_fmi.use_bundle(__file__)   # this FMU's own copies, even after another FMU's (legsea_fmi)

from legsea_core.components import PID  # noqa: E402
from legsea_fmi.fmi3 import ComponentSlave3  # noqa: E402


class PidController(ComponentSlave3, Fmi3Slave):
    component = PID
