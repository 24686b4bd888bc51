"""The master's exception family: one root, messages that name where and what.

::

    CosimError
    ├── ConfigError        the system, its FMUs or the settings are not usable (nothing ran)
    ├── OutputError        an output path cannot be used (checked before a run)
    ├── FmiCallError       an FMI call returned fmi2Discard/Error/Fatal (component, function,
    │                      status, time); ``StepFailure`` is its old name
    ├── RunAborted         the master itself stopped the run (a real-time overrun with
    │                      ``overrun="stop"``, a step size below an algorithm's minimum, ...)
    └── SimulationError    raised by callers that want an exception instead of a failed Result
"""
from __future__ import annotations

import enum
from typing import Iterable, List, Optional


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


STATUS_NAMES = ("ok", "warning", "discard", "error", "fatal", "pending")


def status_label(status: int, prefix: str = "fmi2") -> str:
    """``fmi2Discard`` for (2, 'fmi2'), ``fmi3Error`` for (3, 'fmi3')."""
    if 0 <= status < len(STATUS_NAMES):
        return f"{prefix}{STATUS_NAMES[status].capitalize()}"
    return f"status {status}"


def _t(t: float) -> str:
    # a time for messages: 0.3, not 0.30000000000000004
    return repr(round(t, 12))


class FmiCallError(CosimError):
    """An FMI call returned a status above Warning, or an FMU logged an error.

    Like FMPy's ``FMICallException``, it carries what failed: ``component`` (instance name),
    ``function`` (the FMI function, e.g. ``fmi2DoStep``), ``status`` (the returned status,
    or None where the FMU returned no instance or only logged an error), ``time`` (the
    communication point, or None outside stepping) and ``detail`` (the FMU's own reason)."""

    def __init__(self, component: str, function: str, status: Optional[int] = None,
                 time: Optional[float] = None, detail: str = "", prefix: str = "fmi2",
                 message: Optional[str] = None):
        self.component, self.function, self.status, self.time = component, function, status, time
        self.detail = detail
        if message is None:
            at = f" at t={_t(time)}" if time is not None else ""
            how = f" with {status_label(status, prefix)}" if status is not None else ""
            message = f"component {component!r} failed in {function}{at}{how}" + (f": {detail}" if detail else "")
        super().__init__(message)

    @property
    def discarded(self) -> bool:
        """The FMU refused this call (fmi2Discard / fmi3Discard): an adaptive algorithm may
        roll back and retry with a smaller step."""
        return self.status == 2


StepFailure = FmiCallError     # the name it had before the error family


class RunAborted(CosimError):
    """The master stopped the run itself (its rows so far are kept)."""


class SimulationError(CosimError):
    """An FMU failed during the run. ``result`` holds the rows recorded so far.

    ``simulate`` returns a failed ``Result`` instead of raising; this is for callers that
    prefer an exception: ``result.raise_for_status()``."""

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


class OutputError(CosimError):
    """The output path cannot be used (checked before a run): exit 2."""


class Status(str, enum.Enum):
    """``Result.status``; compares equal to its value (``Status.OK == "ok"``)."""
    OK = "ok"
    FAILED = "failed"
    INTERRUPTED = "interrupted"

    def __str__(self) -> str:
        return self.value


class Phase(str, enum.Enum):
    """``Result.failed_in``: where a run that did not end ``ok`` stopped ('' = it did not fail)."""
    NONE = ""
    INSTANTIATION = "instantiation"
    INITIALIZATION = "initialization"
    STEP = "step"
    OUTPUT = "output"

    def __str__(self) -> str:
        return self.value
