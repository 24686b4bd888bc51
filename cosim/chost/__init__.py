"""Minimal co-simulation hosts in C, compiled on demand: ``fmi2host.c`` (FMI 2.0) and
``fmi3host.c`` (FMI 3.0), with the same command line and CSV conventions (shared in
``chost_common.h``).

``compile_host(dest)`` builds ``dest/fmi2host``, ``compile_host(dest, fmi=3)``
``dest/fmi3host``, with the machine's C compiler and the FMI headers that ship with
fmpy; see the C files for their usage.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from ..errors import CosimError

SOURCE = Path(__file__).with_name("fmi2host.c")
SOURCE3 = Path(__file__).with_name("fmi3host.c")


def fmi_headers() -> Path:
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def c_compiler() -> str:
    """The machine's C compiler: $CC, else cc, else gcc (CosimError if none)."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise CosimError("no C compiler found (set CC, or install gcc)")
    return cc


def compile_host(dest: str, fmi: int = 2) -> Path:
    if fmi not in (2, 3):
        raise CosimError(f"no C host for FMI {fmi}: expected 2 or 3")
    cc = c_compiler()
    source = SOURCE3 if fmi == 3 else SOURCE
    out = Path(dest) / source.stem
    cmd = [cc, "-O2", "-std=c99", "-D_DEFAULT_SOURCE", "-Wall", "-I", str(fmi_headers()), str(source),
           "-o", str(out), "-ldl"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CosimError(f"compiling {source.name} failed: {proc.stderr.strip()[-500:]}")
    return out
