"""Hand check (docs/interop.md, embrace): our run of scenarios/thirdparty/embrace1.ssd, a row
every 1 ms, against OMSimulator's run recorded every 1 ms, signal by signal and row by row.

    .venv/bin/python docs/handchecks/embrace_every_step.py OMS_EVERY_STEP.csv [UNTIL]

OMS_EVERY_STEP.csv: OMSimulator's result of the shipped ../shared/third-party/embrace1/omsimulator.py
with ``setLoggingInterval(1e-3)`` instead of ``1``, converted with ../shared/third-party/_tools/mat2csv.py
(OMSimulator built by hand; not needed by the tests). It has two rows at each time, before and
after its inputs are updated; with ``refresh=all`` our row is recorded after the update, so it
is compared with the second. Prints the largest difference relative to each signal's range
and the first row where one exceeds 1e-9.
"""
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
from cosim.checking import check_system  # noqa: E402
from cosim.master import simulate  # noqa: E402
from cosim.ssp import load_system  # noqa: E402


def main(oms_csv: str, until: float) -> None:
    spec = load_system(str(ROOT / "scenarios" / "thirdparty" / "embrace1.ssd"))
    ref = pd.read_csv(oms_csv)
    ref = ref[[c for c in ref.columns if not c.endswith("$wallTime")]]
    ref = ref[ref["time"] <= until + 1e-9]
    after_update = ref.groupby(np.round(ref["time"].to_numpy(), 6)).tail(1)
    cs = check_system(spec)
    ours = {f"{c}.{v.name}" for c, m in cs.models.items() for v in m.md.modelVariables
            if v.type not in ("Binary", "Clock")}
    common = [c for c in ref.columns[1:] if c in ours]
    r = simulate(spec, stop=until, record=common)
    assert r.ok, r.message
    df = pd.DataFrame(list(r.rows), columns=r.columns)
    a = df[common].to_numpy(float)
    b = after_update[common].to_numpy(float)[:len(a)]
    t_ours, t_oms = df["time"].to_numpy(), after_update["time"].to_numpy()[:len(a)]
    scale = np.maximum(np.nanmax(np.abs(b), axis=0), 1e-12)
    rel = np.abs(a - b) / scale
    print(f"{len(common)} signals, {len(a)} rows to {until:g} s; times equal: {bool(np.all(t_ours == t_oms))}")
    worst = np.nanargmax(np.nanmax(rel, axis=0))
    print(f"largest difference relative to the signal's range: {np.nanmax(rel):.3g} ({common[worst]})")
    over = np.where(np.nanmax(rel, axis=1) > 1e-9)[0]
    print("first row over 1e-9:", "none" if not len(over) else f"t = {t_ours[over[0]]}")


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 12.0)
