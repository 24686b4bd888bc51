"""Reading results for a comparison (:func:`read_result`): FMPy-style and csv-compare CSV,
Parquet, libcosim per-instance CSV files and folders of them, into a pandas DataFrame whose
first column is ``time`` (numeric, finite, not decreasing); Booleans, arrays and String
columns as FMPy writes them (:func:`_typed_columns`); ``--map`` renames (:func:`_rename`).
It refuses what it cannot read as claimed with one :class:`cosim.compare_tube.CompareError`."""
from __future__ import annotations

import os
import re
from typing import Mapping, Optional

import numpy as np

from .compare_tube import CompareError


# ------------------------------------------------------------------------------ reading

_LIBCOSIM_STAMP = re.compile(r"_\d{8}_\d{6}_\d+$")


def read_result(path: str, mapping: Optional[Mapping[str, str]] = None):
    """Read a result into a pandas DataFrame with a first column ``time``.

    Accepted: FMPy-style CSV (``"time","a.b",...``), csv-compare's ``;``-separated
    files, a libcosim per-instance CSV (``Time,StepCount,name [..],...``; columns
    become ``instance.name`` with the instance from the file name), or a folder of
    libcosim files (merged on time). ``mapping`` renames columns {old: new}.
    """
    import pandas as pd
    if os.path.isdir(path):
        files = sorted(f for f in os.listdir(path) if f.endswith(".csv"))
        if not files:
            raise CompareError(f"{path}: folder has no .csv files")
        frames = [read_result(os.path.join(path, f)) for f in files]
        df = frames[0]
        for other in frames[1:]:
            if len(other) != len(df) or not np.allclose(other["time"].to_numpy(), df["time"].to_numpy(),
                                                        rtol=0, atol=1e-9):
                raise CompareError(f"{path}: the files do not share one time column")
            df = pd.concat([df, other.drop(columns=["time"])], axis=1)
        return _rename(df, mapping, path)
    if not os.path.exists(path):
        raise CompareError(f"{path}: no such file")
    if not os.path.isfile(path):
        import stat
        if stat.S_ISFIFO(os.stat(path).st_mode):
            raise CompareError(f"{path}: a pipe, not a file; expected a CSV or Parquet file")
        with open(path, "rb") as f:       # a device: /dev/null reads nothing
            if not f.read(1):
                raise CompareError(f"{path}: empty file, expected a CSV with a header row")
        raise CompareError(f"{path}: not a regular file (a device); expected a CSV or Parquet file")
    with open(path, "rb") as f:
        magic = f.read(4)
    if magic == b"PAR1":      # Parquet (cosim run --out x.parquet)
        try:
            import pyarrow.parquet as pq
            df = pq.read_table(path).to_pandas()
        except Exception as exc:  # noqa: BLE001 - pyarrow's errors name the problem
            raise CompareError(f"{path}: not a readable Parquet file: {exc}") from None
        return _checked(df, path, mapping)
    try:
        with open(path, "r", newline="") as f:
            first = f.readline()
    except UnicodeDecodeError as exc:
        raise CompareError(f"{path}: not a text CSV (byte {exc.start} is not UTF-8) nor a Parquet file") from None
    if not first.strip():
        raise CompareError(f"{path}: empty file, expected a CSV with a header row")
    head = first.strip()
    try:
        if head.startswith("Time,StepCount"):
            df = pd.read_csv(path)
            inst = _LIBCOSIM_STAMP.sub("", os.path.splitext(os.path.basename(path))[0])
            cols = {"Time": "time"}
            for c in df.columns[2:]:
                cols[c] = f"{inst}.{c.split(' [')[0].strip()}"
            df = df.rename(columns=cols).drop(columns=["StepCount"])
            # libcosim logs String variables too (parameters such as modes): not signals
            df = df[[c for c in df.columns if pd.api.types.is_numeric_dtype(df[c])]]
        else:
            sep = ";" if head.count(";") > head.count(",") else ","
            df = pd.read_csv(path, sep=sep)
    except UnicodeDecodeError as exc:       # past the header
        raise CompareError(f"{path}: not a text CSV (byte {exc.start} after the header is not UTF-8)") from None
    except (ValueError, pd.errors.ParserError) as exc:
        raise CompareError(f"{path}: not a readable CSV: {exc}") from None
    return _checked(df, path, mapping)


