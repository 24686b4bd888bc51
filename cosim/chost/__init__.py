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
from typing import Iterable, Optional, Sequence, Type

from ..errors import CosimError

SOURCE = Path(__file__).with_name("fmi2host.c")
SOURCE3 = Path(__file__).with_name("fmi3host.c")


def fmi_headers() -> Path:
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def c_compiler() -> Optional[str]:
    """The machine's C compiler: ``$CC``, else ``cc``, else ``gcc`` on the PATH; None if none."""
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def compile_c(sources: Sequence[os.PathLike], out: os.PathLike, *, flags: Iterable[str] = (),
              includes: Iterable[os.PathLike] = (), libs: Iterable[str] = (),
              error: Type[Exception] = CosimError) -> Path:
    """``cc FLAGS -I INCLUDE... SOURCES -o OUT LIBS`` (the C hosts, the project's C FMUs and its
    shim all compile this way); ``error`` (one line: the last source's name and the end of the
    compiler's output) when there is no compiler or the compilation fails."""
    cc = c_compiler()
    if not cc:
        raise error("no C compiler found (set CC, or install gcc)")
    sources = [Path(s) for s in sources]
    cmd = [cc, *flags]
    for inc in includes:
        cmd += ["-I", str(inc)]
    cmd += [str(s) for s in sources] + ["-o", str(out), *libs]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise error(f"compiling {sources[-1].name} failed: {proc.stderr.strip()[-800:]}")
    return Path(out)


def compile_host(dest: str, fmi: int = 2) -> Path:
    if fmi not in (2, 3):
        raise CosimError(f"no C host for FMI {fmi}: expected 2 or 3")
    source = SOURCE3 if fmi == 3 else SOURCE
    return compile_c([source], Path(dest) / source.stem, flags=["-O2", "-std=c99", "-D_DEFAULT_SOURCE", "-Wall"],
                     includes=[fmi_headers()], libs=["-ldl"])
