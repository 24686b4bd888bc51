"""Where a run's rows go: the ``Recorder`` contract, the in-memory recorder, and the CSV
cell format (the streaming CSV and Parquet recorders are in ``cosim.results``)."""
from __future__ import annotations

from typing import List, Optional, Sequence, Tuple


class Columns(list):
    """The column names a recorder is opened with, and in ``kinds`` each column's kind
    ('Real', 'Integer', 'Enumeration', 'Boolean', 'String', 'Binary' or 'Array'), so that a
    recorder can format non-Real values (:func:`cell`); a plain list means all Real."""

    def __init__(self, names=(), kinds=None):
        super().__init__(names)
        self.kinds = list(kinds) if kinds is not None else ["Real"] * len(self)


def cell(value) -> str:
    """One CSV cell as FMPy's writer (fmpy.util.write_csv) writes it: a float with ``repr``
    (full precision), an integer as digits, a Boolean as ``True``/``False``, an array as its
    values separated by spaces (each float with ``%.17g``, so that it reads back exactly),
    Binary as hex; a String as it is, quoted only when it holds a comma, quote or line
    break (FMPy does not quote, which breaks such files)."""
    if type(value) is float:
        return float.__repr__(value)
    if isinstance(value, bool):
        return "True" if value else "False"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, tuple):
        return " ".join(f"{v:.17g}" if isinstance(v, float) else str(v) for v in value)
    if isinstance(value, (bytes, bytearray)):
        return value.hex()
    text = str(value)
    if any(ch in text for ch in ',"\n\r'):
        return '"' + text.replace('"', '""') + '"'
    return text


class Recorder:
    """Where the rows go. ``open(columns)`` once, ``record(row)`` per recorded time (a tuple,
    time first), then ``close()`` (or ``abort()`` on the way out of a failed setup).
    ``rows`` is what ``Result.rows`` shows; ``budget`` the most values (rows x columns)
    it accepts before the run is refused (None: no limit)."""
    budget: Optional[float] = None

    def open(self, columns: List[str]) -> None:
        raise NotImplementedError

    def record(self, row: Tuple[float, ...]) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def abort(self) -> None:
        pass

    @property
    def rows(self) -> Sequence[Tuple[float, ...]]:
        raise NotImplementedError


class MemoryRecorder(Recorder):
    """Every row kept in a list (about 32 bytes per value)."""
    budget = 2e7          # values: ~0.7 GB

    def __init__(self):
        self._rows: List[Tuple[float, ...]] = []
        self.record = self._rows.append

    def open(self, columns):
        del self._rows[:]

    @property
    def rows(self):
        return self._rows
