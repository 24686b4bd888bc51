"""What a result's JSON sidecar says (:func:`sidecar`): status, settings, components, every
column's unit, description, causality and type from the FMUs' model descriptions
(:func:`columns`), warnings, steps, rows, wall time, the real-time timing, when it was
created and the versions of what ran (:func:`versions`); :func:`write_sidecar` for a file
:func:`cosim.results_csv.write_csv` wrote."""
from __future__ import annotations

import json
import platform
import sys
from datetime import datetime, timezone
from typing import Dict

from .master import Result
from .results_files import _atomic_text, sidecar_path


def versions() -> Dict[str, str]:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    # the installed distributions' metadata, not an import: importing pandas only to record its
    # version cost 0.2 s and 35 MB per run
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
        **({"terminated": result.ended_by} if getattr(result, "ended_by", None) else {}),   # the file's key, kept
        "rows": len(result.rows),
        "wall_time_s": result.wall_time,
        **({"realtime": result.realtime} if getattr(result, "realtime", None) else {}),
        # the algorithm's counters: steps taken and rejected (and why), iterations, doStep calls
        **({"algorithm": result.algorithm} if getattr(result, "algorithm", None) else {}),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "versions": versions(),
    }


def write_sidecar(result: Result, csv_path: str) -> str:
    """The sidecar of a file :func:`write_csv` wrote (:func:`sidecar_path`)."""
    path = sidecar_path(csv_path)
    _atomic_text(path, json.dumps(sidecar(result), indent=2, default=str) + "\n")
    return path
