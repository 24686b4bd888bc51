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


def _against_omsimulator(case, spec, prefix="", until=None, **kw):
    """Run ``spec`` recording exactly the signals OMSimulator recorded, at its recording times
    (up to ``until``); compare in the default tube. Returns (comparison, signals compared,
    signals OMSimulator has)."""
    ref = read_result(str(THIRD / case / "omsimulator_result.csv"))
    ref = ref[[c for c in ref.columns if not c.endswith("$wallTime")]]
    if until is not None:
        ref = ref[ref["time"] <= until]
    times = sorted(set(float(round(t, 9)) for t in ref["time"]))
    from cosim.checking import check_system
    cs = check_system(spec, allow_unconnected=kw.get("allow_unconnected", False))
    ours = {f"{prefix}{c}.{v.name}": f"{c}.{v.name}" for c, m in cs.models.items()
            for v in m.md.modelVariables if v.type not in ("Binary", "Clock")}
    ours.update({prefix + sig.name: sig.name for sig in spec.signals})       # the systems' connectors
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
    (drifting) logging times. The wrapper carries OMSimulator's settings for the run
    (Jacobi with refresh=all, tolerance 1e-4, clock sum), and the master sets parameters
    before initialization mode: with these every recorded signal agrees (12 s in
    docs/interop.md; the first 4 s here, to keep the suite short)."""
    spec = load_system(str(ROOT / "scenarios" / "thirdparty" / f"{case}.ssd"))
    assert (spec.algorithm, spec.algorithm_options, spec.tolerance, spec.clock) == \
        ("jacobi", {"refresh": "all"}, 1e-4, "sum")
    cmp, n, total = _against_omsimulator(case, spec, step=1e-3, until=4.01)
    bad = [s.name for s in cmp.signals if not s.passed]
    # we record every variable OMSimulator records but the table's own columns (6: it names
    # them model.root.BC.*); all 190 parameter values are equal (docs/interop.md)
    assert n == total - 6
    assert bad == [], bad


@pytest.mark.parametrize("setting, value", [("algorithm_options", {"refresh": False}), ("tolerance", None),
                                            ("clock", "grid")])
def test_embrace_leaves_the_tube_without_each_of_omsimulators_settings(setting, value):
    """Each of the three settings is needed: the Dymola FMUs' own solvers (rtol 1e-4) answer a
    different call sequence, a missing tolerance or a step that differs from OMSimulator's in
    its last bits with differences of their own tolerance's size, which the algebraic
    internals amplify near the consumer's flow reversal (docs/interop.md)."""
    spec = load_system(str(ROOT / "scenarios" / "thirdparty" / "embrace1.ssd"))
    setattr(spec, setting, value)
    cmp, n, total = _against_omsimulator("embrace1", spec, step=1e-3, until=4.01)
    bad = [s.name for s in cmp.signals if not s.passed]
    assert len(bad) >= 10, (setting, bad)
    assert all(b.startswith(("root.ECS_HW.", "root.Consumer.")) for b in bad), bad


def test_dcmotor_runs_unchanged_as_model_exchange_and_equals_omsimulator():
    """SSP 2.0 from easySSP: a nested system, inline .ssv bindings that differ from the FMUs'
    starts, Nm/N.m units, three Dymola 2024x FMUs with implementation="ModelExchange", all
    integrated by the master's CVODE."""
    spec = load_system(str(THIRD / "dcmotor" / "dcmotor.ssp"))
    assert {c.implementation for c in spec.components} == {"ModelExchange"}
    cmp, n, total = _against_omsimulator("dcmotor", spec, prefix="DC-Motor.", step=1e-3)
    bad = sorted(s.name for s in cmp.signals if not s.passed)
    # OMSimulator records the top system's three output connectors as 0 over the whole run;
    # we record what drives them, the sub-system's connectors of the same name (which agree)
    ref = read_result(str(THIRD / "dcmotor" / "omsimulator_result.csv"))
    quirk = sorted(f"DC-Motor.{c}" for c in ("M_mot", "wB", "I"))
    assert all((ref[c] == 0).all() for c in quirk)
    assert n == total == 30 and bad == quirk, (n, total, bad)
    good = {s.name for s in cmp.signals if s.passed}
    assert {f"DC-Motor.SuT.{c}" for c in ("M_mot", "wB", "I")} <= good


