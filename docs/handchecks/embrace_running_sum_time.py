"""Does OMSimulator's accumulated communication time explain the embrace disagreement?
Run embrace with communication points t_{k+1} = t_k + h (a running sum, as OMSimulator) instead
of t_k = start + k*h, and count the signals outside the tube.

    .venv/bin/python docs/handchecks/embrace_running_sum_time.py embrace1 sum     # or: exact
(a hand check for docs/interop.md, not a test)
"""
import sys, time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
import cosim.cosimulation as C

MODE = sys.argv[2] if len(sys.argv) > 2 else "exact"

def _run_grid(self, record, progress, stop_flag, pacer):
    start, stop, h, advance = self.start, self.stop, self.h, self.algorithm.step
    n_steps = int(round((stop - start) / h))
    every = max(1, int(round(self.output_interval / h)))
    at = None if self.output_times is None else {int(round((x - start) / h)) for x in self.output_times}
    row = self.row
    record(row(start))
    done = 0
    t = start
    try:
        for k in range(n_steps):
            tk = (start + k * h) if MODE == "exact" else t
            advance(tk, h)
            done = k + 1
            t = (start + done * h) if MODE == "exact" else tk + h
            self.t = start + done * h
            if (done in at) if at is not None else (done % every == 0):
                record(row(self.t))
    finally:
        self.steps_done = done
    return n_steps

C.CoSimulation._run_grid = _run_grid
import test_thirdparty as T
from cosim.ssp import load_system
case = sys.argv[1]
spec = load_system(str(T.ROOT / "scenarios" / "thirdparty" / f"{case}.ssd"))
t0 = time.time()
cmp, n, total = T._against_omsimulator(case, spec, step=1e-3, until=float(sys.argv[3]) if len(sys.argv) > 3 else 4.01)
bad = [s.name for s in cmp.signals if not s.passed]
print(case, MODE, "compared", n, "bad", len(bad), f"{time.time()-t0:.0f}s")
print(sorted(bad)[:50])
