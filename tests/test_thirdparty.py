"""Systems from OMSimulator's test suite with FMUs exported by Dymola, Simulink and
OpenModelica (../shared/third-party): run with our master unchanged (or wrapped, as the
OMSimulator script adds a table, connections and values), every signal that both record
inside the default tube of OMSimulator's own result (docs/interop.md)."""
import os
from pathlib import Path

import pandas as pd
import pytest

from cosim.compare import compare_frames, read_result
from cosim.master import simulate
from cosim.ssp import load_system

ROOT = Path(__file__).resolve().parents[1]
THIRD = Path(os.environ.get("COSIM_THIRD_PARTY", ROOT.parent / "shared" / "third-party")).resolve()
pytestmark = [pytest.mark.fmu,
              pytest.mark.skipif(not (THIRD / "embrace1").is_dir(), reason=f"no third-party cases at {THIRD}")]


def _against_omsimulator(case, spec, prefix="", **kw):
    """Run ``spec`` recording exactly the signals OMSimulator recorded, at its recording times;
    compare in the default tube. Returns (comparison, signals compared, signals OMSimulator has)."""
    ref = read_result(str(THIRD / case / "omsimulator_result.csv"))
    ref = ref[[c for c in ref.columns if not c.endswith("$wallTime")]]
    times = sorted(set(float(round(t, 9)) for t in ref["time"]))
    from cosim.checking import check_system
    cs = check_system(spec, allow_unconnected=kw.get("allow_unconnected", False))
    ours = {f"{prefix}{c}.{v.name}": f"{c}.{v.name}" for c, m in cs.models.items()
            for v in m.md.modelVariables if v.type not in ("Binary", "Clock")}
    common = [c for c in ref.columns[1:] if c in ours]
    r = simulate(spec, stop=times[-1], output_times=times, record=[ours[c] for c in common], **kw)
    assert r.ok, r.message
    test = pd.DataFrame(list(r.rows), columns=r.columns).rename(columns={v: k for k, v in ours.items()})
    cmp = compare_frames(test, ref[["time"] + common], test_path="cosim", reference_path="OMSimulator")
    return cmp, len(common), len(ref.columns) - 1


@pytest.mark.parametrize("case", ["embrace1", "embrace2"])
def test_embrace_equals_omsimulator_on_every_signal_both_record(case):
    """Dymola 2020 and Simulink R2016b FMUs, SSP 1.0 with .ssv/.ssm, a CSV table added by our
    wrapper system file as the OMSimulator script adds it; recorded at OMSimulator's own
    (drifting) logging times."""
    spec = load_system(str(ROOT / "scenarios" / "thirdparty" / f"{case}.ssd"))
    cmp, n, total = _against_omsimulator(case, spec, step=1e-3)
    bad = [s.name for s in cmp.signals if not s.passed]
    assert n >= total - 12 and not bad, (n, total, bad[:10])
