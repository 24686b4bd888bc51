"""FMU slave `LegSeaPlant`: the leg + SEA plant, declared in legsea_core.components.PLANT.

Inputs U_eq, tau_D; outputs phi, phi_dot, tau_sea, tau_sea_dot, delta, L_sea,
F_sea. Fixed-step RK4 with ``max_internal_step``: each communication step is
split into the fewest equal substeps not larger than it, so any
communication step size works. No physics and no FMI code here: see
legsea_core.plant and legsea_fmi.ComponentSlave.
"""
import legsea_fmi

legsea_fmi.use_bundle(__file__)   # this FMU's own copies, even after another FMU's (legsea_fmi)

from legsea_core.components import PLANT  # noqa: E402
from legsea_fmi import ComponentSlave  # noqa: E402


class LegSeaPlant(ComponentSlave):
    component = PLANT
