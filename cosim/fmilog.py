"""FMU log messages: routed to their instance, and what native code prints on stderr
captured so that a failure is reported in one line with the FMU's own reason."""
from __future__ import annotations

import ctypes
import itertools
import os
from typing import Dict


class LogRouter:
    """Routes FMU log messages to their instance.

    fmpy's C logger proxy (which formats the printf-style messages) keeps a single
    callback per process, so one callback serves every instance. Each instance's
    callback struct carries a unique ``componentEnvironment`` token and messages
    are routed by it (not by instance name: two simulations in one process may use
    the same names). The table holds only instances that are alive.
    """

    def __init__(self):
        self.table: Dict[int, object] = {}
        self.tokens = itertools.count(1)      # next() is atomic under the GIL
        self.cb = None
        self.cb3 = None

    def callbacks(self, inst):
        """What ``inst``'s instantiate function takes: an fmi2CallbackFunctions struct, or
        for FMI 3 (instanceEnvironment token, fmi3LogMessageCallback)."""
        if inst.fmi3:
            return self._callbacks3(inst)
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        if self.cb is None:
            self.cb = fmi2CallbackLoggerTYPE(self._route)
        token = self._register(inst)
        cb = fmi2CallbackFunctions()
        cb.logger = self.cb
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        cb.componentEnvironment = token
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(cb))
        except Exception:  # noqa: BLE001 - no proxy on this platform: raw messages
            pass
        return cb

    def _register(self, inst) -> int:
        token = next(self.tokens)
        self.table[token] = inst
        inst.log_token = token
        return token

    def _callbacks3(self, inst):
        """FMI 3: messages come formatted already, so no proxy is needed."""
        from fmpy.fmi3 import fmi3LogMessageCallback
        if self.cb3 is None:
            self.cb3 = fmi3LogMessageCallback(self._route3)
        return self._register(inst), self.cb3

    def _route3(self, env, status, category, message) -> None:
        inst = self.table.get(env) if env is not None else None
        if inst is not None:
            inst.logger(env, None, status, category, message)

    def release(self, inst) -> None:
        self.table.pop(getattr(inst, "log_token", None), None)

    def _route(self, env, instance_name, status, category, message) -> None:
        inst = self.table.get(env) if env is not None else None
        if inst is None:   # a proxy that does not pass the environment: route by name
            name = instance_name.decode("utf-8", "replace") if instance_name else ""
            inst = next((i for i in self.table.values() if i.name == name), None)
        if inst is not None:
            inst.logger(env, instance_name, status, category, message)


LOG = LogRouter()


class CapturedStderr:
    """Capture what native code prints on file descriptor 2 (pythonfmu prints a slave's
    Python exception there), so that a failure is reported in one line with that reason."""

    def __init__(self):
        self.data = b""

    def __enter__(self):
        import sys
        import tempfile
        try:
            sys.stderr.flush()
            self.saved = os.dup(2)
            self.file = tempfile.TemporaryFile()
            os.dup2(self.file.fileno(), 2)
        except (OSError, ValueError, AttributeError):
            self.saved = None
        return self

    def __exit__(self, *exc):
        if self.saved is not None:
            os.dup2(self.saved, 2)
            os.close(self.saved)
            self.file.seek(0)
            self.data = self.file.read()
            self.file.close()
        return False

    def last_line(self) -> str:
        lines = [line.strip() for line in self.data.decode("utf-8", "replace").splitlines() if line.strip()]
        return lines[-1] if lines else ""

    def replay(self) -> None:
        if self.data:
            try:
                os.write(2, self.data)
            except OSError:     # stderr closed: nothing to show it on
                pass
