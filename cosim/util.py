"""Small helpers every layer of the master and the project's tools share (one copy each)."""
from __future__ import annotations

import hashlib
import importlib
import os
from typing import Optional, Union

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


class StartupProgress:
    """Start-up progress for a caller's ``report(what, done, total)``: ``tick(what, done,
    total)`` is called for every component a start-up phase ('check', 'instantiate',
    'initialize') handles; ``report`` is first called ``delay`` seconds after this object was
    made (a start-up that is quicker says nothing), then about every ``every`` seconds, and
    at the end of each phase it reported during. ``delay`` defaults to
    ``$COSIM_STARTUP_PROGRESS_AFTER`` seconds, else 1; ``every`` to 0.25 s, or ``delay`` if
    shorter (0: every tick is reported)."""

    def __init__(self, report, delay: Optional[float] = None, every: Optional[float] = None):
        import math
        import time
        if delay is None:
            try:
                delay = float(os.environ.get("COSIM_STARTUP_PROGRESS_AFTER", "1"))
            except ValueError:
                delay = 1.0
            delay = delay if math.isfinite(delay) and delay >= 0 else 1.0
        if every is None:
            every = min(0.25, delay)
        self.report, self.every, self._perf = report, every, time.perf_counter
        self.t_next = self._perf() + delay
        self.shown: set = set()

    def tick(self, what: str, done: int, total: int) -> None:
        if self.report is None:
            return
        now = self._perf()
        if now >= self.t_next or (done >= total and what in self.shown):
            if what in self.shown and done >= total:
                self.shown.discard(what)       # its end: reported once
            elif done < total:
                self.shown.add(what)
            self.report(what, done, total)
            self.t_next = now + self.every


def no_startup_progress(what: str, done: int, total: int) -> None:
    """The ``tick`` of a start-up nobody watches."""


def same_values(a, b) -> bool:
    """The values are the same (NaN equal to NaN: a NaN output is no change)."""
    return len(a) == len(b) and all(x == y or (x != x and y != y) for x, y in zip(a, b))


def parse_key_values(items, label: str = "--algorithm-option") -> dict:
    """['order=1', 'method=newton', 'refresh=true'] -> {'order': 1, 'method': 'newton',
    'refresh': True}: true/false, none/null, integers and floats converted, other values kept
    as strings. ``label`` names the source in the error (a CLI option, an annotation)."""
    out, bad = {}, []
    for it in items:
        key, sep, value = it.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            bad.append(f"{label} {it!r}: expected KEY=VALUE")
            continue
        low = value.lower()
        if low in ("true", "false"):
            out[key] = low == "true"
        elif low in ("none", "null"):
            out[key] = None
        else:
            try:
                out[key] = int(value)
            except ValueError:
                try:
                    out[key] = float(value)
                except ValueError:
                    out[key] = value
    if bad:
        raise ConfigError(bad)
    return out
