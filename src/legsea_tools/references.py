"""Regenerate the regression references of the shipped scenarios into tests/data/.

    python -m legsea_tools.references        (or: make references)

Writes ``<scenario>_ref.csv`` and ``<scenario>_ref.json`` (the run's settings,
FMU hashes, versions) for each scenario in SCENARIOS, from the FMUs built
from the current sources. References are never edited by hand.
"""
from __future__ import annotations

import sys
from pathlib import Path

from . import resources

# scenario name -> (system file, run settings); the test suite runs the same settings
SCENARIOS = {
    "walking": (resources.source("scenarios/walking.ssd"), dict(stop=10.0, step=1e-3, output_interval=1e-2)),
}
# the references live in a source checkout only (None for a regular install)
DATA = resources.checkout() / "tests" / "data" if resources.checkout() is not None else None


def main() -> int:
    from cosim import load_system, simulate
    from cosim.results import write_csv, write_sidecar
    from .scenario import ensure_fmus
    root = resources.checkout()
    if root is None or DATA is None:
        print("references: the regression references live in a source checkout (tests/data); "
              "run this from an editable install (make setup)", file=sys.stderr)
        return 2
    ensure_fmus()
    DATA.mkdir(parents=True, exist_ok=True)
    for name, (ssd, settings) in SCENARIOS.items():
        r = simulate(load_system(str(ssd)), **settings)
        if not r.ok:
            print(f"{name}: run failed: {r.message}", file=sys.stderr)
            return 1
        out = DATA / f"{name}_ref.csv"
        write_csv(r, str(out))
        side = write_sidecar(r, str(out))
        print(f"wrote {out.relative_to(root)} and {Path(side).relative_to(root)} ({len(r.rows)} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
