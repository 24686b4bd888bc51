"""``cosim doctor FMU``: check an FMU and say exactly what a host process needs to load it.

Checks, in order, and reports every problem found:
1. the file is an FMU (a zip, or an unzipped folder) with a readable
   modelDescription.xml for FMI 2.0 co-simulation (fmpy's validation problems
   are listed);
2. the binary for this platform is there and the libraries it links resolve;
3. for a pythonfmu FMU: resources/slavemodule.txt names a module that is in
   resources/, and that module imports in a fresh interpreter whose sys.path
   holds only the standard library and the FMU's resources/ (the FMU is
   self-contained); then (for an .fmu file) the FMU is instantiated and
   initialized once with its start values in a child process, so that a slave
   that raises or crashes is caught here and not in a run;
4. which mode the FMU is in (FMI 2.0 and 3.0 alike): self-loading (its binary is legsea's
   shim, which loads libpython itself: resources/legsea_pyshim.txt; docs/interop.md) or plain
   pythonfmu / pythonfmu3,
   where the host must provide libpython; for a plain one, what the host needs: pythonfmu's binary does not link libpython and finds
   the Python C API in the host process. A Python host (fmpy, libcosimpy)
   has it; any other host (a C program, Simulink, OMSimulator) needs
   libpython loaded first (LD_PRELOAD) and PYTHONHOME set to an interpreter
   with the standard library. ``--env`` prints just those lines.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from typing import Dict, List, Optional, Tuple


class Report:
    def __init__(self):
        self.lines: List[Tuple[str, str]] = []
        self.errors = 0

    def ok(self, text):
        self.lines.append(("ok", text))

    def bad(self, text):
        self.lines.append(("ERROR", text))
        self.errors += 1

    def info(self, text):
        self.lines.append(("", text))


def _platform_dir(fmi3: bool = False) -> Tuple[str, str]:
    """The binaries/ folder of this platform (FMI 3 names it by platform tuple,
    x86_64-linux) and the shared-library extension."""
    from fmpy import platform as plat, platform_tuple
    ext = {"linux64": ".so", "darwin64": ".dylib", "win64": ".dll", "win32": ".dll"}.get(plat, ".so")
    return (platform_tuple if fmi3 else plat), ext


def host_environment() -> Dict[str, str]:
    """The environment lines a non-Python host needs, for the interpreter running this."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    soname = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    lib = os.path.join(libdir, soname)
    env = {"PYTHONHOME": sys.base_prefix}
    if sys.platform.startswith("linux"):
        env["LD_PRELOAD"] = lib
    elif sys.platform == "darwin":
        env["DYLD_INSERT_LIBRARIES"] = lib
    return env


def diagnose(path: str) -> Tuple[Report, Optional[Dict[str, str]]]:
    """Check the FMU at ``path`` (a .fmu or an unzipped folder): (the report, the environment a
    non-Python host needs, or None when the FMU cannot run)."""
    r = Report()
    if not os.path.exists(path):
        r.bad(f"{path}: no such file or folder")
        return r, None
    folder, tmp = _unpacked(path, r)
    if folder is None:
        return r, None
    try:
        md = _description(folder, path, r)
        if md is None:
            return r, None
        fmi3 = str(md.fmiVersion).startswith("3.")
        ident = md.coSimulation.modelIdentifier
        plat, ext = _platform_dir(fmi3)
        binary = _check_binary(folder, ident, plat, ext, r)
        python_fmu = (md.generationTool or "").lower().startswith("pythonfmu") or os.path.isfile(
            os.path.join(folder, "resources", "slavemodule.txt"))
        if not python_fmu:
            r.info("not a pythonfmu FMU: a host needs nothing beyond the binary")
            if os.path.isfile(path) and binary is not None:
                _trial(path, r)
            return r, {}
        return r, _check_python_fmu(folder, path, ident, plat, ext, r)
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)


def _unpacked(path: str, r: Report) -> Tuple[Optional[str], Optional[str]]:
    """(the FMU's folder, the temporary folder it was unzipped into or None); (None, None) when
    ``path`` is not an FMU that can be unzipped safely (said in ``r``)."""
    if not os.path.isfile(path):
        return path, None
    if not zipfile.is_zipfile(path):
        r.bad(f"{path}: not a zip archive, so not an FMU")
        return None, None
    from .master import zip_problems
    zp = zip_problems(path)
    if zp and "outside the FMU folder" in zp[0]:
        r.bad(zp[0])
        return None, None
    tmp = tempfile.mkdtemp(prefix="cosim_doctor_")
    with zipfile.ZipFile(path) as zf:
        zf.extractall(tmp)
    return tmp, tmp


