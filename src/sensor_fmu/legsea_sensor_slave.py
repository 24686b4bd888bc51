"""FMU slave `NoisySensor`: the plant's phi, phi', tau_SEA, tau_SEA' as the controller measures them.

Seeded Gaussian noise and an encoder's rounding of the angle (legsea_core.sensor; docs/robust.md,
"Measurement noise"); declared in legsea_core.components.SENSOR. Wired between the plant and the
controller in scenarios/walking_noisy.ssd.
"""
from legsea_core.components import SENSOR
from legsea_fmi import ComponentSlave


class NoisySensor(ComponentSlave):
    component = SENSOR
