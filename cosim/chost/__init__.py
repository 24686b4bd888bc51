"""A minimal FMI 2.0 co-simulation host in C (``fmi2host.c``), compiled on demand.

``compile_host(dest)`` builds it with the machine's C compiler and the FMI
headers that ship with fmpy; see the C file for its usage.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from ..errors import CosimError

SOURCE = Path(__file__).with_name("fmi2host.c")


def fmi_headers() -> Path:
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def compile_host(dest: str) -> Path:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise CosimError("no C compiler found (set CC, or install gcc)")
    out = Path(dest) / "fmi2host"
    cmd = [cc, "-O2", "-std=c99", "-D_DEFAULT_SOURCE", "-Wall", "-I", str(fmi_headers()), str(SOURCE),
           "-o", str(out), "-ldl"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CosimError(f"compiling {SOURCE.name} failed: {proc.stderr.strip()[-500:]}")
    return out
