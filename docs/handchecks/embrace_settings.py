"""How many of the 1162 signals embrace1/embrace2 record leave OMSimulator's tube, with the
wrapper's settings (OMSimulator's: jacobi refresh=all, tolerance 1e-4, clock sum) and with
each of them taken back, over the first UNTIL seconds.

    .venv/bin/python docs/handchecks/embrace_settings.py embrace1 [UNTIL] [--shipped-only]
(a hand check for docs/interop.md, not a test; ../shared beside the checkout)
"""
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
import test_thirdparty as T  # noqa: E402
from cosim.ssp import load_system  # noqa: E402

case = sys.argv[1]
until = float(sys.argv[2]) if len(sys.argv) > 2 and not sys.argv[2].startswith("-") else 4.01
variants = [("as shipped", None, None), ("refresh=false", "algorithm_options", {"refresh": False}),
            ("refresh=true (feedthrough only)", "algorithm_options", {"refresh": True}),
            ("no tolerance", "tolerance", None), ("clock grid", "clock", "grid"),
            ("gauss-seidel, no tolerance, grid", "algorithm", "gauss-seidel")]
if "--shipped-only" in sys.argv:
    variants = variants[:1]
for label, attr, value in variants:
    spec = load_system(str(T.ROOT / "scenarios" / "thirdparty" / f"{case}.ssd"))
    if attr == "algorithm":
        spec.algorithm, spec.algorithm_options, spec.tolerance, spec.clock = value, None, None, "grid"
    elif attr:
        setattr(spec, attr, value)
    t0 = time.time()
    cmp, n, total = T._against_omsimulator(case, spec, step=1e-3, until=until)
    bad = sorted(s.name for s in cmp.signals if not s.passed)
    print(f"{case} until {until:g} s, {label}: {len(bad)} of {n} outside ({time.time() - t0:.0f} s)", flush=True)
