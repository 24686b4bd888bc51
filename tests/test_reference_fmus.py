"""The FMI Reference FMUs (../shared/reference-fmus, FMUs nobody on this project wrote), FMI 2
and FMI 3 builds: each run alone in its default experiment must reproduce its published
result within cosim compare's default tube, record every output whatever its type, and end
orderly when it asks to terminate. Typed connections between them."""
import json

import numpy as np
import pandas as pd
import pytest

from cosim import ConfigError
from cosim.compare import Tolerance, compare_files, read_result
from cosim.master import cell, recorded_outputs, simulate
from cosim.results import CsvRecorder
from cosim.ssp import load_system

from conftest import REFERENCE_FMUS as REF

pytestmark = pytest.mark.usefixtures("reference_fmus")     # skipped, or failed under CI, without them

# Clocks has no CoSimulation interface (ModelExchange/ScheduledExecution only) and Roberts'
# published CSV is a copy of BouncingBall's (README there): both are checked separately below.
MODELS = {"fmi2": ["BouncingBall", "Dahlquist", "Stair", "VanDerPol", "Feedthrough", "Resource"],
          "fmi3": ["BouncingBall", "Dahlquist", "Stair", "VanDerPol", "Feedthrough", "Resource",
                   "StateSpace"]}
CASES = [(v, m) for v, ms in MODELS.items() for m in ms]


def run_reference(version, model, tmp_path):
    """``model`` alone, as `cosim run <fmu>` runs it: start/stop/step from its
    DefaultExperiment; where it has no stepSize, the published CSV's grid."""
    fmu = REF / version / f"{model}.fmu"
    spec = load_system(str(fmu))
    t = pd.read_csv(REF / f"{model}_out.csv")["time"].to_numpy()
    from fmpy import read_model_description
    ex = read_model_description(str(fmu)).defaultExperiment
    step = None if ex.stepSize else float(round(t[1] - t[0], 12))
    out = tmp_path / f"{version}_{model}.csv"
    rec = CsvRecorder(str(out))
    result = simulate(spec, step=step, recorder=rec)
    rec.commit(result)
    return spec, result, out


@pytest.mark.parametrize("version, model", CASES, ids=[f"{v}-{m}" for v, m in CASES])
def test_reference_fmu_reproduces_its_published_result(version, model, tmp_path):
    spec, result, out = run_reference(version, model, tmp_path)
    assert result.ok, result.message
    # every output is recorded, whatever its type
    from fmpy import read_model_description
    md = read_model_description(str(REF / version / f"{model}.fmu"))
    outs = [v.name for v in recorded_outputs(md)]
    assert outs and result.columns == ["time"] + [f"{model}.{n}" for n in outs]
    mapping = {f"{model}.{n}": n for n in outs}
    test = read_result(str(out), mapping)
    ref = read_result(str(REF / f"{model}_out.csv"))
    # the FMI 2 builds lack the FMI 3-only types; their columns are absent there
    signals = [c for c in ref.columns if c != "time" and (version == "fmi3" or c in test.columns)]
    assert len(signals) >= (len(ref.columns) - 1 if version == "fmi3" else 1)
    # (signals are globs: an array element y[1] would be a character class, so FMI 3 compares all)
    c = compare_files(str(out), str(REF / f"{model}_out.csv"), mapping=mapping,
                      signals=None if version == "fmi3" else signals, tolerance=Tolerance())
    assert c.passed, [(s.name, s.reason) for s in c.failed]
    assert {s.name for s in c.signals} == set(signals)
    side = json.loads(out.with_suffix(".json").read_text())
    if model == "Stair":   # asks to terminate when its counter reaches 10, at t = 9
        assert result.ended_by == {"component": "Stair", "time": 9.0}
        assert side["terminated"] == {"component": "Stair", "time": 9.0}
        assert "requested termination at t=9.0" in result.message
        assert result.rows[-1] == (9.0, 10) and len(result.rows) == 46
    else:
        assert not result.ended_by and "terminated" not in side