def _description(folder: str, path: str, r: Report):
    """The model description, read and validated (fmpy's rules), or None (said in ``r``)."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    if not os.path.isfile(os.path.join(folder, "modelDescription.xml")):
        r.bad("modelDescription.xml is missing")
        return None
    try:
        md = read_model_description(folder)
    except Exception as exc:
        r.bad(f"modelDescription.xml cannot be read: {exc}")
        return None
    fmi3 = str(md.fmiVersion).startswith("3.")
    if (md.fmiVersion != "2.0" and not fmi3) or md.coSimulation is None:
        r.bad(f"FMI {md.fmiVersion} without co-simulation: only FMI 2.0 and 3.0 co-simulation "
              "is checked")
        return None
    r.info(f"{path}: {md.modelName} ({md.coSimulation.modelIdentifier}), FMI {md.fmiVersion} co-simulation, "
           f"generated by {md.generationTool or 'an unknown tool'}")
    problems = validate_fmu(folder)
    for p in problems:
        r.bad(f"modelDescription.xml: {p}")
    if not problems:
        r.ok("modelDescription.xml: fmpy validate finds no problem")
    return md


def _check_binary(folder: str, ident: str, plat: str, ext: str, r: Report) -> Optional[str]:
    """The binary for this platform and the libraries it links; its path, or None if absent."""
    binary = os.path.join(folder, "binaries", plat, ident + ext)
    if not os.path.isfile(binary):
        have = sorted(os.listdir(os.path.join(folder, "binaries"))) if os.path.isdir(
            os.path.join(folder, "binaries")) else []
        r.bad(f"no binary binaries/{plat}/{ident}{ext} for this platform "
              f"(binaries for: {', '.join(have) or 'none'})")
        return None
    missing = _missing_libraries(binary)
    if missing:
        r.bad(f"binaries/{plat}/{ident}{ext} links libraries that are not found: {', '.join(missing)}")
    else:
        r.ok(f"binaries/{plat}/{ident}{ext} is there and the libraries it links resolve")
    return binary


def _trial(path: str, r: Report) -> None:
    trial = _instantiate_in_child(path)
    for p in trial:
        r.bad(p)
    if not trial:
        r.ok("instantiated and initialized once with its start values (in a child process)")


def _check_python_fmu(folder: str, path: str, ident: str, plat: str, ext: str, r: Report) -> Optional[Dict[str, str]]:
    """A pythonfmu FMU: its slave module self-contained, one instantiation, and the mode (the
    environment a non-Python host needs), or None when the slave cannot be found."""
    res = os.path.join(folder, "resources")
    smt = os.path.join(res, "slavemodule.txt")
    if not os.path.isfile(smt):
        r.bad("resources/slavemodule.txt is missing: the binary cannot find the Python slave")
        return None
    module = open(smt).read().strip().splitlines()[0] if open(smt).read().strip() else ""
    if not os.path.isfile(os.path.join(res, module + ".py")):
        r.bad(f"resources/{module}.py (named by slavemodule.txt) is missing")
        return None
    err = _import_isolated(res, module)
    if err:
        r.bad(f"resources/{module}.py does not import with only the standard library and "
              f"resources/ on sys.path: {err}")
    else:
        r.ok(f"resources/{module}.py imports with only the standard library and the FMU's "
             "resources/ (self-contained)")
    if os.path.isfile(path):
        _trial(path, r)
    shim = shim_mode(folder, ident, plat, ext)
    if shim is not None:
        r.info(shim[0])
        return shim[1]
    r.info("mode: needs LD_PRELOAD (pythonfmu's binary; the host must provide libpython)")
    env = host_environment()
    lib = env.get("LD_PRELOAD") or env.get("DYLD_INSERT_LIBRARIES")
    if lib and not os.path.isfile(lib):
        r.bad(f"this interpreter has no shared libpython ({lib}); a non-Python host needs a "
              "Python built with --enable-shared")
    return env


SHIM_CONFIG = ("resources", "legsea_pyshim.txt")


def shim_mode(folder: str, ident: str, plat: str = "linux64", ext: str = ".so") \
        -> Optional[Tuple[str, Dict[str, str]]]:
    """For a self-loading FMU (its binary a shim that loads libpython itself; FMI 2.0 or 3.0,
    whose binaries are in ``binaries/<plat>/``): what it will load and what a host needs
    (nothing, or LEGSEA_LIBPYTHON when the recorded library is not on this machine); None
    for a plain pythonfmu / pythonfmu3 FMU. The FMU is self-loading when it has
    resources/legsea_pyshim.txt, the record the shim reads (docs/interop.md)."""
    cfg = os.path.join(folder, *SHIM_CONFIG)
    if not os.path.isfile(cfg):
        return None
    rec = dict(l.split("=", 1) for l in open(cfg).read().splitlines() if "=" in l)
    lib, home = rec.get("libpython", ""), rec.get("home", "")
    text = (f"mode: self-loading (binaries/{plat}/{ident}{ext} is a shim that loads libpython itself, "
            f"then {ident}_pythonfmu{ext}); recorded libpython {lib or '(none)'}, PYTHONHOME {home or '(none)'}")
    if lib and os.path.isfile(lib):
        return text + "; this machine has it: a non-Python host needs no environment " \
                      "(LEGSEA_LIBPYTHON overrides the library)", {}
    env = host_environment()
    mine = env.get("LD_PRELOAD") or env.get("DYLD_INSERT_LIBRARIES") or ""
    return text + "; NOT on this machine: set LEGSEA_LIBPYTHON", \
        {"LEGSEA_LIBPYTHON": mine, "PYTHONHOME": env["PYTHONHOME"]}


def _instantiate_in_child(path: str) -> List[str]:
    """Instantiate the FMU once, in a child process, with its start values; its problems."""
    from .master import probe
    from .ssp import ComponentSpec, SystemSpec
    spec = SystemSpec(name="doctor", path=path, components=[ComponentSpec("fmu", os.path.abspath(path))],
                      connections=[])
    return probe(spec, allow_unconnected=True)


def _missing_libraries(binary: str) -> List[str]:
    ldd = shutil.which("ldd")
    if not ldd:
        return []
    out = subprocess.run([ldd, binary], capture_output=True, text=True).stdout
    return [line.split("=>")[0].strip() for line in out.splitlines() if "not found" in line]


def _import_isolated(resources: str, module: str) -> str:
    code = ("import sys; sys.path[:] = [p for p in sys.path if 'site-packages' not in p "
            "and 'dist-packages' not in p]; sys.path.insert(0, sys.argv[1]); import importlib; "
            "importlib.import_module(sys.argv[2])")
    p = subprocess.run([sys.executable, "-I", "-S", "-c", code, resources, module],
                       capture_output=True, text=True, cwd=tempfile.gettempdir())
    if p.returncode == 0:
        return ""
    tail = [l for l in p.stderr.strip().splitlines() if l.strip()]
    return tail[-1] if tail else f"exit code {p.returncode}"


def main(path: str, env_only: bool = False) -> int:
    """Exit 0: no problem; 1: the FMU has problems (listed); 2: ``path`` is not there."""
    if not os.path.exists(path):
        print(f"cosim doctor: error: {path}: no such file or folder", file=sys.stderr)
        return 2
    report, env = diagnose(path)
    if env_only:
        if report.errors or env is None:
            for tag, text in report.lines:
                if tag == "ERROR":
                    print(f"cosim doctor: error: {text}", file=sys.stderr)
            return 1
        for k, v in env.items():
            print(f"{k}={v}")
        return 0
    for tag, text in report.lines:
        print(f"  {tag:<5} {text}" if tag else text)
    if env and "LEGSEA_LIBPYTHON" in env:
        print("A host that is not Python must be told which libpython to load:")
        for k, v in env.items():
            print(f"  export {k}={v}")
    elif env:
        ver = f"{sys.version_info.major}.{sys.version_info.minor}"
        print(f"A host that is not Python (a C program, Simulink, OMSimulator, a HIL rig) must load "
              f"libpython {ver} before it loads this FMU, and find its standard library:")
        for k, v in env.items():
            print(f"  export {k}={v}")
        print("A Python host (fmpy, libcosimpy, our master) needs nothing more. "
              "Without these, loading fails with \"undefined symbol: _Py_NoneStruct\" (no libpython) "
              "or the instantiation fails (no PYTHONHOME).")
    if report.errors:
        print(f"cosim doctor: {report.errors} problem(s) found", file=sys.stderr)
        return 1
    return 0
