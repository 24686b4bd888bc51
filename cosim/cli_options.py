"""What the commands of :mod:`cosim.cli` share: the usage error (:class:`_Usage`, exit 2),
calling a plugin's optional hook (:func:`_hook`), loading the system with the plugins'
``prepare`` (:func:`_load_spec`), and the values of the options ``run`` and ``check`` both
take (``--algorithm-option``, ``--implementation``)."""
from __future__ import annotations

import sys


class _Usage(Exception):
    pass


def _hook(plugin, name: str, *args):
    fn = getattr(plugin, name, None)
    return fn(*args) if fn is not None else None


def _log(m: str) -> None:
    print(m, file=sys.stderr)


def _load_spec(system: str, plugins):
    from . import load_system
    spec = load_system(system)
    for p in plugins:
        _hook(p, "prepare", spec, _log)
    return spec


def parse_algorithm_options(items) -> dict:
    """['order=1', 'method=newton', 'refresh=true'] -> {'order': 1, 'method': 'newton', 'refresh': True}."""
    from .util import parse_key_values
    return parse_key_values(items, "--algorithm-option")


def _apply_implementations(spec, items) -> None:
    """``--implementation plant=ModelExchange``: override the components' implementation."""
    from .errors import ConfigError
    names = {c.name: c for c in spec.components}
    bad = []
    for it in items:
        comp, sep, kind = it.partition("=")
        comp, kind = comp.strip(), kind.strip()
        if not sep or comp not in names or kind not in ("ModelExchange", "CoSimulation"):
            bad.append(f"--implementation {it!r}: expected COMPONENT=ModelExchange or COMPONENT=CoSimulation"
                       + (f" (components: {', '.join(names)})" if sep and comp not in names else ""))
            continue
        names[comp].implementation = kind
    if bad:
        raise ConfigError(bad)
