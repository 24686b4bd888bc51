"""The CSV writer's fast path (cosim/csvtext.py): byte for byte what
``float.__repr__`` writes, on over a million doubles, through the recorder and write_csv."""
import enum
import hashlib
import math
import random
import struct
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cosim import csvtext, results, results_csv
from cosim.master import Columns

ROOT = Path(__file__).resolve().parents[1]
W = 24          # the walking system's width


def reference(rows) -> bytes:
    """What the writers wrote before the fast path, spelled out independently of csvtext."""
    return "".join(",".join(map(float.__repr__, r)) + "\n" for r in rows).encode()


def as_rows(values, width=W):
    return [tuple(values[i:i + width]) for i in range(0, len(values), width)]


def check(values, chunk=2048):
    """Every chunk formatted by the fast path itself (not its fallback), equal to repr."""
    rows = as_rows(values)
    for i in range(0, len(rows), chunk):
        part = rows[i:i + chunk]
        fast = csvtext._fast(part)
        assert fast is not None, "the fast path refused a chunk of floats"
        want = reference(part)
        if fast != want:       # name the first value that differs
            for a, b in zip(fast.split(b"\n"), want.split(b"\n")):
                for x, y in zip(a.split(b","), b.split(b",")):
                    assert x == y
            assert fast == want


def nextafters(x, k=3):
    out = [x]
    lo = hi = x
    for _ in range(k):
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
        out += [lo, hi]
    return out


def edge_values():
    v = [0.0, -0.0, 1.0, -1.0, 2.0, 10.0, 100.0, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, math.pi, math.e,
         float("nan"), float("inf"), -float("inf"), 5e-324, -5e-324, 1e-323, 2.2250738585072014e-308,
         2.225073858507201e-308, 1.7976931348623157e308, -1.7976931348623157e308, 2.0 ** 53,
         2.0 ** 53 + 2, 2.0 ** 63, 2.0 ** 64, 123456789.125, 1e22, 1e23, 1e-300, 1e300]
    for x in (1e16, 1e15, 1e17, 1e-4, 1e-5, 1e-6, 1e-9, 1e-10, 1e-99, 1e-100, 1e99, 1e100, 9999999999999998.0,
              0.0001, 0.00001, 9.999999999999999e-05, 9.99999999999999e-06, 1.5e-05, 1e-7):
        v += nextafters(x) + [-y for y in nextafters(x)]
    for e in range(-324, 309):        # every power of ten, and its halves and neighbours
        for m in (1.0, 1.5, 5.0, 9.999999999999999):
            x = m * 10.0 ** e if -308 < e < 308 else float(f"{m}e{e}")
            if math.isfinite(x):
                v += [x, -x]
    return v


def test_fast_equals_repr_on_random_bit_patterns():
    rng = random.Random(20261216)
    n = 1_000_008       # a multiple of the width
    values = list(struct.unpack(f"{n}d", struct.pack(f"{n}Q", *(rng.getrandbits(64) for _ in range(n)))))
    assert sum(map(math.isnan, values)) > 100       # NaNs of every payload are among them
    check(values)


def test_fast_equals_repr_in_typical_ranges_and_at_the_edges():
    rng = random.Random(7)
    values = []
    for e in range(-12, 20):          # uniform and Gaussian values of every scale a run sees
        s = 10.0 ** e
        values += [rng.uniform(-1, 1) * s for _ in range(4000)]
        values += [rng.gauss(0, 1) * s for _ in range(2000)]
    values += [float(rng.randint(-10 ** 6, 10 ** 6)) for _ in range(20000)]         # integral values
    values += [round(rng.uniform(-10, 10), rng.randint(0, 6)) for _ in range(20000)]  # short decimals
    values += [k * 1e-3 for k in range(20000)]                                         # a time axis
    edges = edge_values()
    values += edges
    rng.shuffle(values)
    values += edges                   # and once in order: long runs of the same kind
    values += [0.0] * (-len(values) % W)
    assert len(values) > 200_000
    check(values)
    check(values, chunk=7)            # small chunks: first and last rows of a chunk everywhere


