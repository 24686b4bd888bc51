"""Run an SSP system in libcosim (Open Simulation Platform) through libcosimpy.

    python -m cosim.libcosim SYSTEM.ssd --stop 10 --out DIR [--step 0.001]

libcosim reads the .ssd with its own SSP parser, loads the FMUs with the FMI
Library, steps them as a fixed-step Jacobi master and writes one CSV per
instance into DIR (``<instance>_<timestamp>.csv``; ``cosim compare`` reads
the folder). The step is taken from the .ssd's ``com.opensimulationplatform``
FixedStepAlgorithm annotation unless given. Prints a JSON line with the wall
time of the simulation proper. libcosimpy is an optional dependency
(``pip install libcosimpy``; Linux x86_64 and Windows wheels).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Optional

from .errors import CosimError

NS_PER_S = 1_000_000_000


def run(system: str, stop: float, out_dir: Optional[str], step: Optional[float] = None) -> float:
    """Simulate ``system`` until ``stop`` seconds; return the wall time of the simulation.

    With ``out_dir`` None nothing is recorded (for timing the stepping alone).
    """
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy._internal import get_last_error_message
    except ImportError:
        raise CosimError("libcosimpy is not installed (pip install libcosimpy)") from None
    log_output_level(CosimLogLevel.ERROR)
    path = os.path.abspath(system)
    if not os.path.exists(path):
        raise CosimError(f"system file {system!r} does not exist")
    try:
        ex = (CosimExecution.from_ssp_file(path) if step is None
              else CosimExecution.from_ssp_file(path, step_size=int(round(step * NS_PER_S))))
    except AssertionError:
        raise CosimError(f"libcosim cannot load {system}: {get_last_error_message()}") from None
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
        ex.add_observer(CosimObserver.create_to_dir(os.path.abspath(out_dir)))
    t0 = time.perf_counter()
    ok = ex.simulate_until(int(round(stop * NS_PER_S)))
    wall = time.perf_counter() - t0
    if not ok:
        raise CosimError(f"libcosim failed: {get_last_error_message()}")
    del ex  # flushes and closes the observer's files
    return wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.libcosim", description=__doc__.split("\n\n")[0])
    ap.add_argument("system")
    ap.add_argument("--stop", type=float, required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--step", type=float)
    a = ap.parse_args(argv)
    try:
        wall = run(a.system, a.stop, a.out, a.step)
    except CosimError as exc:
        print(f"cosim.libcosim: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps({"wall_time_s": wall, "out": os.path.abspath(a.out)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
