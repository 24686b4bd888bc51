"""legsea_fmi: the one shared layer of the project's Python FMUs (layer 2, no physics).

- :mod:`legsea_fmi.common` — what an FMU instance of a component does, for any FMI version
  (:class:`~legsea_fmi.common.ComponentInstance`), and the contract of a slave, written once;
- :mod:`legsea_fmi.fmi2` — :class:`~legsea_fmi.fmi2.ComponentSlave`, the pythonfmu (FMI 2.0)
  base class;
- :mod:`legsea_fmi.fmi3` — :class:`~legsea_fmi.fmi3.ComponentSlave3`, the pythonfmu3 (FMI 3.0)
  base class.

An FMU bundles this whole package but imports only its own FMI version's module (an FMI 3
FMU has no pythonfmu, an FMI 2 one no pythonfmu3), so nothing is imported here: the names
below are looked up when first asked for (``from legsea_fmi import ComponentSlave``).

Several of the project's FMUs in one process share these packages: the first FMU to import
``legsea_core`` or ``legsea_fmi`` puts its ``resources/`` copy in ``sys.modules``, and a host
(fmpy, cosim) may delete that FMU's folder while the process lives on. A later FMU's submodule
(an FMI 3 slave's ``legsea_fmi.fmi3`` after an FMI 2 FMU) would then be looked for in the deleted
folder only, and not be found (or, in an editable install, be found in the checkout instead of
the FMU). Each slave therefore calls :func:`use_bundle` first; it is defined here, not in a
submodule, so that it is callable on whichever copy of the package was imported first.

The same holds for the registry of constructed slaves (:func:`constructed`,
:func:`claim_constructed`): the self-loading shim (src/pyshim) calls ``claim_constructed`` right
after pythonfmu's Instantiate (or Reset) returns, to learn which Python object the new FMI
instance is, and calls that slave's ``legsea_directional_derivative`` on GetDirectionalDerivative
(pythonfmu 0.7 and pythonfmu3 0.3.4 have no such call; docs/interop.md, "Directional derivatives
of our FMUs").
"""

_WHERE = {"ComponentSlave": "fmi2", "ComponentSlave3": "fmi3", "ComponentInstance": "common",
          "VariableTypes": "common", "check_declaration": "common", "add_unit_definitions": "common"}

__all__ = sorted(_WHERE) + ["use_bundle", "constructed", "claim_constructed"]

# threading.get_ident() -> a weak reference to the slave constructed last in that thread
_CONSTRUCTED: dict = {}


def constructed(slave) -> None:
    """Note ``slave`` as the one constructed last in this thread (ComponentInstance does, at construction)."""
    import threading
    import weakref
    _CONSTRUCTED[threading.get_ident()] = weakref.ref(slave)


def claim_constructed():
    """The slave constructed last in this thread, forgotten here (a second claim gives None); None if
    none is alive. Keyed by the OS thread, not by a Python thread state: a non-Python host's thread
    gets a new thread state at each PyGILState_Ensure."""
    import threading
    ref = _CONSTRUCTED.pop(threading.get_ident(), None)
    return None if ref is None else ref()


def use_bundle(slave_file: str) -> None:
    """Look for submodules of ``legsea_core`` and ``legsea_fmi`` not imported yet in the
    FMU's own ``resources/`` (the folder of ``slave_file``) first, if another copy of the
    packages was imported first (see the module docstring); no change when this FMU's copy is
    the one imported."""
    import os
    import sys
    resources = os.path.dirname(os.path.abspath(slave_file))
    for name in ("legsea_core", "legsea_fmi"):
        module = sys.modules.get(name)
        folder = os.path.join(resources, name)
        if module is not None and os.path.isdir(folder) and folder not in module.__path__:
            # a new list: the module's spec (where importlib.util.find_spec says the package is) keeps its own
            module.__path__ = [folder, *module.__path__]


def __getattr__(name):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'legsea_fmi' has no attribute {name!r}")
    import importlib
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)
