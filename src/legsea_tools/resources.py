"""Where the project's files are: a source checkout, or the installed package.

The FMU builds need files that are not Python modules of an importable
package: the slave scripts (``src/*_fmu/*.py``), the C plant
(``src/*_fmu/*.c``), the system files (``scenarios/*.ssd``), the FMU
documentation (``docs/fmu``) and the normative gait data
(``data/hip_flexion_normative.csv``). Every one is named here by its path in a
checkout, and found (docs/architecture.md, "Installed vs checkout"):

- **checkout** (an editable install, ``make setup`` / ``pip install -e .``):
  in the checkout the install was made from, as recorded by the installer in
  the distribution's ``direct_url.json`` (PEP 610); built FMUs go to its
  ``fmus/``, the default system is its ``scenarios/walking.ssd``;
- **installed** (``pip install .`` or a wheel): in the package data
  ``legsea_tools/_project/`` (the same relative paths, shipped by
  ``pyproject.toml``); built FMUs go to ``fmus/`` of a per-user project
  folder, :func:`installed_home`, next to ``scenarios/`` copied byte for byte
  from the package, so that the systems' ``../fmus/...`` sources resolve.

Nothing here walks up from ``__file__``.
"""
from __future__ import annotations

import functools
import json
import os
from importlib import metadata, resources
from pathlib import Path
from typing import Optional
from urllib.parse import unquote, urlparse

DIST = "legsea-cosim"
PACKAGED = "_project"              # legsea_tools/_project/<checkout-relative path> in a wheel
HOME_ENV = "LEGSEA_COSIM_HOME"     # overrides installed_home()
CHECKOUT_ENV = "LEGSEA_COSIM_CHECKOUT"   # use this source tree as the checkout (tests/mutants)


class ProjectFilesError(RuntimeError):
    """A file the build needs is not where the installation says it is."""


@functools.lru_cache(maxsize=None)
def checkout() -> Optional[Path]:
    """The source checkout of an editable install, else None (a regular install).

    Read from ``direct_url.json`` of the ``legsea-cosim`` distribution that
    the import system finds first: ``{"url": "file:///...", "dir_info":
    {"editable": true}}``. ``$LEGSEA_COSIM_CHECKOUT`` names another source
    tree instead (the mutation check runs the tests on a mutated copy with
    ``PYTHONPATH`` pointing into it).
    """
    env = os.environ.get(CHECKOUT_ENV)
    if env:
        path = Path(env).expanduser().absolute()
        if not (path / "pyproject.toml").is_file():
            raise ProjectFilesError(f"${CHECKOUT_ENV}={env!r} is not a source checkout (no pyproject.toml)")
        return path
    try:
        dist = metadata.distribution(DIST)
    except metadata.PackageNotFoundError:
        return None
    text = dist.read_text("direct_url.json")
    if not text:
        return None
    try:
        info = json.loads(text)
    except ValueError:
        return None
    if not (info.get("dir_info") or {}).get("editable"):
        return None
    url = urlparse(info.get("url", ""))
    if url.scheme != "file":
        return None
    path = Path(unquote(url.path))
    return path if (path / "pyproject.toml").is_file() else None


def packaged_root() -> Path:
    """``legsea_tools/_project`` of the installed package (the wheel's copy of the files)."""
    base = resources.files("legsea_tools") / PACKAGED
    path = Path(str(base))
    if not path.is_dir():
        raise ProjectFilesError(
            f"the installed package has no {PACKAGED}/ folder ({path}): reinstall legsea-cosim "
            "with `pip install .` from a checkout, or use an editable install")
    return path


def source(rel: str) -> Path:
    """A file or folder the build needs, named by its path in a checkout.

    ``source("scenarios/walking.ssd")``, ``source("src/plant_fmu/legsea_plant_slave.py")``,
    ``source("docs/fmu")``, ``source("data/hip_flexion_normative.csv")``.
    """
    co = checkout()
    return (co if co is not None else packaged_root()) / rel


def package_dir(name: str) -> Path:
    """The folder of an importable package bundled into the FMUs (``legsea_core``, ``legsea_fmi``).

    In a checkout ``src/<name>``; installed, where the import system finds it
    (without importing it).
    """
    co = checkout()
    if co is not None:
        return co / "src" / name
    import importlib.util
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise ProjectFilesError(f"package {name!r} is not installed; reinstall legsea-cosim")
    return Path(list(spec.submodule_search_locations)[0])


def installed_home() -> Path:
    """The per-user project folder of a regular install: ``fmus/``, ``scenarios/``.

    ``$LEGSEA_COSIM_HOME`` if set, else ``$XDG_CACHE_HOME/legsea-cosim/<version>``
    (``~/.cache/...`` without XDG_CACHE_HOME): one folder per installed
    version, shared by every working directory, so the FMUs are built once.
    """
    env = os.environ.get(HOME_ENV)
    if env:
        return Path(env).expanduser().absolute()
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    try:
        version = metadata.version(DIST)
    except metadata.PackageNotFoundError:
        version = "unknown"
    return Path(cache).expanduser().absolute() / "legsea-cosim" / version


def project_dir() -> Path:
    """Where ``fmus/`` and ``scenarios/`` are: the checkout, or :func:`installed_home`."""
    co = checkout()
    return co if co is not None else installed_home()


def scenarios_dir() -> Path:
    """``scenarios/`` of :func:`project_dir`; installed, refreshed from the package first.

    Each packaged ``.ssd`` is copied byte for byte when the home's copy is
    missing or differs (a user's own files there are left alone).
    """
    co = checkout()
    if co is not None:
        return co / "scenarios"
    src = packaged_root() / "scenarios"
    dest = installed_home() / "scenarios"
    dest.mkdir(parents=True, exist_ok=True)
    for f in sorted(src.glob("*.ssd")):
        data = f.read_bytes()
        target = dest / f.name
        if not target.is_file() or target.read_bytes() != data:
            tmp = target.with_name(f".{f.name}.tmp{os.getpid()}")
            tmp.write_bytes(data)
            os.replace(tmp, target)
    return dest


def fmu_dir() -> Path:
    """``fmus/`` of :func:`project_dir`, where ``cosim build`` puts the FMUs."""
    return project_dir() / "fmus"
