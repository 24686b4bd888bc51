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
"""

_WHERE = {"ComponentSlave": "fmi2", "ComponentSlave3": "fmi3", "ComponentInstance": "common",
          "VariableTypes": "common", "check_declaration": "common", "add_unit_definitions": "common"}

__all__ = sorted(_WHERE)


def __getattr__(name):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'legsea_fmi' has no attribute {name!r}")
    import importlib
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)
