"""pythonfmu at interpreter exit (docs/reliability.md, "pythonfmu 0.7.0 at process exit").

When an instance of a pythonfmu FMU is made, :func:`remember` keeps its library's exported
``finalizePythonInterpreter``; an ``atexit`` hook (:func:`release`) calls each once at
interpreter exit, so that a user's own process that ran such FMUs through the API exits cleanly.
"""
from __future__ import annotations

import ctypes
import os

# the pythonfmu libraries' finalizePythonInterpreter, by address: called at interpreter exit
FINALIZERS: dict = {}


def release() -> None:
    """At interpreter exit (atexit), before the C-level exit handlers: release each pythonfmu
    library's static ``std::shared_ptr<PyState>`` through its own exported
    ``finalizePythonInterpreter``. Otherwise the C++ static destructor frees that pointer's
    control block first and the library's ``__attribute__((destructor))`` then assigns to the
    destroyed pointer, decrementing a count inside the freed block: when glibc has put that block
    in a bin, the decrement corrupts the bin's links and the process aborts ("corrupted
    double-linked list"). Released here, both later steps act on an empty pointer. A library
    whose instances were freed is left loaded (fmpy cannot unload it: its worker thread), so the
    function is still there."""
    for fn in list(FINALIZERS.values()):
        try:
            fn()
        except Exception:  # noqa: BLE001 - at exit, best effort
            pass
    FINALIZERS.clear()


def remember(fmu) -> None:
    """Keep the ``finalizePythonInterpreter`` of the pythonfmu library an instantiated FMU loaded
    (the FMU's own binary, or for a self-loading one, the pythonfmu library beside its shim:
    ``<id>_pythonfmu.so``, loaded by the shim at instantiation)."""
    import atexit
    libs = [getattr(fmu, "dll", None)]
    path = getattr(getattr(fmu, "dll", None), "_name", None)
    if path:
        base, ext = os.path.splitext(path)
        beside = base + "_pythonfmu" + ext
        try:
            libs.append(ctypes.CDLL(beside, mode=os.RTLD_NOLOAD | os.RTLD_NOW))
        except OSError:             # not a self-loading FMU (or not loaded): nothing beside
            pass
    for lib in libs:
        fn = getattr(lib, "finalizePythonInterpreter", None) if lib is not None else None
        if fn is not None:
            fn.restype, fn.argtypes = None, []
            if not FINALIZERS:
                atexit.register(release)
            FINALIZERS.setdefault(ctypes.cast(fn, ctypes.c_void_p).value, fn)
