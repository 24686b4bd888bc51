"""The CSV of a result (FMPy-readable: comma separated, quoted header, floats as repr):
:class:`CsvRecorder` streams rows to a uniquely named temporary file in the target folder
(chunks of ``CHUNK`` rows, constant memory; all-Real rows through :mod:`cosim.csvtext`),
rescues them to a fallback file when a write fails, and puts the CSV and its sidecar in
place under the folder lock (:meth:`CsvRecorder.commit`); :func:`write_csv` writes a whole
in-memory result, byte-identical."""
from __future__ import annotations

import hashlib
import json
import os
import uuid
from typing import Dict, List, Optional, Tuple

from . import csvtext
from .errors import OutputError
from .master import Recorder, Result
from .results_files import (_FolderLock, _atomic_text, _copy_fd, _file_time, _recover_crashed, _rescue_dirs,
                            _unlink, _write_all, check_output, sidecar_path)
from .results_sidecar import sidecar


CHUNK = 512           # rows formatted and written at once: a flush takes about 1 ms (under one
                      # period of a 1 ms real-time run; 2048 took 4.4 ms, the same per row)


class StreamedRecorder(Recorder):
    """What the streaming recorders share (:class:`CsvRecorder`, and the Parquet one): the
    output path checked against the run's inputs, a uniquely named temporary file next to it
    (its descriptor ``hold`` open until the commit), the rescue folders, and :meth:`commit`,
    which writes the sidecar and puts the pair in place under the folder lock. A subclass
    writes the rows (``open``, ``record``, ``flush``, ``close``, ``abort``) and keeps ``sha``
    (the file's SHA-256) and ``n`` (rows written)."""
    SUFFIX = ""           # of a fallback file

    recovered: List[Tuple[str, str]] = []    # (temporary file a crashed run left, where it was kept)

    def __init__(self, path: str, run_id: Optional[str] = None, inputs: Optional[Dict[str, str]] = None):
        self.path, self.side = check_output(path, inputs)
        # the earlier result this run will replace: (its path, its time), said when it is replaced
        self.replaces = (path, _file_time(self.path)) if os.path.isfile(self.path) else None
        self.hold: Optional[int] = None     # a descriptor on the temporary file, open until commit:
                                            # the rescue copies from it when the folder is gone
        self.run_id = run_id or uuid.uuid4().hex[:12]
        self.folder = os.path.dirname(self.path)
        self.tmp: Optional[str] = None
        self.n = 0
        self.rescued: Optional[str] = None
        self.sha = hashlib.sha256()
        self.buf: list = []
        self.columns: List[str] = []
        self._closed = False

    # -- Recorder
    def _create_tmp(self) -> int:
        """Create the unique temporary file next to the target (its folder too); its descriptor."""
        try:
            os.makedirs(self.folder, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create the folder {self.folder!r}: {exc.strerror}") from None
        self.recovered = _recover_crashed(self.folder, os.path.basename(self.path))
        # the pid in the name: a later run knows a file whose process is gone was left by a crash
        self.tmp = os.path.join(self.folder, f".{os.path.basename(self.path)}.{os.getpid()}-{self.run_id}.tmp")
        try:
            self.hold = os.open(self.tmp, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
        except OSError as exc:
            raise OutputError(f"cannot write in {self.folder!r}: {exc.strerror}") from None
        return self.hold

    def _rescue_files(self):
        """(descriptor, path) of a new fallback file in each rescue folder that takes one."""
        for d in _rescue_dirs():
            cand = os.path.join(d, f"cosim-rescued-{self.run_id}{self.SUFFIX}")
            try:
                yield os.open(cand, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644), cand
            except OSError:
                continue

    def _release(self) -> None:
        if self.hold is not None:
            try:
                os.close(self.hold)
            except OSError:
                pass
            self.hold = None

    @property
    def rows(self):
        return _CsvRows(self)

    # -- the pair
    def commit(self, result: Result, extra: Optional[dict] = None) -> Tuple[str, str, Optional[str]]:
        """Write the sidecar and put the pair in place. Returns (csv, sidecar, note): ``note``
        is None, or says where the results went instead and why."""
        self.close()
        doc = sidecar(result)
        doc.update(run_id=self.run_id, csv_sha256=self.sha.hexdigest())
        if extra:
            doc.update(extra)
        text = json.dumps(doc, indent=2, default=str) + "\n"
        if self.rescued:
            self._release()
            side = sidecar_path(self.rescued)
            try:
                _atomic_text(side, text)
            except OSError:
                side = "(sidecar not written)"
            return self.rescued, side, self.rescue_reason
        side_tmp = os.path.join(self.folder, f".{os.path.basename(self.side)}.{self.run_id}.tmp")
        try:
            fd = os.open(side_tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            try:
                _write_all(fd, text.encode())
            finally:
                os.close(fd)
            with _FolderLock(self.folder):
                os.replace(side_tmp, self.side)
                os.replace(self.tmp, self.path)
            self.tmp = None
            self._release()
            return self.path, self.side, None
        except OSError as exc:
            _unlink(side_tmp)
            return self._move_to_rescue(text, f"cannot write {self.path!r}: {exc.strerror or exc}")

    def _move_to_rescue(self, text: str, reason: str):
        """The pair cannot be put in place: copy the rows into a fallback file. They are read
        from the open descriptor, not from the temporary file's name, which is gone with its
        folder when the output folder was deleted mid-run."""
        size = os.fstat(self.hold).st_size if self.hold is not None else 0
        for fd, cand in self._rescue_files():
            try:
                try:
                    _copy_fd(self.hold, fd, size)
                finally:
                    os.close(fd)
                _atomic_text(sidecar_path(cand), text)
            except OSError:
                _unlink(cand)
                continue
            self._release()
            _unlink(self.tmp)
            self.tmp = self.rescued = cand
            return cand, sidecar_path(cand), reason
        self._release()
        _unlink(self.tmp)
        raise OSError(f"{reason}; no fallback file could be written either ({', '.join(_rescue_dirs())})")


class CsvRecorder(StreamedRecorder):
    """Stream rows to a temporary CSV next to ``path``; :meth:`commit` makes it ``path``.

    Comma separated, quoted header (``"time","inst.var",...``), floats as repr (full
    precision) -- byte-identical to :func:`write_csv`. Memory is constant (one chunk). A write
    that fails continues in a fallback file that starts with the rows written so far.
    """
    budget = 2e8          # values: a CSV of about 4 GB
    SUFFIX = ".csv"       # of a fallback file

    def __init__(self, path: str, run_id: Optional[str] = None, inputs: Optional[Dict[str, str]] = None):
        super().__init__(path, run_id, inputs)
        self.fd: Optional[int] = None       # where rows are written: ``hold``, or a fallback file's
        self.good = 0            # bytes known to be written completely (whole chunks)

    def open(self, columns):
        self.fd = self._create_tmp()
        self.columns = list(columns)
        self._write((",".join(f'"{c}"' for c in columns) + "\n").encode())
        self.buf = []
        rep = _formatter(columns)
        buf = self.buf
        flush = self.flush
        if rep is float.__repr__:
            # every column Real: the rows are kept (a tuple is not copied, a list is) and a whole
            # chunk is formatted at once (cosim.csvtext: the same bytes, about 6x faster)
            self._lines = csvtext.lines

            def record(row, _append=buf.append, _tuple=tuple, _len=len, _chunk=CHUNK):
                _append(_tuple(row))
                if _len(buf) >= _chunk:
                    flush()
        else:
            self._lines = _joined

            def record(row):
                buf.append(",".join(map(rep, row)))
                if len(buf) >= CHUNK:
                    flush()
        self.record = record

    def flush(self) -> None:
        if self.buf:
            data = self._lines(self.buf)
            self.n += len(self.buf)
            del self.buf[:]
            self._write(data)

    def _write(self, data: bytes) -> None:
        try:
            _write_all(self.fd, data)
        except OSError as exc:
            self._rescue(data, exc)
        else:
            self.good += len(data)
        self.sha.update(data)

    def _rescue(self, data: bytes, exc: OSError) -> None:
        """A write failed: continue in a fallback file that starts with the good bytes."""
        first_error = f"cannot write {self.tmp!r}: {exc.strerror or exc}"
        for fd, cand in self._rescue_files():
            try:
                _copy_fd(self.hold, fd, self.good)
                _write_all(fd, data)
            except OSError:
                os.close(fd)
                _unlink(cand)
                continue
            self._release()
            _unlink(self.tmp)
            self.fd, self.hold, self.tmp, self.rescued = fd, fd, cand, cand
            self.good += len(data)
            self.rescue_reason = first_error
            return
        raise OSError(f"{first_error}; no fallback file could be written either ({', '.join(_rescue_dirs())})")

    def close(self) -> None:
        """Write what is buffered. The descriptor stays open (``hold``) until :meth:`commit`."""
        if self._closed or self.fd is None:
            return
        try:
            self.flush()
        finally:
            self.fd = None
            self._closed = True

    def abort(self) -> None:
        self.fd = None
        self._release()
        if self.tmp and not self.rescued:
            _unlink(self.tmp)
        self._closed = True


class _CsvRows:
    """``Result.rows`` of a streamed run: its length, and the rows read back on demand."""

    def __init__(self, rec: StreamedRecorder):
        self.rec = rec

    def _file(self) -> str:
        return self.rec.tmp if self.rec.tmp and os.path.exists(self.rec.tmp) else self.rec.path

    def __len__(self):
        return self.rec.n + len(self.rec.buf)

    def __bool__(self):
        return len(self) > 0

    def __iter__(self):
        with open(self._file()) as f:
            next(f)
            for line in f:
                yield tuple(map(float, line.split(",")))

    def __getitem__(self, i):
        return list(self)[i]

    def dataframe(self):
        import pandas as pd
        return pd.read_csv(self._file(), float_precision="round_trip")


def _joined(lines: List[str]) -> bytes:
    """Formatted rows (the typed-column path) as the chunk's bytes."""
    return ("\n".join(lines) + "\n").encode()


def _formatter(columns):
    """float.__repr__ when every column is Real (the fast path: :func:`cosim.csvtext.lines`
    formats a chunk of such rows at once, the same bytes), else the master's ``cell``
    (integers, booleans, strings, arrays as FMPy writes them)."""
    kinds = getattr(columns, "kinds", None)
    if kinds is None or all(k == "Real" for k in kinds):
        return float.__repr__
    from .master import cell
    return cell


def write_csv(result: Result, path: str) -> str:
    """Comma separated, quoted header (``"time","inst.var",...``), floats as repr (full precision).
    Written to a unique temporary file and moved into place (atomic)."""
    real, _ = check_output(path)
    os.makedirs(os.path.dirname(real), exist_ok=True)
    tmp = os.path.join(os.path.dirname(real), f".{os.path.basename(real)}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write((",".join(f'"{c}"' for c in result.columns) + "\n").encode())
            rep = _formatter(result.columns)
            fmt = csvtext.lines if rep is float.__repr__ else None
            chunk: list = []
            for row in result.rows:
                chunk.append(tuple(row) if fmt else ",".join(map(rep, row)))
                if len(chunk) >= CHUNK:
                    f.write(fmt(chunk) if fmt else _joined(chunk))
                    chunk = []
            if chunk:
                f.write(fmt(chunk) if fmt else _joined(chunk))
        os.replace(tmp, real)
    except BaseException:
        _unlink(tmp)
        raise
    return path