def test_dense_and_sparse_fixes_agree(monkeypatch):
    """A chunk with many fixes takes the vectorised pass, one with few the splices: both are
    repr; forcing each one for every chunk gives the same bytes."""
    rng = random.Random(3)
    values = []
    for e in (-5, -6, -7, -8, -9, -10):
        values += [rng.uniform(-1, 1) * 10.0 ** e for _ in range(6000)]
    values += [1e-5, 1e-6, 1e-7, 1e-8, 1e-9, -1e-5, 2e-6, 3e-5, float("nan"), 1.0, 0.5] * 100
    rng.shuffle(values)
    values += [0.0] * (-len(values) % W)
    for sparse in (0, 10 ** 9, csvtext.SPARSE):
        monkeypatch.setattr(csvtext, "SPARSE", sparse)
        check(values)


def test_fast_equals_repr_on_a_real_walking_run():
    """tests/data/walking_ref.csv was written with repr: reading its doubles and writing them
    again gives the file, byte for byte."""
    data = (ROOT / "tests" / "data" / "walking_ref.csv").read_bytes()
    head, body = data.split(b"\n", 1)
    rows = [tuple(map(float, ln.split(b","))) for ln in body.splitlines()]
    assert len(rows) == 1001 and len(rows[0]) == len(head.split(b","))
    assert csvtext._fast(rows) == body == reference(rows)
    assert csvtext.lines(rows) == body


def test_values_that_are_not_floats_do_not_crash_and_keep_their_old_text():
    f64 = np.float64(0.1)
    rows = [(0.0, f64, 1.5e-7), (1.0, 2.0, 3.0)]
    out = csvtext.lines(rows)                      # a float subclass: repr
    assert out == b"0.0,0.1,1.5e-07\n1.0,2.0,3.0\n" == reference(rows)
    # where float.__repr__ raised mid-run: the master's cell
    odd = [(0.0, 3, True), (1.0, None, "a,b"), (2.0, 2 ** 70, -0.0), (3.0, float("nan"), 1e-5)]
    assert csvtext.lines(odd) == b'0.0,3,True\n1.0,None,"a,b"\n2.0,1180591620717411303424,-0.0\n3.0,nan,1e-05\n'
    assert csvtext.lines(odd) == csvtext.repr_lines(odd)
    # as many '.' as values, but not all floats: a text with a dot, a list, an object
    assert csvtext.lines([(0.0, "a.b")]) == b"0.0,a.b\n"
    assert csvtext.lines([(0.0, [1.5, 2.5], 3)]) == b'0.0,"[1.5, 2.5]",3\n'
    assert csvtext.lines([(0.0, {"k": 1.5})]) == b"0.0,{'k': 1.5}\n"
    assert csvtext.lines([]) == b""
    # a chunk of several pieces: the one with a float subclass takes the pure-Python path
    rng = random.Random(9)
    rows = [tuple(rng.uniform(-1, 1) * 10.0 ** rng.randint(-7, 17) for _ in range(W)) for _ in range(1500)]
    rows[700] = (np.float64(1e-5),) + rows[700][1:]
    assert len(rows) > 2 * csvtext.PIECE and csvtext._fast(rows[512:1024]) is None
    assert csvtext.lines(rows) == reference(rows)
    # an Enum member: its value, on both paths
    E = enum.Enum("E", {"A": 1.5, "B": 2})
    for rows in ([(0.0, E.A)], [(0.0, E.B)]):
        assert csvtext.lines(rows) == csvtext.repr_lines(rows)
    assert csvtext.lines([(0.0, E.A, E.B)]) == b"0.0,1.5,2\n"


def test_without_orjson_the_pure_python_path_writes_the_same(monkeypatch):
    rng = random.Random(11)
    rows = as_rows([rng.uniform(-1, 1) * 10.0 ** rng.randint(-12, 18) for _ in range(W * 3000)]
                   + [float("inf"), 1e-5, 1e-7, -0.0] * W)
    fast = csvtext.lines(rows)
    monkeypatch.setattr(csvtext, "_orjson", None)
    assert not csvtext.fast_available()
    assert csvtext.lines(rows) == fast == reference(rows)


def test_cosim_csv_fast_0_turns_the_fast_path_off():
    code = "import cosim.csvtext as c; print(c.fast_available())"
    out = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          env=dict(__import__("os").environ, COSIM_CSV_FAST=v)).stdout.strip() for v in ("0", "1")]
    assert out == ["False", "True"]


