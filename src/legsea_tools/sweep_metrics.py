"""What a sweep measures in each run (``--metrics``): ``walking`` = whatever
``legsea_tools.analysis.metrics`` returns (the default when the result has the walking columns),
or generic ``FUNC:SIGNAL[-SIGNAL][@T0:T1]`` with FUNC one of :data:`FUNCS`, e.g.
``max_abs:plant.phi``, ``rms:controller.e1@2:`` (t >= 2 s),
``max_abs:plant.phi-controller.xm1@2:5``. Times are absolute simulation times.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Dict, Iterable, List, Optional, Sequence

from .sweep_design import SweepError

FUNCS = ("max_abs", "max", "min", "mean", "mean_abs", "rms", "std", "range", "final", "initial")


@dataclass(frozen=True)
class Metric:
    """``FUNC:SIGNAL[-SIGNAL][@T0:T1]`` (see the module docstring)."""
    text: str
    func: str
    signal: str
    minus: Optional[str]
    t0: Optional[float]
    t1: Optional[float]

    def signals(self) -> List[str]:
        return [self.signal] + ([self.minus] if self.minus else [])

    def compute(self, df) -> float:
        import numpy as np
        t = df["time"].to_numpy()
        v = df[self.signal].to_numpy(dtype=float)
        if self.minus:
            v = v - df[self.minus].to_numpy(dtype=float)
        sel = np.ones(t.shape, bool)
        if self.t0 is not None:
            sel &= t >= self.t0 - 1e-12
        if self.t1 is not None:
            sel &= t <= self.t1 + 1e-12
        v = v[sel]
        if not v.size:
            return math.nan
        f = self.func
        if f == "max_abs":
            return float(np.max(np.abs(v)))
        if f == "max":
            return float(np.max(v))
        if f == "min":
            return float(np.min(v))
        if f == "mean":
            return float(np.mean(v))
        if f == "mean_abs":
            return float(np.mean(np.abs(v)))
        if f == "rms":
            return float(np.sqrt(np.mean(v * v)))
        if f == "std":
            return float(np.std(v))
        if f == "range":
            return float(np.max(v) - np.min(v))
        if f == "final":
            return float(v[-1])
        return float(v[0])                              # initial


def parse_metric(text: str) -> Metric:
    t = text.strip()
    m = re.fullmatch(r"([a-z_]+):([^@\s]+?)(?:@([^:]*):([^:]*))?", t)
    if not m or m.group(1) not in FUNCS:
        raise SweepError(f"--metrics {text!r}: expected 'walking' or FUNC:SIGNAL[-SIGNAL][@T0:T1] "
                         f"with FUNC one of {', '.join(FUNCS)}")
    sig, _, minus = m.group(2).partition("-")
    if not sig or (_ and not minus):
        raise SweepError(f"--metrics {text!r}: SIGNAL must be INSTANCE.VARIABLE or A-B of two")

    def num(s):
        if s is None or not s.strip():
            return None
        try:
            return float(s)
        except ValueError:
            raise SweepError(f"--metrics {text!r}: window times must be numbers, got {s!r}") from None
    t0, t1 = num(m.group(3)), num(m.group(4))
    if t0 is not None and t1 is not None and t1 < t0:
        raise SweepError(f"--metrics {text!r}: the window's end is before its start")
    return Metric(t, m.group(1), sig, minus or None, t0, t1)


def walking_columns_present(columns: Iterable[str]) -> bool:
    from .analysis import REQUIRED
    cols = set(columns)
    return all(c in cols for c in REQUIRED)


def compute_metrics(df, metrics: Sequence[str], transient: float) -> Dict[str, float]:
    """Every requested metric of one result; ``walking`` expands to analysis.metrics()."""
    out: Dict[str, float] = {}
    for spec in metrics:
        if spec == "walking":
            if walking_columns_present(df.columns):
                from .analysis import metrics as walking
                out.update({k: float(v) for k, v in walking(df, transient).items()})
        else:
            out[spec] = parse_metric(spec).compute(df)
    return out
