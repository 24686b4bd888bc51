"""FMU slave `NoisySensor`: the plant's phi, phi', tau_SEA, tau_SEA' as the controller measures them.

Seeded Gaussian noise and an encoder's rounding of the angle (legsea_core.sensor; docs/robust.md,
"Measurement noise"); declared in legsea_core.components.SENSOR. Wired between the plant and the
controller in scenarios/walking_noisy.ssd.
"""
import legsea_fmi

legsea_fmi.use_bundle(__file__)   # this FMU's own copies, even after another FMU's (legsea_fmi)

from legsea_core.components import SENSOR  # noqa: E402
from legsea_fmi import ComponentSlave  # noqa: E402


class NoisySensor(ComponentSlave):
    component = SENSOR