def test_an_orjson_that_formats_a_probe_value_otherwise_is_not_used(monkeypatch):
    import orjson

    class Drifted:     # e.g. a version that writes "1e16" for 1e+16
        @staticmethod
        def dumps(x):
            return orjson.dumps(x).replace(b"e+", b"e")
    monkeypatch.setattr(csvtext, "_orjson", Drifted)
    monkeypatch.setattr(csvtext, "_checked", False)
    assert not csvtext.fast_available()
    assert csvtext.lines([(1e16, 0.5)]) == b"1e+16,0.5\n"


def _record(path, rows, columns) -> bytes:
    rec = results.CsvRecorder(str(path))
    rec.open(columns)
    for r in rows:
        rec.record(r)
    rec.close()
    data = Path(rec.tmp).read_bytes()
    assert rec.sha.hexdigest() == hashlib.sha256(data).hexdigest() and rec.n == len(rows)
    rec.abort()
    return data


def _rows(n=4099):
    rng = random.Random(5)
    rows = [tuple([k * 1e-3] + [rng.uniform(-1, 1) * 10.0 ** rng.randint(-11, 17) for _ in range(W - 1)])
            for k in range(n)]
    rows[17] = rows[17][:3] + (float("nan"), float("-inf"), 1e-5, 1e-7) + rows[17][7:]
    rows[2100] = (0.0,) * W
    return rows


@pytest.mark.parametrize("chunk", [results.CHUNK, 5])
def test_recorder_and_write_csv_files_are_identical_with_and_without_the_fast_path(tmp_path, monkeypatch,
                                                                                  chunk):
    monkeypatch.setattr(results_csv, "CHUNK", chunk)    # where the recorder and write_csv read it
    cols = ["time"] + [f"c.v{i}" for i in range(W - 1)]
    rows = _rows()
    want = (",".join(f'"{c}"' for c in cols) + "\n").encode() + reference(rows)
    fast = _record(tmp_path / "fast.csv", rows, cols)
    results.write_csv(SimpleNamespace(columns=cols, rows=rows), str(tmp_path / "whole.csv"))
    monkeypatch.setattr(csvtext, "_orjson", None)
    plain = _record(tmp_path / "plain.csv", rows, cols)
    results.write_csv(SimpleNamespace(columns=cols, rows=rows), str(tmp_path / "whole_plain.csv"))
    assert fast == plain == want
    assert (tmp_path / "whole.csv").read_bytes() == (tmp_path / "whole_plain.csv").read_bytes() == want


def test_a_recorded_list_is_copied_and_typed_columns_keep_their_cells(tmp_path):
    row = [0.0, 1.5]
    rec = results.CsvRecorder(str(tmp_path / "l.csv"))
    rec.open(["time", "a.x"])
    rec.record(row)
    row[1] = 99.0                     # the caller reuses its list: what was recorded stays
    rec.record(row)
    rec.close()
    assert Path(rec.tmp).read_bytes() == b'"time","a.x"\n0.0,1.5\n0.0,99.0\n'
    rec.abort()
    cols = Columns(["time", "a.n", "a.b", "a.s"], ["Real", "Integer", "Boolean", "String"])
    rows = [(0.0, 3, True, "x,y"), (1e-5, -2, False, "z")]
    data = _record(tmp_path / "t.csv", rows, cols)
    assert data == b'"time","a.n","a.b","a.s"\n0.0,3,True,"x,y"\n1e-05,-2,False,z\n'
    results.write_csv(SimpleNamespace(columns=cols, rows=rows), str(tmp_path / "tw.csv"))
    assert (tmp_path / "tw.csv").read_bytes() == data


def test_the_recording_bench_runs_both_paths_and_restores_the_fast_one(capsys, tmp_path, monkeypatch):
    import tempfile
    from legsea_tools.bench import _recording
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    before = csvtext._orjson
    _recording(1, rows=3000)
    out = capsys.readouterr().out
    for text in ("CSV ", "CSV, pure Python", "Parquet", "speed-up over the pure-Python path", "target CSV <= 3 us/row:"):
        assert text in out
    assert csvtext._orjson is before and list(tmp_path.iterdir()) == []
