"""FMU slave `GaitReference`: hip-angle reference r, r_dot, r_ddot, r_dddot, declared in legsea_core.components.GAIT.

By default the four-harmonic Fourier fit of normative hip flexion with
period, amplitude scale and offset as parameters. When ``table_file`` names a
CSV file (time [s], angle [rad]; relative paths are taken from the host
process's working directory), that table is used instead, through a natural
cubic spline, scaled and offset the same way.
"""
from legsea_core.components import GAIT
from legsea_fmi import ComponentSlave


class GaitReference(ComponentSlave):
    component = GAIT
