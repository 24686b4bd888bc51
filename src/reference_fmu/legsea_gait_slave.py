"""FMU slave `GaitReference`: hip-angle reference r, r_dot, r_ddot (legsea_core.reference).

By default the four-harmonic Fourier fit of normative hip flexion with
period, amplitude scale and offset as parameters. When ``table_file`` names a
CSV file (time [s], angle [rad]; relative paths are taken from the host
process's working directory), that table is used instead, through a natural
cubic spline, scaled and offset the same way.
"""
from pythonfmu import Fmi2Slave

import legsea_fmi as fmi
from legsea_core import reference as core
from legsea_core.params import ReferenceParams


@fmi.slave
class GaitReference(Fmi2Slave):
    author = "legsea project"
    description = ("Gait reference for the hip joint: Fourier fit of normative hip flexion "
                   "(docs/model.md) or a user's CSV table, with r, r' and r''.")

    _state_attrs = ("t",)
    _output_dependencies = {}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = ReferenceParams()
        self.period, self.scale, self.offset, self.c0 = d.period, d.scale, d.offset, d.c0
        fmi.parameter(self, "period", "gait cycle period T", "s")
        fmi.parameter(self, "scale", "amplitude scale", "1")
        fmi.parameter(self, "offset", "offset added to the angle", "rad")
        fmi.parameter(self, "c0", "Fourier mean of the hip angle", "deg")
        for n in range(len(d.a)):
            setattr(self, f"a{n + 1}", d.a[n])
            setattr(self, f"b{n + 1}", d.b[n])
            fmi.parameter(self, f"a{n + 1}", f"Fourier cosine coefficient a{n + 1}", "deg")
            fmi.parameter(self, f"b{n + 1}", f"Fourier sine coefficient b{n + 1}", "deg")
        self._n = len(d.a)
        self.table_file = ""
        fmi.string(self, "table_file", description=(
            "CSV of time [s], angle [rad] to use instead of the Fourier fit; empty -> Fourier fit"))
        self._out = [0.0, 0.0, 0.0, 0.0]
        fmi.output(self, "r", "reference hip angle", "rad", index=0)
        fmi.output(self, "r_dot", "reference hip rate", "rad/s", index=1)
        fmi.output(self, "r_ddot", "reference hip acceleration", "rad/s2", index=2)
        fmi.output(self, "r_dddot", "reference hip jerk (for the controller's tracking mode)", "rad/s3", index=3)
        self.t = 0.0
        self._fn = None

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.t = float(start_time)

    def _configure(self, keep_state=False):
        p = ReferenceParams(period=self.period, scale=self.scale, offset=self.offset, c0=self.c0,
                            a=tuple(getattr(self, f"a{n + 1}") for n in range(self._n)),
                            b=tuple(getattr(self, f"b{n + 1}") for n in range(self._n)))
        if self.table_file:
            table = core.Table.from_csv(self.table_file)

            def fn(t, _tb=table, _p=p):
                y, yd, ydd = _tb(t)
                return _p.offset + _p.scale * y, _p.scale * yd, _p.scale * ydd, _p.scale * _tb.jerk(t)
            self._fn = fn
        else:
            self._fn = lambda t, _p=p: core.fourier_jerk(_p, t)

    def _refresh(self):
        self._out = list(self._fn(self.t))

    def _step(self, t, h):
        self.t = t + h
        return True
