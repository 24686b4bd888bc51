"""Build the project's FMUs into ``fmus/`` from their sources (``cosim build``).

``fmus/`` is the checkout's, or for a regular install the per-user project
folder's (:func:`legsea_tools.resources.fmu_dir`); the sources are found by
:mod:`legsea_tools.resources` under their checkout-relative names.

Each FMU bundles its slave module and the packages ``legsea_core`` (the
paper's math) and ``legsea_fmi`` (slave helpers) in ``resources/``, with the
docs in ``documentation/``. A stamp file records a digest of every source an
FMU is made of; an FMU is rebuilt only when that digest changes (or
``force``). Each build runs in a fresh interpreter so that nothing the build
imports leaks into the calling process.

The FMI 3.0 builds of the same five Python FMUs (pythonfmu3, ``legsea_fmi.fmi3``
bundled instead of ``legsea_fmi``) go to ``fmus/fmi3/<Name>.fmu`` under the same
model identifiers; build one by the name ``fmi3/<Name>``.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from . import resources

SLAVES: Dict[str, str] = {
    "LegSeaPlant": "src/plant_fmu/legsea_plant_slave.py",
    "MracBacksteppingController": "src/controller_fmu/legsea_mrac_slave.py",
    "GaitReference": "src/reference_fmu/legsea_gait_slave.py",
    "PidController": "src/controller_fmu/legsea_pid_slave.py",
    "SignalSource": "src/signal_fmu/legsea_signal_slave.py",
    "NetworkBridge": "src/bridge_fmu/legsea_bridge_slave.py",
    "SampleDelay": "src/delay_fmu/legsea_delay_slave.py",
    "NoisySensor": "src/sensor_fmu/legsea_sensor_slave.py",
}
# modules bundled in resources/ beside the slave module, per FMU
EXTRAS: Dict[str, Tuple[str, ...]] = {"NetworkBridge": ("src/bridge_fmu/legsea_bridge_link.py",)}
BUNDLED = ("src/legsea_core", "src/legsea_fmi")
DOCS = "docs/fmu"
# FMI 3.0 builds of the same declarations (pythonfmu3, legsea_fmi.fmi3): fmus/fmi3/<Name>.fmu, so the
# model identifiers stay the FMI 2 names; built by the name "fmi3/<Name>"
FMI3 = "fmi3/"
SLAVES3: Dict[str, str] = {
    "LegSeaPlant": "src/plant_fmu/legsea_plant_slave3.py",
    "MracBacksteppingController": "src/controller_fmu/legsea_mrac_slave3.py",
    "GaitReference": "src/reference_fmu/legsea_gait_slave3.py",
    "PidController": "src/controller_fmu/legsea_pid_slave3.py",
    "SignalSource": "src/signal_fmu/legsea_signal_slave3.py",
}
BUNDLED3 = ("src/legsea_core", "src/legsea_fmi")


class BuildError(RuntimeError):
    pass


def _bundled(pkg: str) -> Path:
    """The folder of a bundled package ("src/legsea_core") in this installation."""
    return resources.package_dir(pkg.split("/")[-1])


def _files(name: str) -> List[Tuple[str, Path]]:
    """(checkout-relative name, file) of every source of a pythonfmu FMU.

    The names are those of a checkout in either layout, so a digest does not
    depend on where the files are found.
    """
    if name.startswith(FMI3):
        script, bundled = SLAVES3[name[len(FMI3):]], BUNDLED3
    else:
        script, bundled = SLAVES[name], BUNDLED
    files = [(script, resources.source(script))]  # native ones: native.source_digest
    files += [(rel, resources.source(rel)) for rel in EXTRAS.get(name, ())]
    for pkg in bundled:
        base = _bundled(pkg)
        files += [(f"{pkg}/{p.relative_to(base).as_posix()}", p)
                  for p in sorted(base.rglob("*.py")) if "__pycache__" not in p.parts]
    docs = resources.source(DOCS)
    if docs.is_dir():
        files += [(f"{DOCS}/{p.relative_to(docs).as_posix()}", p)
                  for p in sorted(docs.rglob("*")) if p.is_file()]
    return files


# C FMUs (legsea_tools.native.NATIVES), built after the pythonfmu ones they mirror
NATIVE = ("LegSeaPlantNative", "MracBacksteppingControllerNative", "GaitReferenceNative", "SignalSourceNative")
NATIVE_BASE = {"LegSeaPlantNative": "LegSeaPlant", "MracBacksteppingControllerNative": "MracBacksteppingController",
               "GaitReferenceNative": "GaitReference", "SignalSourceNative": "SignalSource"}
# the FMI 3.0 build of the C plant (native3.build3), after the pythonfmu3 FMU it mirrors
NATIVE3 = {FMI3 + "LegSeaPlantNative": FMI3 + "LegSeaPlant"}


def digest(name: str) -> str:
    if name in NATIVE:
        from .native import source_digest
        return source_digest(digest(NATIVE_BASE[name]), name)
    if name in NATIVE3:
        from .native3 import source_digest3
        return source_digest3(digest(NATIVE3[name]), name[len(FMI3):])
    if name.startswith(FMI3):
        import pythonfmu3
        h = hashlib.sha256(f"pythonfmu3 {pythonfmu3.__version__}\n".encode())
    else:
        import pythonfmu
        h = hashlib.sha256(f"pythonfmu {pythonfmu.__version__}\n".encode())
    for rel, f in _files(name):
        h.update(rel.encode() + b"\0" + f.read_bytes() + b"\0")
    from . import shim
    for rel in shim.SOURCES_REL:      # the self-loading shim (both FMI versions share its core)
        h.update(rel.encode() + b"\0" + resources.source(rel).read_bytes() + b"\0")
    return h.hexdigest()


def _stamp(dest: Path, name: str) -> Path:
    if name.startswith(FMI3):
        return dest / "fmi3" / f".build-stamp-{name[len(FMI3):]}.json"
    return dest / f".build-stamp-{name}.json"


def has_pythonfmu3() -> bool:
    import importlib.util
    return importlib.util.find_spec("pythonfmu3") is not None


def all_names() -> List[str]:
    """Every FMU ``build`` knows: the pythonfmu ones, the C ones, and the FMI 3.0 ones
    ("fmi3/<Name>") where pythonfmu3 is installed (it is in the ``test`` extra, not a dependency)."""
    return list(SLAVES) + list(NATIVE) + ([FMI3 + n for n in SLAVES3] + list(NATIVE3) if has_pythonfmu3() else [])


def is_current(name: str, dest: Path) -> bool:
    fmu, stamp = dest / f"{name}.fmu", _stamp(dest, name)
    if not (fmu.is_file() and stamp.is_file()):
        return False
    try:
        return json.loads(stamp.read_text()).get("digest") == digest(name)
    except (OSError, ValueError):
        return False


def build(dest: Optional[Path] = None, force: bool = False, names: Optional[List[str]] = None,
          log=print) -> List[Tuple[str, Path, bool]]:
    """Build what is out of date; return (name, path, rebuilt) per FMU.

    ``dest`` defaults to ``fmus/`` of the project folder (the checkout's, or
    installed, the per-user one, with the packaged ``scenarios/`` next to it).
    """
    if dest is None:
        resources.scenarios_dir()     # installed: the system files that reference fmus/ next to it
    dest = Path(dest) if dest is not None else resources.fmu_dir()
    dest.mkdir(parents=True, exist_ok=True)
    out = []
    for name in names or all_names():
        if name in NATIVE:
            out.append(_build_native(name, dest, force, log))
            continue
        if name in NATIVE3:
            if not has_pythonfmu3():
                raise BuildError(f"building {name} needs pythonfmu3 (its modelDescription is {NATIVE3[name]}'s; "
                                 "pip install 'pythonfmu3>=0.3.4,<0.4')")
            out.append(_build_native3(name, dest, force, log))
            continue
        if name not in SLAVES and not (name.startswith(FMI3) and name[len(FMI3):] in SLAVES3):
            raise BuildError(f"unknown FMU {name!r}; known: {', '.join(all_names())}")
        if name.startswith(FMI3) and not has_pythonfmu3():
            raise BuildError(f"building {name} needs pythonfmu3 (pip install 'pythonfmu3>=0.3.4,<0.4')")
        path = dest / f"{name}.fmu"
        if not force and is_current(name, dest):
            out.append((name, path, False))
            continue
        log(f"building {_shown(path)}")
        proc = subprocess.run([sys.executable, "-m", "legsea_tools.build", "--one", name,
                               "--dest", str(dest)], capture_output=True, text=True)
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise BuildError(f"building {name} failed: {tail[0]}")
        out.append((name, path, True))
    return out


def _build_native(name: str, dest: Path, force: bool, log) -> Tuple[str, Path, bool]:
    from .native import NativeBuildError, build as build_native
    path = dest / f"{name}.fmu"
    if not force and is_current(name, dest):
        return name, path, False
    base_name = NATIVE_BASE[name]
    base = dest / f"{base_name}.fmu"
    if not is_current(base_name, dest):
        build(dest, force=False, names=[base_name], log=log)
    log(f"building {_shown(path)}")
    try:
        build_native(base, dest, digest(name), name)
    except NativeBuildError as exc:
        raise BuildError(f"building {name} failed: {exc}") from None
    _stamp(dest, name).write_text(json.dumps({"digest": digest(name)}) + "\n")
    return name, path, True


def _build_native3(name: str, dest: Path, force: bool, log) -> Tuple[str, Path, bool]:
    from .native3 import NativeBuildError, build3
    path = dest / f"{name}.fmu"
    if not force and is_current(name, dest):
        return name, path, False
    base_name = NATIVE3[name]
    if not is_current(base_name, dest):
        build(dest, force=False, names=[base_name], log=log)
    log(f"building {_shown(path)}")
    try:
        build3(dest / f"{base_name}.fmu", dest / "fmi3", digest(name), name[len(FMI3):])
    except NativeBuildError as exc:
        raise BuildError(f"building {name} failed: {exc}") from None
    _stamp(dest, name).write_text(json.dumps({"digest": digest(name)}) + "\n")
    return name, path, True


def _shown(path: Path) -> Path:
    """A path as the build log shows it: relative to the checkout, if inside it."""
    co = resources.checkout()
    return path.relative_to(co) if co is not None and path.is_relative_to(co) else path


def provides_directional(name: str) -> bool:
    """The component ``name`` declares ``directional`` (its shimmed FMU gives directional derivatives)."""
    from legsea_core.components import COMPONENTS
    decl = COMPONENTS.get(name)
    return decl is not None and decl.directional is not None


def _build_one(name: str, dest: Path) -> Path:
    if name.startswith(FMI3):
        return _build_one3(name, dest)
    from pythonfmu import FmuBuilder
    script = resources.source(SLAVES[name])
    docs = resources.source(DOCS)
    path = FmuBuilder.build_FMU(script, dest=dest, project_files=[_bundled(p) for p in BUNDLED]
                                + [resources.source(rel) for rel in EXTRAS.get(name, ())],
                                documentation_folder=docs if docs.is_dir() else None,
                                canGetAndSetFMUstate=True, canSerializeFMUstate=True)
    built = Path(path)
    if built.name != f"{name}.fmu":
        raise BuildError(f"{script} produced {built.name}, expected {name}.fmu")
    from . import shim
    # self-loading: finds libpython itself in a non-Python host; answers GetDirectionalDerivative
    shim.apply(built, directional=provides_directional(name))
    _stamp(dest, name).write_text(json.dumps({"digest": digest(name)}) + "\n")
    return built


def _build_one3(name: str, dest: Path) -> Path:
    from pythonfmu3 import FmuBuilder
    base = name[len(FMI3):]
    script = resources.source(SLAVES3[base])
    docs = resources.source(DOCS)
    (dest / "fmi3").mkdir(parents=True, exist_ok=True)
    path = FmuBuilder.build_FMU(script, dest=dest / "fmi3", project_files=[_bundled(p) for p in BUNDLED3],
                                documentation_folder=docs if docs.is_dir() else None,
                                canGetAndSetFMUState=True, canSerializeFMUState=True,
                                canHandleVariableCommunicationStepSize=True)  # pythonfmu3 0.3.4 writes false otherwise
    built = Path(path)
    if built.name != f"{base}.fmu":
        raise BuildError(f"{script} produced {built.name}, expected {base}.fmu")
    from . import shim
    # self-loading, as the FMI 2 builds: binaries/x86_64-linux/<id>.so is the shim
    shim.apply(built, directional=provides_directional(base))
    _stamp(dest, name).write_text(json.dumps({"digest": digest(name)}) + "\n")
    return built


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--one", required=True)
    ap.add_argument("--dest", required=True)
    a = ap.parse_args()
    _build_one(a.one, Path(a.dest))
