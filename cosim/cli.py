"""Command line: ``cosim {run,check,validate,compare,doctor}`` plus the commands of plugins.

``run``, ``check``, ``validate``, ``compare`` and ``doctor`` are generic (any FMI 2.0
co-simulation FMUs). A project adds its own commands (this project: ``build``,
``stability``, ``study``, ``bench``), a default system for ``run`` and hooks around a
run (build the FMUs before, metrics and plots after) through the ``cosim.plugins``
entry point group (:mod:`cosim.plugins`); this module imports nothing of any project.
Flags are the keyword arguments of :func:`cosim.simulate`. Two optional plugin hooks of
``cosim run`` beyond :mod:`cosim.plugins`' list (docs/reliability.md):
``outputs(out, args) -> [paths]`` names the files the plugin writes after the run (checked
before it like the output: not an input, not someone else's file), and
``verdict(result, out, args, log) -> Optional[str]``, called after every successful run (also
with --quiet), whose returned message fails the run (exit 1, sidecar status "failed").

The exit codes (every command) are :data:`cosim.cli_parser.EXIT_CODES`, shown by ``cosim --help``.

The command line's parts, one concept a module (this one re-exports their names and owns
the process: :func:`main`, the guarded streams, the way out): :mod:`cosim.cli_parser` (the
parser, the exit codes), :mod:`cosim.cli_options` (what the commands share),
:mod:`cosim.cli_run` (``cosim run``), :mod:`cosim.cli_commands` (check, validate, doctor,
compare).
"""
from __future__ import annotations

import os
import sys
from typing import List, Optional

from .cli_commands import _cmd_check, _cmd_compare, _cmd_doctor, _cmd_validate, _parse_tol  # noqa: F401
from .cli_options import (_Usage, _apply_implementations, _hook, _load_spec, _log,  # noqa: F401
                          parse_algorithm_options)
from .cli_parser import EXIT_CODES, _add_run_options, _Parser, _parser  # noqa: F401
from .cli_run import (_add_metrics, _check_plugin_outputs, _cmd_run, _finish_run, _hard_abort,  # noqa: F401
                      _is_png, _mark_failed, _progress, run_inputs)

REPORT_HINT = "this is a bug in cosim or a plugin; please report it with the command line"
__all__ = ["main", "EXIT_CODES", "REPORT_HINT", "parse_algorithm_options", "run_inputs"]


def main(argv: Optional[List[str]] = None) -> int:
    """The command line. Called without ``argv`` (as the ``cosim`` program) it owns the
    process: after a pythonfmu FMU was loaded it leaves through :func:`_leave` instead
    of returning, which skips the C-level exit handlers where pythonfmu 0.7.0's binary
    reads freed memory (docs/reliability.md)."""
    if argv is None:
        _guard_streams()
    rc = _main(argv)
    if argv is None:
        from . import master
        if master.PYTHONFMU_LOADED:
            _leave(rc)
    return rc


class _SafeStream:
    """stdout/stderr of the ``cosim`` program: a write or flush that fails (a closed pipe, as
    ``cosim run ... | head -1`` leaves it; EIO) sends the rest of the stream to /dev/null
    instead of raising. A closed output stream is not the run's failure: the results and
    figures are still written and the exit code is the run's (docs/reliability.md)."""

    def __init__(self, stream, fd: int):
        self._s, self._fd, self.broken = stream, fd, False

    def _lost(self) -> None:
        self.broken = True
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, self._fd)      # later flushes of the buffer (also at exit) succeed
            os.close(null)
        except OSError:
            pass

    def write(self, text):
        if self.broken:
            return len(text)
        try:
            return self._s.write(text)
        except (OSError, ValueError):
            self._lost()
            return len(text)

    def flush(self):
        if self.broken:
            return
        try:
            self._s.flush()
        except (OSError, ValueError):
            self._lost()

    def isatty(self):
        try:
            return (not self.broken) and self._s.isatty()
        except (OSError, ValueError):
            return False

    def __getattr__(self, name):
        return getattr(self._s, name)


def _guard_streams() -> None:
    """Before anything else, when ``cosim`` owns the process: a standard descriptor that is
    closed (``>&-``, ``2>&-``) is opened on /dev/null -- else the first file the run opens
    would get descriptor 1 or 2, and whatever an FMU prints would land in the results -- and
    stdout/stderr become :class:`_SafeStream`."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            try:
                null = os.open(os.devnull, os.O_RDWR)
                if null != fd:
                    os.dup2(null, fd)
                    os.close(null)
            except OSError:
                pass
    for name, fd in (("stdout", 1), ("stderr", 2)):
        stream = getattr(sys, name)
        if stream is None:
            stream = open(fd, "w", closefd=False)
        if not isinstance(stream, _SafeStream):
            setattr(sys, name, _SafeStream(stream, fd))


def _leave(rc: int) -> None:
    """Flush, run the Python-level exit handlers (they remove the unzipped .ssp folders),
    then end the process without finalizing the interpreter or running the C-level exit
    handlers. Every result file is written and closed before this point."""
    import atexit
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    os._exit(rc if isinstance(rc, int) else 1)


def _main(argv: Optional[List[str]] = None) -> int:
    import signal
    from .plugins import load_plugins
    plugins = load_plugins()
    ap = _parser(plugins)
    a = ap.parse_args(argv)
    if a.command is None:
        ap.print_help()
        return 2
    from .errors import CosimError
    known: tuple = (CosimError, _Usage)
    for p in plugins:
        known += tuple(getattr(p, "user_errors", ()) or ())
    if hasattr(signal, "SIGXFSZ"):     # `ulimit -f`: let a write fail with EFBIG, not kill us
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

    def _term(signum, frame):
        raise KeyboardInterrupt
    # SIGTERM and the other signals that would end the process without a word (SIGHUP: the
    # terminal closed), as Ctrl-C: every command's own interrupt path (a sweep writes the table
    # of what is done; `cosim run` installs its own handlers for the run)
    from .signals import _handled
    old_handlers = {s: signal.signal(s, _term) for s in _handled() if s != signal.SIGINT}
    try:
        generic = getattr(a, "cosim_command", None)
        if generic is not None:
            return generic(a, plugins)
        return a.handler(a)
    except known as exc:
        print(f"cosim {a.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: still one line, the traceback on request
        if os.environ.get("COSIM_DEBUG"):
            raise
        msg = " ".join(str(exc).split())
        print(f"cosim {a.command}: internal error: {type(exc).__name__}: {msg} ({REPORT_HINT}; "
              "set COSIM_DEBUG=1 for the traceback)", file=sys.stderr)
        return 3
    finally:
        for s, h in old_handlers.items():
            signal.signal(s, h)
