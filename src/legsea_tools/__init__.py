"""legsea_tools: this project's tooling on top of the generic master (layer 4).

Building the FMUs from their sources, the walking scenario, metrics, plots,
the step-size stability study and the benchmark. The master (``cosim``)
does not import this package except from its command line, which offers
these project commands next to the generic ones.
"""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
