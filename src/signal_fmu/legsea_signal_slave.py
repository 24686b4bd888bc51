"""FMU slave `SignalSource`: y(t) = offset + step_height (t >= step_time) + amplitude sin(2 pi f t + phase).

A generic test signal, here the disturbance torque tau_D of the comparison
scenarios (a step, a periodic disturbance).
"""
import math

from pythonfmu import Fmi2Slave

import legsea_fmi as fmi


@fmi.slave
class SignalSource(Fmi2Slave):
    author = "legsea project"
    description = "Test signal: offset + step + sine, for disturbances and inputs."

    _state_attrs = ("t",)
    _output_dependencies = {}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, desc, unit, value in (("offset", "constant part", "1", 0.0),
                                        ("step_height", "height of the step", "1", 0.0),
                                        ("step_time", "time of the step", "s", 0.0),
                                        ("amplitude", "amplitude of the sine", "1", 0.0),
                                        ("frequency", "frequency of the sine", "Hz", 1.0),
                                        ("phase", "phase of the sine", "rad", 0.0)):
            setattr(self, name, value)
            fmi.parameter(self, name, desc, unit)
        self._out = [0.0]
        fmi.output(self, "y", "the signal", "1", index=0)
        self.t = 0.0

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.t = float(start_time)

    def _configure(self, keep_state=False):
        for name in ("offset", "step_height", "step_time", "amplitude", "frequency", "phase"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"`{name}` must be finite, got {getattr(self, name)!r}")

    def _refresh(self):
        t = self.t
        self._out = [self.offset + (self.step_height if t >= self.step_time else 0.0)
                     + self.amplitude * math.sin(2.0 * math.pi * self.frequency * t + self.phase)]

    def _step(self, t, h):
        self.t = t + h
        return True
