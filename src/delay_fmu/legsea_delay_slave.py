"""FMU slave `SampleDelay`: the plant's outputs one communication step late (docs/hil.md).

Stepped right after the plant (walking_delayed.ssd's order), its outputs after doStep k are
the plant's at t_k, as the NetworkBridge's behind `cosim rig`; declared in
legsea_core.components.DELAY.
"""
from legsea_core.components import DELAY
from legsea_fmi import ComponentSlave


class SampleDelay(ComponentSlave):
    component = DELAY
