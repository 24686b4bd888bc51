"""FMU slave `SampleDelay`: the plant's outputs one communication step late (docs/hil.md).

Stepped right after the plant (walking_delayed.ssd's order), its outputs after doStep k are
the plant's at t_k, as the NetworkBridge's behind `cosim rig`; declared in
legsea_core.components.DELAY.
"""
import legsea_fmi

legsea_fmi.use_bundle(__file__)   # this FMU's own copies, even after another FMU's (legsea_fmi)

from legsea_core.components import DELAY  # noqa: E402
from legsea_fmi import ComponentSlave  # noqa: E402


class SampleDelay(ComponentSlave):
    component = DELAY
