"""Streaming results: Parquet, --record globs, no pandas on the run path, compare's index cache."""
import subprocess
import sys

import numpy as np
import pytest

from cosim import load_system, simulate
from cosim.errors import ConfigError


@pytest.fixture(scope="module")
def native(scenario_ssd):
    return load_system(str(scenario_ssd("walking_native")))


@pytest.mark.fmu
def test_record_globs_keep_time_and_the_matching_outputs_only(native):
    full = simulate(native, stop=0.05)
    r = simulate(native, stop=0.05, record=["plant.*", "controller.U_eq"])
    assert r.columns == ["time", "controller.U_eq"] + [c for c in full.columns if c.startswith("plant.")]
    idx = [full.columns.index(c) for c in r.columns]
    assert [tuple(row[i] for i in idx) for row in full.rows] == list(r.rows)
    assert r.settings["record"] == ["plant.*", "controller.U_eq"]
    with pytest.raises(ConfigError, match="'nothing\\*' matches no output"):
        simulate(native, stop=0.05, record=["plant.phi", "nothing*"])


@pytest.mark.fmu
def test_parquet_streams_row_groups_and_reads_back_bit_for_bit(native, tmp_path, monkeypatch):
    import pyarrow.parquet as pq
    from cosim import results
    from cosim.compare import read_result
    from cosim import results_parquet
    monkeypatch.setattr(results_parquet, "PARQUET_CHUNK", 64)   # where the recorder reads it
    rec = results.recorder_for(str(tmp_path / "run.parquet"))
    assert isinstance(rec, results.ParquetRecorder)
    r = simulate(native, stop=0.5, recorder=rec)
    path, side, note = rec.commit(r)
    assert note is None and path.endswith("run.parquet")
    ref = simulate(native, stop=0.5)
    assert pq.ParquetFile(path).num_row_groups == -(-501 // 64)        # written as the run went
    df = read_result(path)
    assert list(df.columns) == ref.columns
    assert np.array_equal(df.to_numpy(), np.array(ref.rows))            # doubles, bit for bit
    assert np.array_equal(r.df.to_numpy(), np.array(ref.rows)) and list(r.rows) == ref.rows
    import json
    doc = json.load(open(side))
    assert doc["format"] == "parquet" and doc["rows"] == 501
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.fmu
def test_cli_writes_parquet_by_suffix_or_flag_and_compare_reads_it(scenario_ssd, tmp_path):
    ssd = str(scenario_ssd("walking_native"))
    run = lambda *a: subprocess.run([sys.executable, "-m", "cosim", "run", ssd, "--stop", "0.1", "--quiet",
                                     "--no-plots", *a], capture_output=True, text=True, cwd=tmp_path)
    p = run("--out", "a.parquet", "--record", "plant.*")
    assert p.returncode == 0, p.stderr
    p = run("--out", "b.dat", "--format", "parquet")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "b.dat").read_bytes()[:4] == b"PAR1"
    p = run("--out", "c.csv")
    assert p.returncode == 0, p.stderr
    c = subprocess.run([sys.executable, "-m", "cosim", "compare", "c.csv", "a.parquet"], capture_output=True,
                       text=True, cwd=tmp_path)
    assert c.returncode == 0 and "8 of 8 signals pass" in c.stdout, c.stdout + c.stderr   # with plant.U_v
    bad = run("--out", "d.csv", "--record", "plant.nope")
    assert bad.returncode == 2 and "matches no output" in bad.stderr and "Traceback" not in bad.stderr


def test_versions_do_not_import_pandas():
    code = ("import sys, cosim.results as r; v = r.versions(); "
            "print('pandas' in sys.modules, 'matplotlib' in sys.modules, sorted(v))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.startswith("False False") and "'pandas'" in out and "'fmpy'" in out


def test_compare_finds_the_tube_indices_once_with_the_same_verdicts():
    import pandas as pd
    from cosim import compare
    t = np.linspace(0, 10, 2001)
    ref = pd.DataFrame({"time": t, "a.x": np.sin(t), "a.y": np.cos(3 * t)})
    test = pd.DataFrame({"time": t, "a.x": np.sin(t) + 1e-4, "a.y": np.cos(3 * t) + 5e-3})
    calls = []
    from cosim import compare_tube          # where envelope looks _interp_index up
    orig = compare_tube._interp_index
    compare_tube._interp_index = lambda *a: calls.append(1) or orig(*a)
    try:
        c = compare.compare_frames(test, ref)
    finally:
        compare_tube._interp_index = orig
    assert len(calls) == 2          # once per side for both signals, not per signal
    alone = [compare.compare_signal(n, t, test[n].to_numpy(), t, ref[n].to_numpy()) for n in ("a.x", "a.y")]
    assert [s.summary() for s in c.signals] == [s.summary() for s in alone]
    assert [s.passed for s in c.signals] == [True, False]


def test_parquet_keeps_every_fmi_type_as_the_csv_does(tmp_path, reference_fmus):
    """Integer, Boolean, String (FMI 2 Feedthrough) and array (FMI 3 StateSpace) columns in
    Parquet: typed columns, the same values as the CSV of the same run, read alike by compare."""
    import pyarrow.parquet as pq
    from cosim.compare import read_result
    shared = reference_fmus
    for fmu, expect in ((shared / "fmi2" / "Feedthrough.fmu",
                         {"Feedthrough.Int32_output": "int64", "Feedthrough.Boolean_output": "bool",
                          "Feedthrough.String_output": "string", "Feedthrough.Enumeration_output": "int64"}),
                        (shared / "fmi3" / "StateSpace.fmu", {"StateSpace.y": "list<element: double>"})):
        outs = {}
        for suffix in (".csv", ".parquet"):
            out = tmp_path / f"{fmu.stem}{suffix}"
            p = subprocess.run([sys.executable, "-m", "cosim", "run", str(fmu), "--out", str(out), "--quiet"],
                               capture_output=True, text=True, cwd=tmp_path)
            assert p.returncode == 0, p.stderr
            outs[suffix] = out
        schema = pq.read_schema(outs[".parquet"])
        for name, typ in expect.items():
            assert str(schema.field(name).type) == typ, (name, schema.field(name).type)
        a, b = read_result(str(outs[".csv"])), read_result(str(outs[".parquet"]))
        assert list(a.columns) == list(b.columns)
        for c in a.columns:
            if c in a.attrs.get("strings", ()):
                assert (a[c].astype(str) == b[c].astype(str)).all(), c
            else:             # array elements too: the CSV writes them with %.17g, which reads back exactly
                np.testing.assert_array_equal(a[c].to_numpy(dtype=float), b[c].to_numpy(dtype=float), err_msg=c)
