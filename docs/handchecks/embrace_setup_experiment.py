"""OMSimulator calls fmi2SetupExperiment(toleranceDefined=true, tol, start, stopTimeDefined=false).
Run embrace1 the same way and count the signals outside the tube.

    .venv/bin/python docs/handchecks/embrace_setup_experiment.py embrace1 1e-4 nostop
(a hand check for docs/interop.md, not a test)
"""
import sys, time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
import cosim.instance as I
TOL = float(sys.argv[2]) if len(sys.argv) > 2 else None
STOP = sys.argv[3] == "stop" if len(sys.argv) > 3 else False
def enter_initialization(self, start, stop):
    tol = TOL
    self.start_time = start
    if self.fmi3:
        self.call("fmi3EnterInitializationMode", tol is not None, tol or 0.0, start, STOP, stop)
    else:
        self.call("fmi2SetupExperiment", 1 if tol is not None else 0, tol or 0.0, start, 1 if STOP else 0, stop)
        self.call("fmi2EnterInitializationMode")
I.Instance.enter_initialization = enter_initialization
import test_thirdparty as T
from cosim.ssp import load_system
case = sys.argv[1]
spec = load_system(str(T.ROOT / "scenarios" / "thirdparty" / f"{case}.ssd"))
t0 = time.time()
cmp, n, total = T._against_omsimulator(case, spec, step=1e-3, until=4.01)
bad = [s.name for s in cmp.signals if not s.passed]
print(case, "tol", TOL, "stopDefined", STOP, "compared", n, "bad", len(bad), f"{time.time()-t0:.0f}s")
print(sorted(bad)[:12])
