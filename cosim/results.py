"""Write a Result: CSV (FMPy-readable) and a JSON sidecar with settings, hashes, versions."""
from __future__ import annotations

import json
import os
import platform
import sys
from datetime import datetime, timezone
from typing import Dict

from .master import Result


def write_csv(result: Result, path: str) -> str:
    """Comma separated, quoted header (``"time","inst.var",...``), floats as repr (full precision)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as f:
        f.write(",".join(f'"{c}"' for c in result.columns) + "\n")
        rep = float.__repr__
        for row in result.rows:
            f.write(",".join(map(rep, row)) + "\n")
    os.replace(tmp, path)
    return path


def versions() -> Dict[str, str]:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for mod in ("fmpy", "pythonfmu", "numpy", "pandas", "cosim"):
        try:
            m = __import__(mod)
            out[mod] = getattr(m, "__version__", "unknown")
        except Exception:
            continue
    return out


def sidecar(result: Result) -> Dict[str, object]:
    return {
        "status": result.status,
        "message": result.message,
        "settings": result.settings,
        "components": result.components,
        "warnings": result.warnings,
        "steps": result.steps,
        "rows": len(result.rows),
        "wall_time_s": result.wall_time,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "versions": versions(),
    }


def write_sidecar(result: Result, csv_path: str) -> str:
    path = os.path.splitext(csv_path)[0] + ".json"
    with open(path, "w") as f:
        json.dump(sidecar(result), f, indent=2, default=str)
        f.write("\n")
    return path
