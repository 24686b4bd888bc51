"""The cases of a sweep: each a key (a hash of everything that determines its row, so that a
resumed sweep skips what is done), its swept values, settings and FMU values; built for one
system after its names are checked against the FMUs.
"""
from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence

from cosim.util import sha256_file

from .sweep_design import SETTINGS, SweepError

FORMAT = 1          # bump when the meaning of a key or a row changes


def _canon(v):
    if isinstance(v, float):
        return repr(v)
    return v


def case_key(fingerprint: str, settings: Mapping[str, Any], overrides: Mapping[str, Any],
             metrics: Sequence[str], transient: float, series: bool, runner: str = "fmu") -> str:
    """16 hex digits of sha256 over everything that determines a row (timings aside)."""
    blob = json.dumps({"format": FORMAT, "runner": runner, "system": fingerprint,
                       "settings": {k: _canon(v) for k, v in sorted(settings.items())},
                       "overrides": {k: _canon(v) for k, v in sorted(overrides.items())},
                       "metrics": list(metrics), "transient": repr(float(transient)),
                       "series": bool(series)}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass
class Case:
    index: int
    key: str
    system: str                      # key of the runner's systems (or a label)
    params: Dict[str, Any]           # the swept values (table columns)
    settings: Dict[str, Any]         # start, stop, step, algorithm, output_interval (None = system's)
    overrides: Dict[str, Any]        # fixed + swept FMU values


def system_fingerprint(spec) -> str:
    """sha256 over the .ssd file and every FMU it references."""
    h = hashlib.sha256()
    try:
        h.update(Path(spec.path).read_bytes())
    except OSError:
        h.update(str(spec.path).encode())
    for c in spec.components:
        h.update(c.name.encode() + b"\0" + sha256_file(c.source).hexdigest().encode() + b"\0")
    return h.hexdigest()


def snap_stop(settings: Dict[str, Any], spec) -> Dict[str, Any]:
    """Round ``stop`` to a whole number of steps (used when the step is swept)."""
    s = dict(settings)
    step = s.get("step") if s.get("step") is not None else spec.step_size
    stop = s.get("stop") if s.get("stop") is not None else spec.stop_time
    start = s.get("start") if s.get("start") is not None else (spec.start_time or 0.0)
    if step and stop is not None and step > 0:
        n = max(1, int(round((stop - start) / step)))
        s["stop"] = start + n * step
    return s


def check_names(spec, names: Iterable[str], signals: Iterable[str]) -> None:
    """Every INSTANCE.VARIABLE to set exists (parameter or input), every metric signal is an output."""
    from fmpy import read_model_description
    problems = []
    md = {}
    for c in spec.components:
        try:
            md[c.name] = {v.name: v for v in read_model_description(c.source).modelVariables}
        except Exception as exc:  # noqa: BLE001 - the master reports unreadable FMUs itself
            problems.append(f"component {c.name!r}: cannot read {c.source!r}: {exc}")
    for n in names:
        if "." not in n:
            continue
        inst, _, var = n.partition(".")
        if inst not in md:
            problems.append(f"{n}: no component {inst!r} (have {', '.join(md)})")
        elif var not in md[inst]:
            problems.append(f"{n}: component {inst!r} has no variable {var!r}")
        elif md[inst][var].causality not in ("parameter", "input"):
            problems.append(f"{n}: {inst}.{var} is an {md[inst][var].causality}, not a parameter or input")
    for s in signals:
        inst, _, var = s.partition(".")
        v = md.get(inst, {}).get(var)
        if v is None or v.causality != "output":
            problems.append(f"metric signal {s!r} is not an output of the system")
    if problems:
        raise SweepError("; ".join(problems))


def system_outputs(spec) -> List[str]:
    from fmpy import read_model_description
    out = []
    for c in spec.components:
        out += [f"{c.name}.{v.name}" for v in read_model_description(c.source).modelVariables
                if v.causality == "output" and v.type == "Real"]
    return out


def build_cases(spec, points: Sequence[Mapping[str, Any]], fixed: Mapping[str, Any],
                settings: Mapping[str, Any], metrics: Sequence[str], transient: float,
                series: bool = False, system: str = "system", fingerprint: Optional[str] = None,
                start_index: int = 0) -> List[Case]:
    both = sorted({k for p in points for k in p} & set(fixed))
    if both:
        raise SweepError(f"{', '.join(both)}: both fixed and swept; give one")
    fp = fingerprint or system_fingerprint(spec)
    swept_step = any("step" in p for p in points)
    cases = []
    for i, p in enumerate(points):
        st = {k: settings.get(k) for k in SETTINGS}
        ov = dict(fixed)
        for k, v in p.items():
            if "." in k:
                ov[k] = v
            else:
                st[k] = v
        if swept_step:
            st = snap_stop(st, spec)
        key = case_key(fp, st, ov, metrics, transient, series)
        cases.append(Case(start_index + i, key, system, dict(p), st, ov))
    return cases


def check_settings(spec, cases: Sequence[Case]) -> None:
    """Every distinct run setting of the cases, checked as ``cosim run`` checks them (a step
    that is not positive, a stop before the start, an unknown algorithm, an output interval
    longer than the run): a SweepError naming the values, before anything runs, instead of a
    table of failed rows."""
    from cosim.driver import _resolve_settings
    from cosim.errors import ConfigError
    seen = set()
    for c in cases:
        st = c.settings
        key = tuple(_canon(st.get(k)) for k in SETTINGS)
        if key in seen:
            continue
        seen.add(key)
        try:
            _resolve_settings(spec, st.get("start"), st.get("stop"), st.get("step"), st.get("algorithm"),
                              st.get("output_interval"))
        except ConfigError as exc:
            given = ", ".join(f"{k}={st[k]!r}" for k in SETTINGS if st.get(k) is not None)
            raise SweepError(f"run settings {given or '(the system file)'}: {'; '.join(exc.problems)}") from None


def default_out(system_path: str, grid_names: Sequence[str] = (), sample_names: Sequence[str] = ()) -> Path:
    """``results/sweep/<system>[-<grid names>][-mc-<sampled names>]``: a folder per kind of
    study, so that a grid and a Monte Carlo of one system do not meet in one folder (where the
    second would be refused)."""
    parts = [Path(system_path).stem] + list(grid_names) + (["mc", *sample_names] if sample_names else [])
    name = "-".join(re.sub(r"[^A-Za-z0-9_.]+", "_", p) for p in parts)
    if len(name) > 100:
        name = name[:80] + "-" + hashlib.sha256(name.encode()).hexdigest()[:12]
    return Path("results") / "sweep" / name
