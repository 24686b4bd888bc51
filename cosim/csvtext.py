"""Rows of doubles as CSV text, fast, byte for byte what ``float.__repr__`` writes.

The CSV writers (:mod:`cosim.results`) write a row of a Real-only system as
``",".join(map(float.__repr__, row))``. That costs about 0.45 us per value (12 us for a
24-column row); :func:`lines` formats a chunk of rows at once instead:

1. one ``orjson.dumps`` of the chunk (a list of rows): orjson writes every finite double with
   the shortest digits that read back to it, which are the digits ``repr`` writes;
2. the rows are cut out of the JSON array (``],[`` becomes a line break);
3. the three textual differences from ``repr`` are fixed (``_fix_exponents``; a few fixes are
   spliced in, many made in vectorised numpy passes):

   - orjson writes a one-digit negative exponent (``1.5e-7``), repr two (``1.5e-07``);
   - orjson writes exponent -5 in fixed notation (``0.000015``), repr as ``1.5e-05`` (repr's
     fixed notation is for -4 <= exponent < 16, orjson's for -5 <= exponent < 16);
   - orjson writes NaN and the infinities as ``null``: such a row is formatted with repr.

Positive exponents (``1e+16``, ``1.5e+300``), integral values (``1.0``), ``-0.0`` and
subnormals orjson already writes as repr does. tests/test_csvtext.py compares the two on
millions of values; the first chunk checks a set of boundary values (``_PROBE``), and an orjson
that formats any of them otherwise is not used.

A value that is not exactly a ``float`` goes to :func:`repr_lines`, which writes a float
subclass (numpy.float64) with repr, and anything else (an int, a bool, None, text;
an Enum member as its value) as the master's ``cell`` does, where ``float.__repr__`` used to
raise in the middle of a run. (One value is written otherwise by the two paths: an
``orjson.Fragment``, which orjson copies as it is.)
Without orjson (not installed, or ``COSIM_CSV_FAST=0``) every chunk goes there.
docs/performance.md has the measurements.
"""
from __future__ import annotations

import os
import re
from enum import Enum
from itertools import chain
from operator import countOf
from typing import Optional, Sequence

try:
    if os.environ.get("COSIM_CSV_FAST", "1") == "0":
        raise ImportError("COSIM_CSV_FAST=0")
    import orjson as _orjson
except ImportError:
    _orjson = None

_repr = float.__repr__


def _real(value) -> str:
    """A value of a Real column that is not exactly a float: a float subclass (numpy.float64)
    as repr, an Enum member as its value (as orjson writes it), anything else as the master's
    ``cell`` (an int as digits, True/False, text)."""
    if isinstance(value, float):
        return _repr(value)
    if isinstance(value, Enum):
        return _real(value.value)
    from .master import cell
    return cell(value)


def line(row: Sequence) -> str:
    """One row of a Real-only system, as the writers have always written it."""
    try:
        return ",".join(map(_repr, row))
    except TypeError:        # a value that is not a float (float.__repr__ refuses it)
        return ",".join(map(_real, row))


def repr_lines(rows: Sequence[Sequence]) -> bytes:
    """The rows as CSV lines (each ending in a line break), with ``float.__repr__``: the
    reference that :func:`lines` matches, and its fallback."""
    return ("\n".join([line(r) for r in rows]) + "\n").encode() if rows else b""


# values where a formatter can go wrong: the notation thresholds (1e-4, 1e-5, 1e16), exponents
# of one, two and three digits, subnormals, the extremes, integral values, signed zero, the
# non-finite ones; checked once, at the first chunk, against repr (an orjson that formats any
# of them otherwise is not used)
_PROBE = (0.1, 1.0, -0.0, 0.0, 1e16, 1e15, 9999999999999998.0, 1.2345678901234567e16, 1e-4, 1e-5,
          0.00010000000000000002, 9.999999999999999e-05, 1.5e-05, -1.0000000000000002e-05,
          9.99999999999999e-06, 1e-7, 1.2345e-9, 1e-10, 5e-324, 2.2250738585072014e-308,
          1.7976931348623157e308, 123456789.125, 1e22, 1e23, 2.0 ** 63, 0.3, -2.5e-300)
_checked = False


def fast_available() -> bool:
    """orjson is importable and formats the probe values as repr does."""
    global _orjson, _checked
    if not _checked:
        _checked = True
        if _orjson is not None:
            rows = [_PROBE, _PROBE[::-1], (float("nan"), float("inf"), -float("inf"), 1.0)]
            try:
                ok = _fast(rows) == repr_lines(rows)
            except Exception:  # noqa: BLE001 - an orjson that misbehaves is not used
                ok = False
            if not ok:
                _orjson = None
    return _orjson is not None


PIECE = 512         # rows formatted by one orjson call: its text (~250 kB) stays in the cache


def lines(rows: Sequence[Sequence]) -> bytes:
    """The rows as CSV lines (each ending in a line break): ``repr_lines(rows)``, faster."""
    if rows and (_orjson is not None if _checked else fast_available()):
        if len(rows) <= PIECE:
            out = _fast(rows)
            if out is not None:
                return out
        else:
            return b"".join([lines(rows[i:i + PIECE]) for i in range(0, len(rows), PIECE)])
    return repr_lines(rows)


