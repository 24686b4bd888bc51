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

The parts, one concept a module (this one re-exports their names and chooses the recorder,
:func:`recorder_for`): :mod:`cosim.results_files` (output paths, sidecar names, what a run may
replace, crashed runs' rows, atomic file primitives), :mod:`cosim.results_sidecar` (what the
sidecar says), :mod:`cosim.results_csv` (:class:`CsvRecorder`, :func:`write_csv`),
:mod:`cosim.results_parquet` (:class:`ParquetRecorder`).
"""
from __future__ import annotations

import os
from typing import Dict, Optional

from .errors import OutputError
from .results_csv import CHUNK, CsvRecorder, StreamedRecorder, _CsvRows, _formatter, _joined, write_csv  # noqa: F401
from .results_files import (_FolderLock, _atomic_text, _copy_fd, _file_time, _input_problem,  # noqa: F401
                            _pid_alive, _recover_crashed, _rescue_dirs, _unlink, _write_all, check_output,
                            find_sidecar, is_result, is_sidecar, sidecar_path)
from .results_parquet import PARQUET_CHUNK, ParquetRecorder, _ParquetRows  # noqa: F401
from .results_sidecar import _variables, columns, sidecar, versions, write_sidecar  # noqa: F401

__all__ = ["CHUNK", "PARQUET_CHUNK", "CsvRecorder", "ParquetRecorder", "recorder_for", "write_csv", "check_output",
           "find_sidecar", "is_result", "is_sidecar", "sidecar_path", "columns", "sidecar", "versions",
           "write_sidecar"]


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
