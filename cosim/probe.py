"""Instantiating and initializing a system's FMUs once, in a child process: an FMU can
crash the process that loads it (a pythonfmu FMU without its slave module does)."""
from __future__ import annotations

import os
from typing import List, Mapping, Optional

from .checking import check_system
from .graph import stepping_order
from .cosimulation import CoSimulation
from .errors import ConfigError, FmiCallError
from .ssp import SystemSpec


def probe(spec: SystemSpec, overrides: Optional[Mapping[str, object]] = None,
          allow_unconnected: bool = False, timeout: float = 120.0) -> List[str]:
    """The problems found instantiating and initializing every FMU of ``spec`` in a child
    process ([] if none). Everything the child unzips goes into a folder that is deleted
    afterwards, also when the child crashes."""
    import json
    import shutil
    import subprocess
    import sys
    import tempfile
    from dataclasses import asdict
    tmp = tempfile.mkdtemp(prefix="cosim_probe_")
    try:
        arg = json.dumps({"spec": asdict(spec), "overrides": dict(overrides or {}),
                          "allow_unconnected": allow_unconnected})
        env = dict(os.environ, TMPDIR=tmp, TEMP=tmp, TMP=tmp)
        try:
            p = subprocess.run([sys.executable, "-c", "import cosim.probe as m; m._probe_child()"],
                               input=arg, capture_output=True, text=True, env=env, timeout=timeout)
        except subprocess.TimeoutExpired:
            return [f"instantiating and initializing the FMUs took longer than {timeout:g} s"]
        lines = [line for line in p.stdout.splitlines() if line.strip()]
        if p.returncode == 0:
            return [line[len("problem "):] for line in lines if line.startswith("problem ")]
        stage = next((line for line in reversed(lines) if line.startswith("stage ")), "stage start")[6:]
        how = (f"signal {-p.returncode}" if p.returncode < 0 else f"exit code {p.returncode}")
        err = [line for line in p.stderr.strip().splitlines() if line.strip()]
        return [f"the FMUs crashed the process loading them ({how}) in {stage}"
                + (f": {err[-1]}" if err else "")]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _probe_child() -> None:
    import json
    import sys
    from .ssp import ComponentSpec, ConnectionSpec
    a = json.loads(sys.stdin.read())
    d = a["spec"]
    spec = SystemSpec(**{**d, "components": [ComponentSpec(**c) for c in d["components"]],
                         "connections": [ConnectionSpec(**c) for c in d["connections"]]})

    def trace(what):
        sys.stdout.write(f"stage {what}\n")
        sys.stdout.flush()
    try:
        cs = check_system(spec, a["overrides"], a["allow_unconnected"])
        start = spec.start_time or 0.0
        sim = CoSimulation(cs, stepping_order(cs, spec.order), "gauss-seidel", start,
                           spec.stop_time if spec.stop_time and spec.stop_time > start else start + 1.0,
                           spec.step_size or 1e-3, trace=trace)
        with sim:
            sim.initialize()
    except ConfigError as exc:
        for p in exc.problems:
            print(f"problem {p}")
    except FmiCallError as exc:
        print(f"problem {exc}")
    sys.stdout.flush()
    sys.stderr.flush()
    # leave without finalizing the interpreter: pythonfmu 0.7.0's binary can read freed memory
    # there (docs/reliability.md); the instances are already freed and nothing is left to write
    os._exit(0)