def test_dcmotor_me_test_three_uncoupled_fmus_under_cvode(tmp_path):
    """dcmotorMETest: the three FMUs alone (nothing connected, their own start values) as
    Model Exchange with relative tolerance 1e-4, as OMSimulator's script builds it."""
    import zipfile
    with zipfile.ZipFile(THIRD / "dcmotor" / "dcmotor.ssp") as zf:
        for n in ("edrive_mass", "emachine_model", "stimuli_model"):
            zf.extract(f"resources/{n}.fmu", tmp_path)
    comps = "".join(f'<ssd:Component name="{n}" source="resources/{n}.fmu" implementation="ModelExchange"/>'
                    for n in ("edrive_mass", "emachine_model", "stimuli_model"))
    ssd = tmp_path / "dcmotorMETest.ssd"
    ssd.write_text('<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription version="2.0" '
                   'name="default" xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription">'
                   f'<ssd:System name="default"><ssd:Elements>{comps}</ssd:Elements></ssd:System>'
                   '<ssd:DefaultExperiment startTime="0" stopTime="10"/></ssd:SystemStructureDescription>')
    spec = load_system(str(ssd))
    cmp, n, total = _against_omsimulator("dcmotorMETest", spec, prefix="default.", step=1e-3,
                                         tolerance=1e-4, allow_unconnected=True)
    bad = [s.name for s in cmp.signals if not s.passed]
    assert n == total and not bad, (n, total, bad)


@pytest.mark.parametrize("case, ssp, me", [("LinearTransformation1", "LinearTransformation1/LinearTransformation.ssp", False),
                                          ("LinearTransformation2", "LinearTransformation1/LinearTransformation.ssp", True),
                                          ("LinearTransformation3", "LinearTransformation3/LinearTransformation3.ssp", False)])
def test_linear_transformations_equal_omsimulator_on_every_signal(case, ssp, me):
    """OpenModelica 1.24 FMUs in SSP 2.0 files that OMSimulator 3 wrote: transformations on
    connections (1), the same system with the FMUs as Model Exchange (2, as its script sets a
    CVODE solver), transformations inside an .ssv and an .ssm (3); inputs and outputs alike."""
    spec = load_system(str(THIRD / ssp))
    if me:
        for c in spec.components:
            c.implementation = "ModelExchange"
    cmp, n, total = _against_omsimulator(case, spec, prefix="default.", step=1e-3, allow_unconnected=True)
    assert n == total == 5 and cmp.passed, [s.summary() for s in cmp.failed]


def test_an_openmodelica_fmu_in_our_walking_loop(built_fmus, tmp_path):
    """scenarios/thirdparty/walking_om_sensor.ssd: OpenModelica's Gain FMU (k = 1) between the
    plant's angle and the controller: a C FMU of another tool in the loop, and, Gauss-Seidel
    stepping it right after the plant, the run equals walking.ssd bit for bit."""
    import zipfile
    with zipfile.ZipFile(THIRD / "LinearTransformation1" / "LinearTransformation.ssp") as zf:
        zf.extract("resources/Gain.fmu", tmp_path)
    text = (ROOT / "scenarios" / "thirdparty" / "walking_om_sensor.ssd").read_text()
    text = text.replace('source="../../fmus/thirdparty/Gain.fmu"', f'source="{tmp_path}/resources/Gain.fmu"')
    text = text.replace('source="../../fmus/', f'source="{built_fmus}/')
    ssd = tmp_path / "walking_om_sensor.ssd"
    ssd.write_text(text)
    walk = (ROOT / "scenarios" / "walking.ssd").read_text().replace('source="../fmus/', f'source="{built_fmus}/')
    (tmp_path / "walking.ssd").write_text(walk)
    swapped = simulate(load_system(str(ssd)), stop=0.5)
    ours = simulate(load_system(str(tmp_path / "walking.ssd")), stop=0.5)
    assert swapped.ok and ours.ok, swapped.message
    assert swapped.settings["order"] == ["reference", "disturbance", "plant", "sensor", "controller"]
    assert swapped.components["sensor"]["generationTool"].startswith("OpenModelica")
    cols = [c for c in ours.columns]
    pick = [swapped.columns.index(c) for c in cols]
    assert [tuple(r[i] for i in pick) for r in swapped.rows] == list(ours.rows)
