"""Make a pythonfmu or pythonfmu3 FMU self-loading: the C shim of src/pyshim becomes its
Linux binary.

pythonfmu's and pythonfmu3's binaries need the Python C API from the host process
(docs/interop.md). :func:`apply` rewrites a built FMU in place; ``<plat>`` is ``linux64``
for FMI 2.0, ``x86_64-linux`` for FMI 3.0 (read from its modelDescription.xml):

- ``binaries/<plat>/<id>.so`` (pythonfmu's) becomes ``binaries/<plat>/<id>_pythonfmu.so``;
- the shim, compiled here with the machine's C compiler (``-Wall -Werror``), becomes
  ``binaries/<plat>/<id>.so``; it loads libpython with global symbols, then
  pythonfmu's library, and forwards every FMI function to it (``legsea_pyshim.c`` for
  FMI 2.0, ``legsea_pyshim3.c`` for FMI 3.0; both include ``legsea_pyshim_core.h``,
  which finds and loads libpython);
- ``resources/legsea_pyshim.txt`` records the building interpreter: ``libpython=`` (its
  shared library), ``home=`` (``sys.base_prefix``, the PYTHONHOME the shim sets when
  the host has none), ``version=``;
- ``sources/``: the shim's source (its front end, ``legsea_pyshim_core.h`` and
  ``legsea_pyshim_slaves.h``), so a user can rebuild it;
- with ``directional=True`` (the component declares ``directional``: ``cosim build`` says so),
  modelDescription.xml's ``CoSimulation`` gets ``providesDirectionalDerivative="true"`` (FMI 3:
  ``providesDirectionalDerivatives``): the shim answers GetDirectionalDerivative from the
  Python slave (legsea_pyshim_slaves.h), pythonfmu's binary alone does not, so only a
  shimmed FMU declares it.

Nothing else changes (the rest of modelDescription.xml, resources/, Windows binaries), so the FMU
runs as pythonfmu's own binary does in a Python host, where the shim loads nothing.
"""
from __future__ import annotations

import os
import re
import shutil
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path
from typing import Dict, Optional

from . import resources

SOURCE_REL = "src/pyshim/legsea_pyshim.c"        # FMI 2.0
SOURCE3_REL = "src/pyshim/legsea_pyshim3.c"      # FMI 3.0
CORE_REL = "src/pyshim/legsea_pyshim_core.h"     # shared: finding and loading libpython
SLAVES_REL = "src/pyshim/legsea_pyshim_slaves.h"  # shared: the Python slave of each instance (derivatives)
SOURCES_REL = (SOURCE_REL, SOURCE3_REL, CORE_REL, SLAVES_REL)
PLATFORM = {2: "linux64", 3: "x86_64-linux"}
CONFIG = "resources/legsea_pyshim.txt"
SUFFIX = "_pythonfmu.so"


class ShimError(RuntimeError):
    pass


def source(fmi: int = 2) -> Path:
    """The shim's front end for FMI ``fmi`` (2 or 3)."""
    return resources.source(SOURCE3_REL if fmi == 3 else SOURCE_REL)


def core() -> Path:
    return resources.source(CORE_REL)


def slaves_header() -> Path:
    return resources.source(SLAVES_REL)


def declare_directional(xml: str, fmi: int) -> str:
    """modelDescription.xml ``xml`` with CoSimulation's providesDirectionalDerivative(s)="true"."""
    attr = "providesDirectionalDerivatives" if fmi == 3 else "providesDirectionalDerivative"
    start = re.search(r"<CoSimulation\b[^>]*>", xml)
    if start is None:
        raise ShimError("modelDescription.xml has no CoSimulation element")
    tag = start.group(0)
    new = re.sub(rf'\s{attr}="[^"]*"', "", tag)
    new = new.replace("<CoSimulation", f'<CoSimulation {attr}="true"', 1)
    return xml[:start.start()] + new + xml[start.end():]


def interpreter() -> Dict[str, str]:
    """What the shim records of this interpreter: its shared libpython and its prefix."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    soname = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    lib = os.path.join(libdir, soname)
    if not (soname.endswith(".so") or ".so." in soname) or not os.path.isfile(lib):
        raise ShimError(f"this Python ({sys.executable}) has no shared libpython ({lib or 'none'}); "
                        "a self-loading FMU needs a Python built with --enable-shared")
    return {"libpython": lib, "home": sys.base_prefix,
            "version": f"{sys.version_info.major}.{sys.version_info.minor}"}


def compile_shim(out: Path, fmi: int = 2) -> Path:
    """Compile the FMI ``fmi`` (2 or 3) shim into ``out``, against fmpy's FMI headers."""
    from cosim.chost import compile_c, fmi_headers
    return compile_c([source(fmi)], out, flags=["-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Werror"],
                     includes=[fmi_headers(), core().parent], libs=["-ldl", "-lpthread"], error=ShimError)


def is_shimmed(fmu: Path) -> bool:
    with zipfile.ZipFile(fmu) as zf:
        return CONFIG in zf.namelist()


def apply(fmu: Path, shim: Optional[Path] = None, directional: bool = False) -> Path:
    """Rewrite ``fmu`` (a pythonfmu or pythonfmu3 .fmu) in place as a self-loading FMU; return it.
    ``directional``: its slave gives directional derivatives (declare them, module docstring)."""
    from fmpy import read_model_description
    fmu = Path(fmu)
    md = read_model_description(str(fmu))
    fmi = 3 if str(md.fmiVersion).startswith("3.") else 2
    ident = md.coSimulation.modelIdentifier
    binary = f"binaries/{PLATFORM[fmi]}/{ident}.so"
    info = interpreter()
    with tempfile.TemporaryDirectory(prefix="legsea_shim_") as tmp:
        tmp = Path(tmp)
        so = Path(shim) if shim is not None else compile_shim(tmp / "shim.so", fmi)
        out = tmp / fmu.name
        with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
            names = zin.namelist()
            if CONFIG in names:
                raise ShimError(f"{fmu} is already self-loading")
            if binary not in names:
                raise ShimError(f"{fmu} has no {binary}")
            for item in zin.infolist():
                data = zin.read(item.filename)
                if item.filename == binary:
                    item.filename = binary[:-3] + SUFFIX
                if item.filename == "modelDescription.xml" and directional:
                    data = declare_directional(data.decode("utf-8"), fmi).encode("utf-8")
                zout.writestr(item, data)
            zout.write(so, binary)
            zout.writestr(CONFIG, "".join(f"{k}={v}\n" for k, v in info.items()))
            for f in (source(fmi), core(), slaves_header()):
                zout.write(f, f"sources/{f.name}")
        shutil.move(str(out), str(fmu))
    return fmu
