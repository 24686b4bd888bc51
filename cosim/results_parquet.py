"""The Parquet recorder (:class:`ParquetRecorder`, pyarrow): the CSV recorder's paths, pair
and commit (:mod:`cosim.results_csv`), rows written a row group of ``PARQUET_CHUNK`` rows at
a time, with the FMI kinds as Arrow types."""
from __future__ import annotations

import hashlib
import os
from typing import Optional, Tuple

from .master import Result
from .results_csv import StreamedRecorder, _CsvRows
from .results_files import _unlink


class ParquetRecorder(StreamedRecorder):
    """Stream rows to a Parquet file (pyarrow), one row group of ``PARQUET_CHUNK`` rows at a time.

    Why Parquet: a long run's results are read back by column (a signal over time), which a
    columnar file serves without parsing the rest; doubles are stored bit for bit (no text
    round trip), compressed, with the schema (column names) in the file; pyarrow, pandas,
    polars, DuckDB, Spark and MATLAB read it, and pyarrow is already a dependency (the sweep
    tables). A row group is written as soon as it is full, so memory stays constant, and the
    file is put in place the same way as the CSV (temporary name, then ``os.replace`` under
    the folder lock, with its sidecar). Difference from the CSV: a Parquet file is unreadable
    until its footer is written, so when writing fails mid-run the rows are not rescued to a
    fallback file (the CSV is; use it when the disk may fill up).
    """
    budget = 2e9          # values: about 16 GB of doubles before compression
    SUFFIX = ".parquet"

    def open(self, columns):
        import pyarrow as pa
        import pyarrow.parquet as pq
        self._create_tmp()               # pyarrow's writer reopens it by name; ``hold`` stays open
        self.columns = list(columns)
        self._pa = pa
        # the column's FMI kind (cosim.master.Columns.kinds; a plain list: all Real) -> Arrow type;
        # an FMI 3 array is stored as a list of doubles
        kinds = getattr(columns, "kinds", None) or ["Real"] * len(self.columns)
        arrow = {"Real": pa.float64(), "Integer": pa.int64(), "Enumeration": pa.int64(), "Boolean": pa.bool_(),
                 "String": pa.string(), "Binary": pa.binary(), "Array": pa.list_(pa.float64())}
        self.types = [arrow.get(k, pa.float64()) for k in kinds]
        self.schema = pa.schema([(c, t) for c, t in zip(self.columns, self.types)])
        self.writer = pq.ParquetWriter(self.tmp, self.schema, compression="zstd")
        self.buf = []
        buf = self.buf
        flush = self.flush

        def record(row):
            buf.append(row)
            if len(buf) >= PARQUET_CHUNK:
                flush()
        self.record = record

    def flush(self) -> None:
        if self.buf:
            pa = self._pa
            cols = [pa.array(c, type=t) for c, t in zip(zip(*self.buf), self.types)]
            self.writer.write_batch(pa.RecordBatch.from_arrays(cols, schema=self.schema),
                                    row_group_size=len(self.buf))
            self.n += len(self.buf)
            del self.buf[:]

    writer = None         # the pyarrow writer, from open until close or abort

    def close(self) -> None:
        if self._closed or self.writer is None:
            return
        try:
            self.flush()
        finally:
            self.writer.close()
            self.writer = None
            self._closed = True
        h = hashlib.sha256()      # from the descriptor: the name is gone if the folder was deleted
        off = 0
        while True:
            chunk = os.pread(self.hold, 1 << 20, off)
            if not chunk:
                break
            h.update(chunk)
            off += len(chunk)
        self.sha = h

    def abort(self) -> None:
        if self.writer is not None:
            try:
                self.writer.close()
            except Exception:  # noqa: BLE001 - leaving anyway
                pass
            self.writer = None
        self._release()
        if self.tmp and not self.rescued:
            _unlink(self.tmp)
        self._closed = True

    def commit(self, result: Result, extra: Optional[dict] = None) -> Tuple[str, str, Optional[str]]:
        return super().commit(result, dict(extra or {}, format="parquet"))

    @property
    def rows(self):
        return _ParquetRows(self)


PARQUET_CHUNK = 16384     # rows per row group


class _ParquetRows(_CsvRows):
    def __iter__(self):
        import pyarrow.parquet as pq
        f = pq.ParquetFile(self._file())
        for i in range(f.num_row_groups):
            cols = f.read_row_group(i).columns
            yield from zip(*(c.to_pylist() for c in cols))

    def dataframe(self):
        import pyarrow.parquet as pq
        return pq.read_table(self._file()).to_pandas()
