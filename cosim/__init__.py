"""cosim: a generic FMI 2.0 and FMI 3.0 co-simulation master on fmpy (layer 3).

It reads an SSP 1.0 system (``.ssd`` or zipped ``.ssp``), checks it, runs it
with Gauss-Seidel or Jacobi on an integer time grid and writes CSV plus a
JSON sidecar. It knows nothing of legs or SEAs: any FMI 2.0 co-simulation FMU
works in it.

Python API::

    from cosim import load_system, simulate
    result = simulate(load_system("scenarios/walking.ssd"), stop=10.0, step=1e-3)
    result.df          # pandas DataFrame, first column 'time'
"""
from .errors import CosimError, ConfigError, OutputError, SimulationError
from .ssp import SystemSpec, ComponentSpec, ConnectionSpec, load_system
from .master import simulate, Result

__all__ = ["CosimError", "ConfigError", "OutputError", "SimulationError", "SystemSpec", "ComponentSpec",
           "ConnectionSpec", "load_system", "simulate", "Result"]
__version__ = "0.1.0"
