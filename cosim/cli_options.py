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
    from .errors import ConfigError
    out, bad = {}, []
    for it in items:
        key, sep, value = it.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            bad.append(f"--algorithm-option {it!r}: expected KEY=VALUE")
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
