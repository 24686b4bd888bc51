"""A CSV table as a signal source (an SSP component of ``type="text/csv"``, as OMSimulator's
``resources/x.csv`` table components).

Format (OMSimulator's table CSV): a header row of names, the first column is time, every
further column one signal; one row per time stamp, times non-decreasing. A time stamp that
appears on two (or more) consecutive rows is a step: the first of those rows is the value
just before the stamp (left limit), the last one the value from the stamp on (right limit).

Between rows the value is the linear interpolation of the two neighbouring rows
(piecewise-linear interpolation, e.g. Press et al., *Numerical Recipes*, 3rd ed., sect. 3.1):
for t_i <= t <= t_{i+1}, ``y = y_i + (y_{i+1} - y_i) (t - t_i) / (t_{i+1} - t_i)``, where
row i is the *last* row carrying t_i and row i+1 the *first* row carrying t_{i+1}.

Outside [t_first, t_last] the first/last value is held (no extrapolation): a boundary
condition table that ends should not run away linearly. ``breakpoints`` lists the times at
which a repeated stamp makes the signal discontinuous, for the master to land on as time
events.
"""
from __future__ import annotations

import bisect
import csv
import math
import os
from typing import List, Sequence, Union

from .errors import ConfigError


class CsvTable:
    """Read ``path`` at once; raise ConfigError with one line naming the file and line."""

    def __init__(self, path: str):
        self.path = os.path.abspath(path)
        self._read()

    # ------------------------------------------------------------------ reading
    def _fail(self, line: int, what: str):
        raise ConfigError([f"{self.path}:{line}: {what}"], "CSV table")

    def _read(self) -> None:
        try:
            with open(self.path, newline="", encoding="utf-8-sig") as fh:
                rows = list(csv.reader(fh))
        except UnicodeDecodeError as exc:
            raise ConfigError([f"{self.path}: not a text (UTF-8) CSV file: {exc.reason} at byte "
                               f"{exc.start}"], "CSV table") from None
        except OSError as exc:
            raise ConfigError([f"{self.path}: cannot be read: {exc.strerror or exc}"],
                              "CSV table") from None
        except csv.Error as exc:
            raise ConfigError([f"{self.path}: not a CSV file: {exc}"], "CSV table") from None
        numbered = [(i + 1, r) for i, r in enumerate(rows) if any(c.strip() for c in r)]
        if not numbered:
            self._fail(1, "the file is empty (expected a header row: time,name1,name2,...)")
        hline, header = numbered[0]
        header = [h.strip() for h in header]
        if len(header) < 2:
            self._fail(hline, "the header has no signal column (expected time,name1,...)")
        names = header[1:]
        for j, n in enumerate(names):
            if not n:
                self._fail(hline, f"column {j + 2} has an empty name")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            self._fail(hline, f"column name {dup[0]!r} is used twice")
        try:
            float(header[0])
            self._fail(hline, "the first row must be a header of names, not numbers")
        except ValueError:
            pass
        times: List[float] = []
        values: List[List[float]] = []
        for line, r in numbered[1:]:
            if len(r) != len(header):
                self._fail(line, f"{len(r)} cells, expected {len(header)} as in the header")
            row = []
            for j, cell in enumerate(r):
                try:
                    v = float(cell)
                except ValueError:
                    col = header[j] or f"column {j + 1}"
                    self._fail(line, f"{col}: {cell.strip()!r} is not a number")
                if not math.isfinite(v):
                    self._fail(line, f"{header[j]}: {cell.strip()!r} is not a finite number")
                row.append(v)
            if times and row[0] < times[-1]:
                self._fail(line, f"time {row[0]!r} is before the previous row's {times[-1]!r} "
                                 "(times must not decrease)")
            times.append(row[0])
            values.append(row[1:])
        if not times:
            self._fail(hline + 1, "the table has a header but no rows")
        self.names: List[str] = names
        # one entry per distinct time: the left-limit row and the right-limit row
        self._t: List[float] = []
        self._left: List[List[float]] = []
        self._right: List[List[float]] = []
        self.breakpoints: List[float] = []
        for t, row in zip(times, values):
            if self._t and t == self._t[-1]:
                self._right[-1] = row
                if t not in self.breakpoints:
                    self.breakpoints.append(t)
            else:
                self._t.append(t)
                self._left.append(row)
                self._right.append(row)

    # ------------------------------------------------------------------ evaluation
    @property
    def start_time(self) -> float:
        return self._t[0]

    @property
    def stop_time(self) -> float:
        return self._t[-1]

    def index(self, name_or_index: Union[str, int]) -> int:
        if isinstance(name_or_index, int) and not isinstance(name_or_index, bool):
            if not 0 <= name_or_index < len(self.names):
                raise ConfigError([f"{self.path}: column index {name_or_index} is out of range "
                                   f"0..{len(self.names) - 1}"], "CSV table")
            return name_or_index
        try:
            return self.names.index(name_or_index)
        except ValueError:
            raise ConfigError([f"{self.path}: no column named {name_or_index!r} (it has "
                               f"{', '.join(self.names)})"], "CSV table") from None

    def value(self, name_or_index: Union[str, int], t: float, left: bool = False) -> float:
        """The signal at time ``t``. At a repeated time stamp the value from that time on
        (right limit) is returned, or the value just before it with ``left=True``."""
        j = self.index(name_or_index)
        ts = self._t
        if t < ts[0]:
            return self._left[0][j]                 # before the table: hold the first row
        if t > ts[-1]:
            return self._right[-1][j]               # after the table: hold the last row
        k = bisect.bisect_right(ts, t) - 1          # ts[k] <= t < ts[k+1] (or t == ts[-1])
        if t == ts[k]:
            return (self._left if left else self._right)[k][j]
        y0 = self._right[k][j]
        y1 = self._left[k + 1][j]
        return y0 + (y1 - y0) * (t - ts[k]) / (ts[k + 1] - ts[k])

    def values(self, t: float, left: bool = False) -> List[float]:
        return [self.value(j, t, left) for j in range(len(self.names))]

    def next_breakpoint(self, t: float) -> float:
        """The first breakpoint strictly after ``t`` (inf if none): the next time event."""
        k = bisect.bisect_right(self.breakpoints, t)
        return self.breakpoints[k] if k < len(self.breakpoints) else math.inf


def read_header(path: str) -> Sequence[str]:
    """The signal names of a table (the outputs of its component)."""
    return CsvTable(path).names
