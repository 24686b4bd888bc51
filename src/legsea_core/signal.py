"""A generic test signal: y(t) = offset + step_height (t >= step_time) + amplitude sin(2 pi f t + phase).

Here the disturbance torque tau_D of the comparison scenarios (a step, a periodic
disturbance); the ``SignalSource`` FMU is its adapter.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .params import _Validated, _check_number, _meta


@dataclass(frozen=True)
class SignalParams(_Validated):
    offset: float = field(default=0.0, metadata=_meta("1", "constant part"))
    step_height: float = field(default=0.0, metadata=_meta("1", "height of the step"))
    step_time: float = field(default=0.0, metadata=_meta("s", "time of the step"))
    amplitude: float = field(default=0.0, metadata=_meta("1", "amplitude of the sine"))
    frequency: float = field(default=1.0, metadata=_meta("Hz", "frequency of the sine"))
    phase: float = field(default=0.0, metadata=_meta("rad", "phase of the sine"))

    def __post_init__(self):
        for name in self.field_names():
            object.__setattr__(self, name, _check_number(name, getattr(self, name)))


def value(p: SignalParams, t: float) -> float:
    """y(t) of the module docstring."""
    return (p.offset + (p.step_height if t >= p.step_time else 0.0)
            + p.amplitude * math.sin(2.0 * math.pi * p.frequency * t + p.phase))
