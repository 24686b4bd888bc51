"""Signals that end a run orderly: the loop checks a flag between steps."""
from __future__ import annotations

from typing import Callable, Dict, List, Optional


class Interrupted(Exception):
    """The run was stopped between two steps by a signal (``Result.status`` 'interrupted')."""


def _handled():
    """SIGINT, SIGTERM and the other signals whose default action ends the process without
    letting it write anything (SIGHUP: the terminal closed; SIGQUIT; SIGUSR1/SIGUSR2): all
    stop the run between steps and keep its rows."""
    import signal
    names = ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT", "SIGUSR1", "SIGUSR2")
    return [getattr(signal, n) for n in names if hasattr(signal, n)]


class Signals:
    """The handled signals (:func:`_handled`) set ``flag``, which the loop checks between
    steps; a second signal runs the registered ``cleanups`` and calls ``abort`` (leave at
    once), unless ``critical`` is set (while results are being put in place), where it is
    only recorded. Use as a context manager: the old handlers are restored on exit. Only the
    main thread can install them; elsewhere this does nothing."""

    def __init__(self, abort: Optional[Callable[[], None]] = None):
        self.flag: List[int] = []
        self.abort = abort
        self.cleanups: List[Callable[[], None]] = []
        self.critical = False
        self.old: Dict[int, object] = {}

    def _handler(self, signum, frame):
        if self.flag and not self.critical:
            for c in list(self.cleanups):
                try:
                    c()
                except Exception:  # noqa: BLE001 - leaving anyway
                    pass
            if self.abort is None:
                raise KeyboardInterrupt
            self.abort()
        self.flag.append(signum)

    def __enter__(self):
        import signal
        import threading
        if threading.current_thread() is threading.main_thread():
            for s in _handled():
                try:
                    self.old[s] = signal.signal(s, self._handler)
                except (OSError, ValueError):    # not settable here
                    pass
        return self

    def __exit__(self, *exc):
        import signal
        for s, h in self.old.items():
            signal.signal(s, h)
        self.old = {}
        return False


_Signals = Signals
