"""Hand check (docs/interop.md, embrace): are the recorded derivatives the derivatives of the
recorded states? For each der(x) among embrace1's signals outside the tube whose x is recorded
too: the median of |der(x) - d/dt x| (central differences of a 1 ms trajectory) over 0.5-11.9 s,
ours (cosim, Gauss-Seidel, 1 ms) beside OMSimulator's.

    .venv/bin/python docs/handchecks/embrace_derivatives.py OMS_EVERY_STEP.csv

OMS_EVERY_STEP.csv: OMSimulator's result of the shipped ../shared/third-party/embrace1/omsimulator.py
with ``setLoggingInterval(1e-3)`` instead of ``1``, converted with ../shared/third-party/_tools/mat2csv.py
(OMSimulator built by hand; not needed by the tests)."""
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
import test_thirdparty as T  # noqa: E402
from cosim.master import simulate  # noqa: E402
from cosim.ssp import load_system  # noqa: E402


def outside_the_tube() -> list:
    """The embrace1 signals outside the default tube over 4 s, as tests/test_thirdparty.py compares them."""
    spec = load_system(str(ROOT / "scenarios" / "thirdparty" / "embrace1.ssd"))
    cmp, _, _ = T._against_omsimulator("embrace1", spec, step=1e-3, until=4.01)
    return sorted(s.name for s in cmp.signals if not s.passed)


def median_error(df, d, x):
    t = df.time.to_numpy()
    sel = (t > 0.5) & (t < 11.9)
    slope = np.gradient(df[x].to_numpy(), t)
    return float(np.median(np.abs(df[d].to_numpy() - slope)[sel])), float(np.max(np.abs(slope[sel])))


def main(oms_csv: str) -> None:
    der = [b for b in outside_the_tube() if "der(" in b]
    xs = [b[:b.index("der(")] + b[b.index("der(") + 4:-1] for b in der]
    spec = load_system(str(ROOT / "scenarios" / "thirdparty" / "embrace1.ssd"))
    r = simulate(spec, stop=12.0, step=1e-3, record=der + xs)
    ours = pd.DataFrame(list(r.rows), columns=r.columns)
    oms = pd.read_csv(oms_csv).drop_duplicates("time", keep="first")
    print("| der(x) | range of d/dt x | ours: median error | OMSimulator: median error |")
    print("|---|---|---|---|")
    for d, x in zip(der, xs):
        mo, scale = median_error(ours, d, x)
        mm, _ = median_error(oms, d, x)
        print(f"| `{d.replace('root.', '')}` | {scale:.3g} | {mo:.3g} | {mm:.3g} |")


if __name__ == "__main__":
    main(sys.argv[1])