def test_the_tube_catches_a_wrong_value(tmp_path):
    """The comparison above is not vacuous: one counter step off, a wrong String, a
    wrong Boolean and a wrong array element each fail."""
    _, _, out = run_reference("fmi2", "Stair", tmp_path)
    df = pd.read_csv(out)
    df.loc[20, "Stair.counter"] += 1
    bad = tmp_path / "bad.csv"
    df.to_csv(bad, index=False)
    c = compare_files(str(bad), str(REF / "Stair_out.csv"), mapping={"Stair.counter": "counter"})
    assert not c.passed
    _, _, out = run_reference("fmi3", "Feedthrough", tmp_path)
    text = out.read_text()
    for old, new in ((",Set me!,", ",Set you!,"), (",False,", ",True,")):
        bad.write_text(text.replace(old, new))
        test = read_result(str(bad))
        mapping = {c: c.split(".", 1)[1] for c in test.columns if c != "time"}
        c = compare_files(str(bad), str(REF / "Feedthrough_out.csv"), mapping=mapping)
        assert [s.name for s in c.failed] == (["String_output"] if "Set" in old else ["Boolean_output"])
    _, _, out = run_reference("fmi3", "StateSpace", tmp_path)
    lines = out.read_text().splitlines()
    t, y = lines[5].split(",")
    lines[5] = t + "," + " ".join(y.split()[:2] + [repr(2 * float(y.split()[2]))])
    bad.write_text("\n".join(lines) + "\n")
    c = compare_files(str(bad), str(REF / "StateSpace_out.csv"), mapping={"StateSpace.y": "y"})
    assert [s.name for s in c.failed] == ["y[3]"]


def test_outputs_of_every_type_are_written_as_fmpy_writes_them(tmp_path):
    _, result, out = run_reference("fmi3", "Feedthrough", tmp_path)
    header, first = out.read_text().splitlines()[:2]
    names = [h.strip('"') for h in header.split(",")]
    row = dict(zip(names, first.split(",")))
    assert row["Feedthrough.Int8_output"] == "0"
    assert row["Feedthrough.Boolean_output"] == "False"          # str(numpy.bool_) in fmpy.util.write_csv
    assert row["Feedthrough.String_output"] == "Set me!"
    assert row["Feedthrough.Binary_output"] == "666f6f"          # hex, as the published CSV
    assert row["Feedthrough.Enumeration_output"] == "1"
    assert row["Feedthrough.Float64_continuous_output"] == "0.0"
    assert cell(True) == "True" and cell(3) == "3" and cell(0.1) == "0.1"
    assert cell((1.0, 2.5)) == "1 2.5" and cell('a,"b"') == '"a,""b"""' and cell(b"foo") == "666f6f"
    # (fmpy.util.read_csv reads numbers only; pandas reads every column back)
    back = pd.read_csv(out)
    assert back["Feedthrough.String_output"][0] == "Set me!" and len(back) == len(result.rows)
    assert back["Feedthrough.Boolean_output"].dtype == bool


def test_clocks_and_roberts_are_refused_or_run_as_far_as_meaningful(tmp_path):
    with pytest.raises(ConfigError, match="does not support co-simulation nor Model Exchange "
                                          r"\(it has scheduledExecution only\)"):
        simulate(load_system(str(REF / "fmi3" / "Clocks.fmu")))
    # Roberts: its published CSV is BouncingBall's, and its default experiment (1e-5 .. 1e8 s)
    # would take a fixed-step run hours: run a short window and check that it stays finite
    r = simulate(load_system(str(REF / "fmi3" / "Roberts.fmu")), start=0.0, stop=1.0, step=0.01)
    assert r.ok and np.all(np.isfinite(r.df.drop(columns="time").to_numpy(dtype=float)))


def _ssd(tmp_path, components, connections, name="typed"):
    comps = "\n".join(f'<ssd:Component name="{n}" type="application/x-fmu-sharedlibrary" '
                      f'source="{src}"/>' for n, src in components)
    cons = "\n".join(f'<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" '
                     f'endConnector="{d}"/>' for a, b, c, d in connections)
    p = tmp_path / f"{name}.ssd"
    p.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="{name}"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="{name}"><ssd:Elements>{comps}</ssd:Elements>
  <ssd:Connections>{cons}</ssd:Connections></ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.3"/>