def _checked(df, path, mapping):
    """``df`` with its first column named ``time``, numeric, time finite and not decreasing."""
    import pandas as pd
    df.columns = [str(c).strip() for c in df.columns]
    first_col = df.columns[0]
    if first_col.lower() != "time":
        raise CompareError(f"{path}: the first column is {first_col!r}, expected 'time'")
    df = df.rename(columns={first_col: "time"})
    df = _typed_columns(df)
    bad = [c for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])
           and c not in df.attrs.get("strings", ())]
    if bad:
        raise CompareError(f"{path}: non-numeric column(s) {', '.join(bad[:5])}")
    t = df["time"].to_numpy(dtype=float)
    if len(t) < 1 or not np.all(np.isfinite(t)):
        raise CompareError(f"{path}: the time column is empty or not finite")
    if np.any(np.diff(t) < 0):
        i = int(np.argmax(np.diff(t) < 0)) + 1
        raise CompareError(f"{path}: time decreases at row {i + 2} ({t[i - 1]!r} -> {t[i]!r})")
    return _rename(df, mapping, path)


def _typed_columns(df):
    """Columns of other FMI types as FMPy (and fmusim) write them: Booleans
    (``True``/``False``, ``true``/``false``) become 1.0/0.0; an array column (its values
    separated by spaces, ``"1 2 3"``) becomes ``name[1]``, ``name[2]``, ... (1-based, as
    FMI indexes arrays); a column none of whose values is a number is a String (or hex
    Binary) signal, compared for equality (:func:`compare_strings`), listed in
    ``df.attrs["strings"]``. A column mixing numbers and text is left to be refused."""
    import pandas as pd
    strings = []
    out = {}
    for c in df.columns:
        col = df[c]
        if pd.api.types.is_bool_dtype(col):
            out[c] = col.astype(float)
            continue
        if pd.api.types.is_numeric_dtype(col) or c == "time":
            out[c] = col
            continue
        if len(col) and isinstance(col.iloc[0], (list, tuple, np.ndarray)):   # a Parquet list column
            arr = np.array([np.asarray(v, dtype=float) for v in col])
            if arr.ndim == 2:
                for i in range(arr.shape[1]):
                    out[f"{c}[{i + 1}]"] = arr[:, i]
                continue
        text = col.astype(str).str.strip()
        low = text.str.lower()
        if len(low) and low.isin(["true", "false"]).all():
            out[c] = (low == "true").astype(float)
            continue
        parts = text.str.split()
        n = parts.map(len)
        if len(n) and n.min() == n.max() and n.iloc[0] > 1:
            try:
                arr = np.array([[float(v) for v in p] for p in parts])
            except ValueError:
                arr = None
            if arr is not None:
                for i in range(arr.shape[1]):
                    out[f"{c}[{i + 1}]"] = arr[:, i]
                continue
        if not pd.to_numeric(text, errors="coerce").notna().any():
            out[c] = text
            strings.append(c)
            continue
        out[c] = col
    res = pd.DataFrame(out, index=df.index)
    res.attrs["strings"] = strings
    return res


def _rename(df, mapping, path):
    if not mapping:
        return df
    mapping = dict(mapping)
    for k, v in list(mapping.items()):    # an array column maps its elements k[i] -> v[i]
        if k not in df.columns:
            elems = [c for c in df.columns if c.startswith(k + "[") and c.endswith("]")]
            if elems:
                del mapping[k]
                mapping.update({c: v + c[len(k):] for c in elems})
    missing = [k for k in mapping if k not in df.columns]
    if missing:
        raise CompareError(f"{path}: --map names column(s) not in the file: {', '.join(missing)}")
    strings = [mapping.get(c, c) for c in df.attrs.get("strings", ())]
    df = df.rename(columns=dict(mapping))
    df.attrs["strings"] = strings
    return df
