"""Real-time pacing of a run (``cosim run --realtime [FACTOR]``; docs/hil.md)."""
from __future__ import annotations

import math
import time as _time
from typing import Callable, Dict, Optional, Tuple

from .errors import ConfigError, RunAborted, _t


class RealTime:
    """Real-time pacing, in simulated time.

    The step that starts at simulated time t starts no earlier than its deadline
    d(t) = w0 + (t - start)/factor on the wall clock (``time.perf_counter``), w0 being the
    wall time of the first step's start: the loop sleeps until ``spin`` seconds before d(t),
    then spins. After the last step it waits for d(stop), so a run takes
    (stop - start)/factor of wall time. The deadlines stay on this absolute schedule: a late
    step is not skipped, the following ones run back to back until the loop is on time again.

    The lateness of a step is s - d(t), s the time it actually starts (every step but the
    first, and the end of the run): sleep and wake-up jitter plus any overrun of the steps
    before. A step is an *overrun* when its lateness exceeds ``tolerance`` (default 10 % of
    the period h/factor, h the nominal communication step). ``overrun="warn"`` counts them
    (and the run ends with a warning); ``"stop"`` ends the run at the first one with status
    'failed' (the rows so far kept), naming the step and its lateness.

    ``clock`` and ``sleep`` (default ``time.perf_counter`` and ``time.sleep``) are the
    wall clock and the way to wait on it; the tests pass a simulated clock to check the
    schedule exactly, independently of the machine's load.
    """

    POLICIES = ("warn", "stop")

    def __init__(self, factor: float = 1.0, overrun: str = "warn", tolerance: Optional[float] = None,
                 spin: float = 2e-4, clock: Optional[Callable[[], float]] = None,
                 sleep: Optional[Callable[[float], None]] = None):
        problems = []
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not (
                math.isfinite(factor) and factor > 0):
            problems.append(f"`realtime` factor must be a positive number, got {factor!r}")
        if overrun not in self.POLICIES:
            problems.append(f"`overrun` must be one of {', '.join(self.POLICIES)}, got {overrun!r}")
        if tolerance is not None and not (isinstance(tolerance, (int, float)) and tolerance >= 0):
            problems.append(f"`overrun_tolerance` must be a number >= 0 [s], got {tolerance!r}")
        if problems:
            raise ConfigError(problems)
        self.factor, self.policy, self.tolerance, self.spin = float(factor), overrun, tolerance, spin
        self.clock, self.sleep = clock or _time.perf_counter, sleep or _time.sleep
        self.late = None
        self.overruns = 0
        self.first_overrun: Optional[Tuple[int, float]] = None

    def begin(self, start: float, h: float) -> Callable[[float], None]:
        """Return wait(t), to be called before the step that starts at simulated time t (the
        first call, at t = start, sets w0) and with t = stop after the last step."""
        from array import array
        period = h / self.factor
        tol = self.tolerance if self.tolerance is not None else 0.1 * period
        self.period, self.tol, self.start, self.h = period, tol, start, h
        late = self.late = array("d")
        perf, sleep, spin, factor = self.clock, self.sleep, self.spin, self.factor
        w0 = [None]

        def wait(t: float) -> None:
            if w0[0] is None:
                w0[0] = perf()
                return
            deadline = w0[0] + (t - start) / factor
            now = perf()
            if now < deadline - spin:
                sleep(deadline - spin - now)
            while perf() < deadline:
                pass
            lateness = perf() - deadline
            late.append(lateness)
            if lateness > tol:
                self.overruns += 1
                k = len(late)
                if self.first_overrun is None:
                    self.first_overrun = (k, lateness)
                if self.policy == "stop":
                    raise RunAborted(
                        f"real-time overrun: step {k} (t={_t(t)}) started "
                        f"{lateness * 1e3:.3f} ms after its deadline (tolerance {tol * 1e3:.3f} ms, "
                        f"period {period * 1e3:.3f} ms at factor {self.factor:g})")
        return wait

    def summary(self) -> Dict[str, object]:
        """What the sidecar records under ``realtime`` (seconds)."""
        late = sorted(self.late or ())
        n = len(late)

        def pct(q):
            return late[min(n - 1, int(math.ceil(q / 100.0 * n)) - 1)] if n else None
        out = dict(factor=self.factor, overrun_policy=self.policy, overrun_tolerance_s=getattr(self, "tol", None),
                   period_s=getattr(self, "period", None), spin_s=self.spin, paced_steps=n,
                   mean_lateness_s=(sum(late) / n) if n else None, min_lateness_s=late[0] if n else None,
                   max_lateness_s=late[-1] if n else None,
                   p50_lateness_s=pct(50), p90_lateness_s=pct(90), p99_lateness_s=pct(99),
                   p999_lateness_s=pct(99.9), overruns=self.overruns,
                   overruns_per_1000_steps=(1000.0 * self.overruns / n) if n else None)
        if self.first_overrun is not None:
            k, x = self.first_overrun
            out["first_overrun"] = dict(step=k, t=self.start + k * self.h, lateness_s=x)
        return out
