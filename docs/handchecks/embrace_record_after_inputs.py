"""Hypothesis: OMSimulator records after it has set the next step's inputs, so the Dymola FMUs'
algebraic internals (derivatives, flows) are evaluated with the new inputs; we record right after
doStep. Re-set every instance's inputs and re-read its outputs before each recorded row.

    .venv/bin/python docs/handchecks/embrace_record_after_inputs.py embrace1 refresh gauss-seidel
(a hand check for docs/interop.md, not a test)
"""
import sys, time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
import cosim.cosimulation as C
orig_row = C.CoSimulation.row
MODE = sys.argv[2]
def row(self, t):
    if MODE == "refresh" and getattr(self, "_ready", False):
        for inst in self.seq:
            inst.set_inputs(self.seq)
        for inst in self.seq:
            inst.read_outputs()
    return orig_row(self, t)
C.CoSimulation.row = row
orig_init = C.CoSimulation.initialize
def initialize(self):
    orig_init(self)
    self._ready = True
C.CoSimulation.initialize = initialize
import test_thirdparty as T
from cosim.ssp import load_system
case = sys.argv[1]
alg = sys.argv[3] if len(sys.argv) > 3 else "gauss-seidel"
spec = load_system(str(T.ROOT / "scenarios" / "thirdparty" / f"{case}.ssd"))
t0 = time.time()
cmp, n, total = T._against_omsimulator(case, spec, step=1e-3, until=float(sys.argv[4]) if len(sys.argv) > 4 else 4.01, algorithm=alg)
bad = [s.name for s in cmp.signals if not s.passed]
print(case, MODE, alg, "compared", n, "bad", len(bad), f"{time.time()-t0:.0f}s")
print(sorted(bad)[:60])