def _fast(rows) -> Optional[bytes]:
    import numpy as np
    try:
        doc = _orjson.dumps(rows)
    except TypeError:        # a float subclass (numpy.float64), a row that is no list or tuple
        return None
    parts = doc.split(b"],[")
    if len(parts) != len(rows) or doc[:2] != b"[[":
        return None
    parts[0] = parts[0][2:]
    parts[-1] = parts[-1][:-2]
    parts.append(b"")
    body = b"\n".join(parts)
    a = np.frombuffer(body, np.uint8)
    # Every number orjson writes for a float has one '.' or an 'e' (or is null), one for an int
    # neither, and text and objects (their keys are text) carry quotes, lists brackets. So when
    # there are as many '.' as values (the usual case) and no quote or bracket, every value is a
    # float; else the types are checked one by one (all but floats go to repr_lines).
    n = sum(map(len, rows))
    if np.count_nonzero(a == _DOT) != n or body.find(b'"') >= 0 or body.find(b"[") >= 0:
        if countOf(map(type, chain.from_iterable(rows)), float) != n:
            return None
    body = _fix_exponents(body, a)
    if body.find(b"n") >= 0:           # null: NaN or an infinity somewhere in the chunk
        out = body.split(b"\n")
        for i, text in enumerate(out[:-1]):
            if b"n" in text:
                out[i] = line(rows[i]).encode()
        body = b"\n".join(out)
    return body


_COMMA, _NL, _MINUS, _DOT, _ZERO, _E = b",\n-.0e"
_ENDS = frozenset(b",\n")
_DOT000 = int.from_bytes(b".000", "little")
_RUN = re.compile(rb"[0-9]*")
SPARSE = 1024       # fixes made one by one in a piece (about 0.4 us each); past that, vectorised (~0.6 ms)


def _fix_exponents(body: bytes, a) -> bytes:
    """orjson's ``1.5e-7`` as repr's ``1.5e-07``, its ``0.000015`` as ``1.5e-05``.

    ``body``: orjson's numbers, each followed by a comma or a line break; ``a``: its bytes as a
    numpy array. A few fixes are spliced in; many are made in a few vectorised passes, whose
    cost is set by the chunk's length, not by their number."""
    import numpy as np
    short = _short_exponents(body, a)       # where a one-digit negative exponent's digit is
    # exponent -5 in fixed notation: "0.0000" then a digit 1-9, not preceded by a digit. The
    # ".000"s are found as 32-bit words at the four byte offsets (a byte search is ~4x slower)
    c = np.concatenate([np.flatnonzero(np.frombuffer(body, "<u4", (len(body) - o) // 4, o) == _DOT000) * 4 + o
                        for o in range(4)])
    c = np.sort(c[a.take(c + 4, mode="clip") == _ZERO])
    if c.size:
        f = a.take(c + 5, mode="clip")
        c = c[(f >= 49) & (f <= 57) & (a[c - 1] == _ZERO)]            # a '.' is never first
        before = a.take(np.maximum(c - 2, 0))
        c = c[(c < 2) | (before < 48) | (before > 57)]
    starts = c - 1                          # each such number's leading '0'
    if len(short) + starts.size == 0:
        return body
    if len(short) + starts.size <= SPARSE:
        edits = [(i, i, b"0") for i in short]
        for i in starts.tolist():
            end = _RUN.match(body, i + 7).end()
            rest = body[i + 7:end]
            edits.append((i, end, body[i + 6:i + 7] + (b"." + rest if rest else b"") + b"e-05"))
        out, last = [], 0
        for s, e, new in sorted(edits):     # the edits never overlap
            out += (body[last:s], new)
            last = e
        out.append(body[last:])
        return b"".join(out)
    # vectorised: insert the '0's, the '.'s and the "e-05"s, then drop each "0.0000"
    ins_at = [np.asarray(short, np.intp)]
    ins = [np.full(len(short), _ZERO, np.uint8)]
    drop = np.zeros(0, np.intp)
    if starts.size:
        ends = np.flatnonzero((a == _COMMA) | (a == _NL))
        t = ends[np.searchsorted(ends, starts)]                  # each number's terminator
        more = starts + 7 < t                                    # digits after the first one
        ins_at += [starts[more] + 7, np.repeat(t, 4)]
        ins += [np.full(int(more.sum()), _DOT, np.uint8), np.tile(np.frombuffer(b"e-05", np.uint8), t.size)]
        drop = (starts[:, None] + np.arange(6)).ravel()          # "0.0000"
    at = np.concatenate(ins_at)
    order = np.argsort(at, kind="stable")
    at, vals = at[order], np.concatenate(ins)[order]
    out = np.insert(a, at, vals)
    if drop.size:
        out = np.delete(out, drop + np.searchsorted(at, drop, side="right"))
    return out.tobytes()


def _short_exponents(body: bytes, a):
    """Positions of the digit of each one-digit negative exponent ("e-7" followed by a comma or
    a line break): byte searches for a few, one vectorised pass for many."""
    out = []
    find = body.find
    i = find(b"e")
    seen = 0
    while i >= 0:
        seen += 1
        if seen > SPARSE:
            import numpy as np
            e = np.flatnonzero(a == _E)
            # every 'e' is followed by a sign and at least one digit before its terminator
            return e[(a[e + 1] == _MINUS) & ((a[e + 3] == _COMMA) | (a[e + 3] == _NL))] + 2
        if body[i + 1] == _MINUS and body[i + 3] in _ENDS:
            out.append(i + 2)
        i = find(b"e", i + 4)
    return out
