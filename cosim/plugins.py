"""How a project plugs its commands into the generic ``cosim`` command line.

The master (``cosim``) imports nothing of any project. A project that wants its
own commands next to ``run``/``check``/``compare`` (build, studies, benchmarks)
or wants to add something to ``cosim run`` (a default system, building its FMUs
before a run, metrics and plots after it) declares an entry point in the group
``cosim.plugins`` of its ``pyproject.toml``::

    [project.entry-points."cosim.plugins"]
    legsea = "legsea_tools.plugin:plugin"

The entry point names an object with the attributes below; every attribute is
optional (a missing one means "nothing to add"). The contract:

``name: str``
    Shown in ``cosim --help`` and in error messages.

``add_commands(subparsers) -> None``
    Add subcommands with ``subparsers.add_parser(...)``; each parser sets
    ``set_defaults(handler=callable)``, a callable taking the parsed
    ``argparse.Namespace`` and returning the process exit code (0 ok, 1 the work
    ran and failed, 2 the user's input is wrong, 130 interrupted). The generic
    CLI maps the plugin's ``user_errors`` (and ``cosim.CosimError``) to exit 2,
    KeyboardInterrupt to 130 and anything else to 3. Check arguments before doing
    any work.

``add_run_arguments(parser) -> None``
    Add options to ``cosim run`` (for example ``--transient``, ``--no-plots``).

``default_system() -> Optional[str]``
    The system ``cosim run`` runs when none is given (the first plugin that
    returns one wins).

``prepare(spec, log) -> None``
    Called with the loaded ``cosim.ssp.SystemSpec`` before ``cosim run`` and
    ``cosim check`` use it (for example: rebuild the project's FMUs that the
    system references and whose sources changed). ``log(str)`` writes a line to
    stderr.

``check_run(args, spec) -> None``
    Called before ``cosim run`` starts, with the parsed run options and the loaded
    system; raise one of ``user_errors`` to refuse the run (exit 2, nothing written), for
    example when a plugin option does not fit the run's length. May fill in defaults
    that depend on the system.

``report(result, out, args, log) -> Optional[dict]``
    Called after ``cosim run`` wrote its results (``result`` is the master's
    ``Result``, ``out`` the CSV path, ``args`` the parsed run options). Prints
    metrics, writes plots; may return a dict of metrics that the master adds to
    the JSON sidecar under ``"metrics"``. Must not raise for a system that is not
    the project's: return None.

``user_errors: tuple``
    Exception classes that mean the user's input is wrong (exit 2).
"""
from __future__ import annotations

import sys
from typing import Any, List

GROUP = "cosim.plugins"


def load_plugins(group: str = GROUP) -> List[Any]:
    """The objects named by the installed entry points of ``group``, in name order.

    A plugin that fails to import is skipped with a one-line warning on stderr,
    so that a broken project never takes the generic master down with it.
    """
    from importlib import metadata
    try:
        eps = metadata.entry_points(group=group)          # Python >= 3.10
    except TypeError:                                     # Python 3.9
        eps = metadata.entry_points().get(group, [])
    plugins = []
    for ep in sorted(eps, key=lambda e: e.name):
        try:
            plugins.append(ep.load())
        except Exception as exc:  # noqa: BLE001 - report and go on without it
            print(f"cosim: warning: plugin {ep.name!r} ({ep.value}) cannot be loaded: "
                  f"{type(exc).__name__}: {exc}", file=sys.stderr)
    return plugins
