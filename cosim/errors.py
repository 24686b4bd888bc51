"""The project's exception family (one root, messages that name where and what)."""
from __future__ import annotations

from typing import Iterable, List


class CosimError(Exception):
    """Root of every error the master raises on purpose."""


class ConfigError(CosimError):
    """The system, its FMUs or the run settings are not usable.

    ``problems`` holds every problem found; the message lists them all.
    """

    def __init__(self, problems: Iterable[str], where: str = ""):
        self.problems: List[str] = list(problems)
        head = f"{where}: " if where else ""
        if len(self.problems) == 1:
            msg = head + self.problems[0]
        else:
            msg = head + f"{len(self.problems)} problems: " + "; ".join(self.problems)
        super().__init__(msg)


class SimulationError(CosimError):
    """An FMU failed during the run. ``result`` holds the rows recorded so far."""

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


class OutputError(CosimError):
    """The output path cannot be used (checked before a run): exit 2."""
