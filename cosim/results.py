"""Write a Result: CSV (FMPy-readable) and a JSON sidecar with settings, hashes, versions.

Guarantees (docs/reliability.md):

- The output path is checked before a run (:func:`check_output`): a regular file or a new
  name, in a folder that can be created and written, not the sidecar's own name. A
  non-regular file (a device, a folder, a FIFO) is never replaced.
- Rows stream to a uniquely named temporary file in the target folder
  (:class:`CsvRecorder`, chunks of ``CHUNK`` rows, constant memory); the sidecar is written
  to another temporary file; then, under an exclusive lock on the folder, the sidecar and
  then the CSV replace the old files (``os.replace``, atomic). The pair belongs together:
  the sidecar holds the run id and the CSV's SHA-256. A reader never sees a half-written
  or 0-byte file, and two runs writing the same name leave one run's complete pair.
- If writing fails anyway (disk full, ``ulimit -f``, the folder became read-only), the rows
  are saved to a fallback file (``$COSIM_RESCUE_DIR``, else the home folder, else the
  temporary folder) whose path is reported; temporary files are removed on every way out.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import stat
import sys
import uuid
from datetime import datetime, timezone
from typing import Dict, List, Optional, Tuple

from . import csvtext
from .errors import OutputError
from .master import Recorder, Result

CHUNK = 512           # rows formatted and written at once: a flush takes about 1 ms (under one
                      # period of a 1 ms real-time run; 2048 took 4.4 ms, the same per row)


def sidecar_path(data_path: str) -> str:
    """The JSON sidecar of a result file: ``x.csv`` -> ``x.json`` (as always), any other name
    ``x.parquet`` -> ``x.parquet.json`` (the full file name), so that ``x.csv`` and ``x.parquet``
    never share one (issue 19 item 8). A name without a suffix is refused by :func:`check_output`
    (its ``x.json`` would be that of ``x.csv``)."""
    root, ext = os.path.splitext(str(data_path))
    return root + ".json" if ext.lower() == ".csv" else str(data_path) + ".json"


def find_sidecar(data_path: str) -> Optional[str]:
    """The sidecar of an existing result for reading: :func:`sidecar_path`, else the name used
    before issue 19 (``x.json`` for ``x.parquet``, if that sidecar says it is a Parquet's), else None."""
    new = sidecar_path(data_path)
    if os.path.isfile(new):
        return new
    root, ext = os.path.splitext(str(data_path))
    old = root + ".json"
    if ext.lower() != ".csv" and os.path.isfile(old):
        try:
            with open(old) as f:
                doc = json.load(f)
        except (OSError, ValueError):
            return None
        if isinstance(doc, dict) and doc.get("format", "csv") == ext.lower().lstrip("."):
            return old
    return None


def is_sidecar(path: str) -> bool:
    """Is this existing file a sidecar cosim wrote (a JSON object with its status and settings
    or run id)? Anything else next to an output is a file the run did not write."""
    try:
        with open(path, "rb") as f:
            doc = json.loads(f.read(1 << 24).decode("utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(doc, dict) and "status" in doc and ("run_id" in doc or "settings" in doc)


def is_result(path: str) -> bool:
    """Is this existing file one that a run may replace: empty, a CSV whose header starts with
    the time column (cosim's, FMPy's), or a Parquet file? An SSD, an FMU, notes are not."""
    try:
        with open(path, "rb") as f:
            head = f.read(16)
    except OSError:
        return False
    return head == b"" or head.startswith((b'"time"', b"time,", b"time;", b'"time";', b"PAR1"))


def _input_problem(real: str, what: str, inputs) -> Optional[str]:
    for p, desc in (inputs or {}).items():
        try:
            same = os.path.exists(p) and os.path.exists(real) and os.path.samefile(p, real)
        except OSError:
            same = False
        if same or os.path.normcase(os.path.realpath(p)) == os.path.normcase(real):
            return f"{what} {real!r} is an input of the run ({desc}); refusing to overwrite it"
    return None


def check_output(path: str, inputs: Optional[Dict[str, str]] = None) -> Tuple[str, str]:
    """Check an output path before a run; return (data file, sidecar) as absolute paths
    (a symbolic link is followed to the file it names). Raise OutputError naming the problem.

    ``inputs``: {path: what it is} of the files the run reads (the system file, its FMUs,
    tables...): neither the output nor its sidecar may be one of them. An existing output
    must be a result (:func:`is_result`) and an existing sidecar a cosim sidecar
    (:func:`is_sidecar`): a run never replaces a file it did not write (issue 19 item 1)."""
    if path is None or not str(path).strip():
        raise OutputError("the output path is empty")
    path = str(path)
    if path.endswith(os.sep) or (os.path.exists(path) and os.path.isdir(path)):
        raise OutputError(f"output {path!r} is a folder; give a file name such as {os.path.join(path, 'result.csv')!r}")
    real = os.path.realpath(path)
    side = sidecar_path(real)
    if os.path.splitext(real)[1].lower() == ".json":
        raise OutputError(f"output {path!r} ends in .json, the suffix of the sidecars; "
                          "use a name that does not end in .json (e.g. .csv)")
    for p, what in ((real, "output"), (side, "sidecar")):
        problem = _input_problem(p, what, inputs)
        if problem:
            raise OutputError(problem)
        if os.path.lexists(p):
            st = os.stat(p) if os.path.exists(p) else os.lstat(p)
            if not stat.S_ISREG(st.st_mode):
                raise OutputError(f"{what} {p!r} exists and is not a regular file; "
                                  "refusing to replace it")
    if not os.path.splitext(os.path.basename(real))[1]:
        raise OutputError(f"output {path!r} has no suffix; name it {path + '.csv'!r} or {path + '.parquet'!r}")
    if os.path.isfile(real) and not is_result(real):
        raise OutputError(f"output {real!r} exists and is not a result (no time column): a file this "
                          "command did not write; refusing to replace it (remove it or choose another name)")
    if os.path.isfile(side) and not is_sidecar(side):
        raise OutputError(f"sidecar {side!r} exists and is not a cosim sidecar: a file this command did "
                          "not write; refusing to replace it (remove it or choose another output name)")
    folder = os.path.dirname(real)
    probe = folder
    while not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    if not os.path.isdir(probe):
        raise OutputError(f"cannot create the folder of {path!r}: {probe!r} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write to {probe!r} (permission denied)")
    return real, side


def _rescue_dirs() -> List[str]:
    import tempfile
    dirs = []
    if os.environ.get("COSIM_RESCUE_DIR"):
        dirs.append(os.environ["COSIM_RESCUE_DIR"])
    dirs += [os.path.expanduser("~"), tempfile.gettempdir()]
    return dirs


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _recover_crashed(folder: str, base: str) -> List[Tuple[str, str]]:
    """The rows a crashed run left in its hidden temporary file next to ``base`` (its process
    is gone): kept as ``<stem>.crashed-<pid><suffix>`` beside it (the header and every row it
    flushed, a readable partial result), the temporary file removed. Returns (old, new) pairs."""
    import re
    out: List[Tuple[str, str]] = []
    try:
        names = os.listdir(folder)
    except OSError:
        return out
    pat = re.compile(r"^\." + re.escape(base) + r"\.(\d+)-[0-9a-f]+\.tmp$")
    stem, suffix = os.path.splitext(base)
    for n in names:
        m = pat.match(n)
        if not m or _pid_alive(int(m.group(1))):
            continue
        old = os.path.join(folder, n)
        new = os.path.join(folder, f"{stem}.crashed-{m.group(1)}{suffix}")
        try:
            if os.path.getsize(old) == 0:
                os.unlink(old)
                continue
            os.replace(old, new)
            out.append((old, new))
        except OSError:
            pass
    return out


class CsvRecorder(Recorder):
    """Stream rows to a temporary CSV next to ``path``; :meth:`commit` makes it ``path``.

    Comma separated, quoted header (``"time","inst.var",...``), floats as repr (full
    precision) -- byte-identical to :func:`write_csv`. Memory is constant (one chunk).
    """
    budget = 2e8          # values: a CSV of about 4 GB
    SUFFIX = ".csv"       # of a fallback file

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
        self.fd: Optional[int] = None
        self.n = 0
        self.good = 0            # bytes known to be written completely (whole chunks)
        self.rescued: Optional[str] = None
        self.sha = hashlib.sha256()
        self.buf: List[str] = []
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
        for d in _rescue_dirs():
            cand = os.path.join(d, f"cosim-rescued-{self.run_id}{self.SUFFIX}")
            try:
                fd = os.open(cand, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except OSError:
                continue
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

    def _release(self) -> None:
        if self.hold is not None:
            try:
                os.close(self.hold)
            except OSError:
                pass
            self.hold = None

    def abort(self) -> None:
        self.fd = None
        self._release()
        if self.tmp and not self.rescued:
            _unlink(self.tmp)
        self._closed = True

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
        folder when the output folder was deleted mid-run (issue 19 item 8)."""
        size = os.fstat(self.hold).st_size if self.hold is not None else 0
        for d in _rescue_dirs():
            cand = os.path.join(d, f"cosim-rescued-{self.run_id}{self.SUFFIX}")
            try:
                fd = os.open(cand, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except OSError:
                continue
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


class _CsvRows:
    """``Result.rows`` of a streamed run: its length, and the rows read back on demand."""

    def __init__(self, rec: CsvRecorder):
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


class ParquetRecorder(CsvRecorder):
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
        self.fd = -1          # "open" for CsvRecorder.close/abort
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

    def close(self) -> None:
        if self._closed or self.fd is None:
            return
        try:
            self.flush()
        finally:
            self.writer.close()
            self.fd = None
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
        if self.fd is not None:
            try:
                self.writer.close()
            except Exception:  # noqa: BLE001 - leaving anyway
                pass
            self.fd = None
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


def recorder_for(path: str, fmt: Optional[str] = None, run_id: Optional[str] = None,
                 inputs: Optional[Dict[str, str]] = None) -> CsvRecorder:
    """The streaming recorder for ``path``: Parquet when ``fmt`` is 'parquet' or the name ends
    in ``.parquet``, else CSV. A format that contradicts the name's suffix (``--format parquet
    --out x.csv``: Parquet bytes in a .csv) is refused, not renamed: the user named the file."""
    if fmt not in (None, "csv", "parquet"):
        raise OutputError(f"output format must be 'csv' or 'parquet', got {fmt!r}")
    ext = os.path.splitext(str(path))[1].lower()
    for f, wrong in (("parquet", ".csv"), ("csv", ".parquet")):
        if fmt == f and ext == wrong:
            raise OutputError(f"--format {f} with output {str(path)!r}: the name says {wrong[1:]}; "
                              f"name it {os.path.splitext(str(path))[0] + ('.' + f)!r} or drop --format")
    if fmt == "parquet" or (fmt is None and ext == ".parquet"):
        return ParquetRecorder(path, run_id, inputs)
    return CsvRecorder(path, run_id, inputs)


class _FolderLock:
    """An exclusive flock on the folder, so that two writers replace their pairs one after the other."""

    def __init__(self, folder: str):
        self.folder = folder
        self.fd = None

    def __enter__(self):
        try:
            import fcntl
            self.fd = os.open(self.folder, os.O_RDONLY)
            fcntl.flock(self.fd, fcntl.LOCK_EX)
        except (ImportError, OSError):
            self.fd = None
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)     # releases the lock
        return False


def _copy_fd(src: Optional[int], dst: int, size: int) -> None:
    """Copy the first ``size`` bytes of the open file ``src`` (by offset: its name may be gone) to ``dst``."""
    if src is None:
        raise OSError("the temporary file is not open")
    off = 0
    while off < size:
        chunk = os.pread(src, min(1 << 20, size - off), off)
        if not chunk:
            break
        _write_all(dst, chunk)
        off += len(chunk)


def _file_time(path: str) -> str:
    """When the earlier result at ``path`` was written: its sidecar's "created", else the file's mtime."""
    try:
        with open(find_sidecar(path) or "", "rb") as f:
            created = json.load(f).get("created")
        if created:
            return str(created)
    except (OSError, ValueError, AttributeError):
        pass
    try:
        return datetime.fromtimestamp(os.path.getmtime(path), timezone.utc).isoformat(timespec="seconds")
    except OSError:
        return "unknown time"


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _unlink(path: Optional[str]) -> None:
    if path:
        try:
            os.unlink(path)
        except OSError:
            pass


def _atomic_text(path: str, text: str) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(folder, f".{os.path.basename(path)}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        _unlink(tmp)
        raise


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


def versions() -> Dict[str, str]:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    # the installed distributions' metadata, not an import: importing pandas only to record its
    # version cost 0.2 s and 35 MB per run (issue 9)
    from importlib import metadata
    for mod, dist in (("fmpy", "fmpy"), ("pythonfmu", "pythonfmu"), ("numpy", "numpy"), ("pandas", "pandas"),
                      ("pyarrow", "pyarrow")):
        try:
            out[mod] = metadata.version(dist)
        except Exception:  # noqa: BLE001 - not installed
            continue
    from . import __version__
    out["cosim"] = __version__
    return out


def columns(result: Result) -> Dict[str, Dict[str, object]]:
    """Unit, description, causality and type of every CSV column, from the FMUs' own model
    descriptions (the CSV header stays as FMPy writes it: names only). A column ``inst.var``
    is variable ``var`` of the component ``inst``; its unit is the variable's ``unit`` or that
    of its declared type ("" where the FMU declares none). ``time``: "s", the communication
    point. A component whose model description cannot be read gives what is known (nothing)."""
    out: Dict[str, Dict[str, object]] = {"time": dict(unit="s", description="communication point",
                                                     causality="independent", type="Real")}
    models: Dict[str, Dict[str, object]] = {}
    for col in result.columns[1:]:
        inst, _, var = col.partition(".")
        if inst not in models:
            models[inst] = _variables(result.components.get(inst, {}).get("source"))
        v = models[inst].get(var)
        if v is None:
            out[col] = dict(unit="", description="", causality="", type="")
            continue
        dt = getattr(v, "declaredType", None)
        out[col] = dict(unit=getattr(v, "unit", None) or getattr(dt, "unit", None) or "",
                        description=getattr(v, "description", None) or getattr(dt, "description", None) or "",
                        causality=v.causality or "", type=v.type or "")
        display = getattr(v, "displayUnit", None) or getattr(dt, "displayUnit", None)
        if display and display != out[col]["unit"]:
            out[col]["displayUnit"] = display
    return out


def _variables(source) -> Dict[str, object]:
    if not source:
        return {}
    try:
        from fmpy import read_model_description
        return {v.name: v for v in read_model_description(source, validate=False).modelVariables}
    except Exception:   # the run's own check read it; a file gone since then only loses the units
        return {}


def sidecar(result: Result) -> Dict[str, object]:
    return {
        "status": result.status,
        "message": result.message,
        "settings": result.settings,
        "components": result.components,
        "columns": columns(result),
        "warnings": result.warnings,
        "steps": result.steps,
        **({"terminated": result.terminated} if getattr(result, "terminated", None) else {}),
        "rows": len(result.rows),
        "wall_time_s": result.wall_time,
        **({"realtime": result.realtime} if getattr(result, "realtime", None) else {}),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "versions": versions(),
    }


def write_sidecar(result: Result, csv_path: str) -> str:
    """The sidecar of a file :func:`write_csv` wrote (:func:`sidecar_path`)."""
    path = sidecar_path(csv_path)
    _atomic_text(path, json.dumps(sidecar(result), indent=2, default=str) + "\n")
    return path
