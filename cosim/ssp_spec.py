"""The flat system the master runs: :class:`SystemSpec` (its components, FMU-to-FMU
connections, experiment settings, what the reader tolerated, the systems' connectors as
recorded signals), as :func:`cosim.ssp.load_system` returns it after reading and flattening
an SSP file (:mod:`cosim.ssp_parse`, :mod:`cosim.ssp_flatten`), or
:func:`cosim.ssp.system_from_fmu` for a bare FMU. Plain dataclasses: no XML here."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional, Union


Value = Union[float, int, bool, str]


@dataclass
class ComponentSpec:
    name: str
    source: str                       # absolute path of the FMU file (or folder, or CSV table)
    parameters: Dict[str, Value] = field(default_factory=dict)
    line: Optional[int] = None
    implementation: Optional[str] = None   # "CoSimulation", "ModelExchange", ... or None: the master decides
    kind: str = "fmu"                 # "fmu" or "table" (a CsvTable whose outputs are its columns)


@dataclass
class ConnectionSpec:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    line: Optional[int] = None
    factor: float = 1.0          # end = factor * start + offset (transformations and unit conversions)
    offset: float = 0.0

    def __str__(self) -> str:
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


@dataclass
class ConnectorSignal:
    """A system connector (``SuT.wB``; a top-level one by its own name) and what drives it:
    ``factor * component.variable + offset`` (unit conversions and transformations composed)."""
    name: str
    component: str
    variable: str
    factor: float = 1.0
    offset: float = 0.0


CLOCKS = ("grid", "sum")     # fixed-step communication times (docs/cosim.md, "The clock")


@dataclass
class SystemSpec:
    name: str
    path: str
    components: List[ComponentSpec]
    connections: List[ConnectionSpec]
    start_time: Optional[float] = None
    stop_time: Optional[float] = None
    step_size: Optional[float] = None
    algorithm: Optional[str] = None
    # the annotation's options for ``algorithm`` (``algorithmOptions="refresh=all"``)
    algorithm_options: Optional[Dict[str, object]] = None
    order: Optional[List[str]] = None
    tolerance: Optional[float] = None   # relative tolerance for the FMUs' solvers (annotation)
    clock: Optional[str] = None         # fixed-step communication times: "grid" or "sum" (annotation)
    single_fmu: bool = False     # a bare .fmu run as a one-component system (inputs keep start values)
    warnings: List[str] = field(default_factory=list)   # what the reader tolerated (ignored elements, ...)
    # the systems' connectors, each as the FMU output that drives it (recorded as results)
    signals: List["ConnectorSignal"] = field(default_factory=list)

    def component(self, name: str) -> ComponentSpec:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)
