"""Output paths and the files of a result (docs/reliability.md): the sidecar's name
(:func:`sidecar_path`, :func:`find_sidecar`), what a run may replace (:func:`check_output`:
a regular file or a new name that is a result, not an input of the run, in a folder that
can be created and written, its sidecar a cosim sidecar), the rows a crashed run left
(:func:`_recover_crashed`), the fallback folders, and the file primitives the recorders put
their pairs in place with (:class:`_FolderLock`, :func:`_atomic_text`, :func:`_copy_fd`)."""
from __future__ import annotations

import json
import os
import stat
import uuid
from datetime import datetime, timezone
from typing import Dict, List, Optional, Tuple

from .errors import OutputError
from .util import pid_alive


def sidecar_path(data_path: str) -> str:
    """The JSON sidecar of a result file: ``x.csv`` -> ``x.json`` (as always), any other name
    ``x.parquet`` -> ``x.parquet.json`` (the full file name), so that ``x.csv`` and ``x.parquet``
    never share one. A name without a suffix is refused by :func:`check_output`
    (its ``x.json`` would be that of ``x.csv``)."""
    root, ext = os.path.splitext(str(data_path))
    return root + ".json" if ext.lower() == ".csv" else str(data_path) + ".json"


def find_sidecar(data_path: str) -> Optional[str]:
    """The sidecar of an existing result for reading: :func:`sidecar_path`, else the name used
    by older versions (``x.json`` for ``x.parquet``, if that sidecar says it is a Parquet's), else None."""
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
    (:func:`is_sidecar`): a run never replaces a file it did not write."""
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


_pid_alive = pid_alive    # (its name here before cosim.util)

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
