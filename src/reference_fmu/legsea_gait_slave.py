"""FMU slave `GaitReference`: hip-angle reference r, r_dot, r_ddot, r_dddot, declared in legsea_core.components.GAIT.

By default the four-harmonic Fourier fit of normative hip flexion with
period, amplitude scale and offset as parameters. When ``table_file`` names a
CSV file (time [s], angle [rad]; relative paths are taken from the host
process's working directory), that table is used instead, through a natural
cubic spline, scaled and offset the same way.
"""
import legsea_fmi

legsea_fmi.use_bundle(__file__)   # this FMU's own copies, even after another FMU's (legsea_fmi)

from legsea_core.components import GAIT  # noqa: E402
from legsea_fmi import ComponentSlave  # noqa: E402


class GaitReference(ComponentSlave):
    component = GAIT