</ssd:SystemStructureDescription>
""")
    return p


TYPED = {"fmi2": [("Int32_output", "Int32_input"), ("Boolean_output", "Boolean_input"),
                  ("String_output", "String_input"), ("Enumeration_output", "Enumeration_input"),
                  ("Float64_continuous_output", "Float64_continuous_input")],
         "fmi3": [("Int32_output", "Int32_input"), ("Boolean_output", "Boolean_input"),
                  ("String_output", "String_input"), ("Enumeration_output", "Enumeration_input"),
                  ("Float64_continuous_output", "Float64_continuous_input")]}


@pytest.mark.parametrize("src, dst", [("fmi2", "fmi2"), ("fmi3", "fmi3"), ("fmi2", "fmi3"), ("fmi3", "fmi2")])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_integer_boolean_string_enumeration_signals_are_connected(tmp_path, src, dst, algorithm):
    pairs = [p for p in TYPED[src]]
    ssd = _ssd(tmp_path, [("a", REF / src / "Feedthrough.fmu"), ("b", REF / dst / "Feedthrough.fmu")],
               [("a", o, "b", i) for o, i in pairs])
    values = {"a.Int32_input": 7, "a.Boolean_input": True, "a.String_input": "hello, world",
              "a.Enumeration_input": 2, "a.Float64_continuous_input": 1.5}
    r = simulate(load_system(str(ssd)), step=0.1, overrides=values, allow_unconnected=True,
                 algorithm=algorithm)
    assert r.ok, r.message
    df = r.df
    last = df.iloc[-1]
    assert last["b.Int32_output"] == 7 and isinstance(last["b.Int32_output"], (int, np.integer))
    assert bool(last["b.Boolean_output"]) is True
    assert last["b.String_output"] == "hello, world"
    assert last["b.Enumeration_output"] == 2 and last["b.Float64_continuous_output"] == 1.5
    # a CSV with a comma inside a String reads back
    rec = CsvRecorder(str(tmp_path / "t.csv"))
    r = simulate(load_system(str(ssd)), step=0.1, overrides=values, allow_unconnected=True, recorder=rec)
    rec.commit(r)
    back = pd.read_csv(tmp_path / "t.csv")
    assert list(back["b.String_output"])[-1] == "hello, world"


def test_connections_of_different_types_are_refused(tmp_path):
    ssd = _ssd(tmp_path, [("a", REF / "fmi2" / "Feedthrough.fmu"), ("b", REF / "fmi3" / "Feedthrough.fmu")],
               [("a", "Boolean_output", "b", "Int32_input"), ("a", "String_output", "b", "Float64_continuous_input"),
                ("a", "Int32_output", "b", "Int8_input"), ("b", "Binary_output", "a", "String_input")])
    with pytest.raises(ConfigError) as e:
        simulate(load_system(str(ssd)), step=0.1, allow_unconnected=True)
    text = "\n".join(e.value.problems)
    assert "a.Boolean_output is Boolean but b.Int32_input is Int32" in text
    assert "a.String_output is String but b.Float64_continuous_input is Float64" in text
    assert "b.Binary_output is a Binary variable" in text
    assert "Int8_input" not in text     # Int32 -> Int8: both Integer, allowed
    assert len(e.value.problems) == 3


def test_a_termination_request_inside_a_system_ends_it_orderly(tmp_path):
    """Stair (FMI 3) drives a Feedthrough (FMI 2) Integer input: the run ends at t = 9 with
    both FMUs' outputs recorded there."""
    ssd = _ssd(tmp_path, [("stair", REF / "fmi3" / "Stair.fmu"), ("f", REF / "fmi2" / "Feedthrough.fmu")],
               [("stair", "counter", "f", "Int32_input")])
    r = simulate(load_system(str(ssd)), stop=10.0, step=0.2, allow_unconnected=True)
    assert r.ok and r.ended_by == {"component": "stair", "time": 9.0}
    assert r.rows[-1][0] == 9.0
    df = r.df
    assert df["stair.counter"].iloc[-1] == 10
    assert list(df["f.Int32_output"].iloc[:-1]) == list(df["stair.counter"].iloc[:-1])


def test_cosim_validate_check_and_doctor_take_fmi3(capsys):
    import cosim.cli
    fmus = sorted(str(p) for p in (REF / "fmi3").glob("*.fmu"))
    assert cosim.cli.main(["validate", *fmus]) == 0
    out = capsys.readouterr().out
    assert out.count("no problems found") == len(fmus) == 9
    assert cosim.cli.main(["check", str(REF / "fmi3" / "Feedthrough.fmu")]) == 0
    assert cosim.cli.main(["doctor", str(REF / "fmi3" / "Stair.fmu")]) == 0
    out = capsys.readouterr().out
    assert "FMI 3.0 co-simulation" in out and "binaries/x86_64-linux/Stair.so is there" in out
