"""Small helpers every layer of the master and the project's tools share (one copy each)."""
from __future__ import annotations

import hashlib
import importlib
import os
from typing import Union

from .errors import ConfigError

# The optional dependencies and the extra (pyproject.toml, [project.optional-dependencies])
# that installs each: the core is fmpy, pythonfmu, lxml and numpy.
EXTRA_OF = {
    "dask": "sweep", "distributed": "sweep", "tqdm": "sweep",
    "matplotlib": "plots", "pandas": "plots",
    "pyarrow": "parquet",
    "orjson": "fast",
}


def sha256_file(path: Union[str, os.PathLike], chunk: int = 1 << 20) -> "hashlib._Hash":
    """The SHA-256 of a file's bytes (FIPS 180-4), read in ``chunk``-byte pieces; the hash
    object, so that a caller can take ``hexdigest()`` or ``digest()``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for piece in iter(lambda: f.read(chunk), b""):
            h.update(piece)
    return h


def pid_alive(pid: int) -> bool:
    """Whether a process of this pid exists (signal 0; one we may not signal exists too)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def extra_message(module: str, what: str) -> str:
    """The one line that says which extra installs ``module`` for ``what``."""
    root = module.split(".")[0]
    extra = EXTRA_OF.get(root)
    if extra is None:
        return f"{what} needs the Python package {root!r}, which is not installed"
    return f"{what} needs {root}, which is not installed: pip install 'legsea-cosim[{extra}]'"


def require(module: str, what: str):
    """Import ``module`` (e.g. ``"distributed"``) or raise a ConfigError (exit 2) naming the
    extra that installs it; ``what`` names the command or feature that needs it."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.split(".")[0] != module.split(".")[0]:
            raise                            # the package is there but is broken inside
        raise ConfigError([extra_message(module, what)]) from None
