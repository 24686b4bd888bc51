"""The ``cosim sweep`` command line (legsea_tools.sweep is the engine, imported when it runs).

Every ``cosim`` command line builds every plugin subcommand's parser, so this module stays
light: argparse only.
"""
from __future__ import annotations


def add_cluster_arguments(p) -> None:
    """--workers, --scheduler, --upload (shared by sweep, stability, study)."""
    p.add_argument("--workers", type=int, help="local Dask worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="run on an existing Dask cluster instead of a local one")
    p.add_argument("--upload", action="store_true",
                   help="send the FMU files to the workers (default: workers read the same paths)")


def add_parser(subparsers):
    """The ``sweep`` subcommand (for a plugin's ``add_commands``); sets ``handler``."""
    p = subparsers.add_parser("sweep", help="parameter grids and Monte Carlo runs of a system on Dask",
                              description="Parameter sweeps and Monte Carlo studies of any SSP system on Dask (docs/studies.md).")
    p.add_argument("system", help="SSP system file (.ssd or .ssp)")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=A:B:N|V1,V2,...",
                   help="a grid (start:stop:count[:log] inclusive, or a comma list); several form their product")
    p.add_argument("--sample", action="append", default=[], metavar="NAME=DIST(...)",
                   help="sampled parameter: normal(mu,sd), uniform(a,b), loguniform(a,b), "
                        "lognormal(mu,sigma), triangular(a,mode,b)")
    p.add_argument("--samples", type=int, default=0, help="number of draws (with --sample)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws (numpy PCG64)")
    p.add_argument("--design", choices=("random", "lhs"), default="random", help="plain or Latin hypercube draws")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="INST.VAR=VALUE",
                   help="a value fixed in every run (repeatable)")
    p.add_argument("--allow-unconnected", action="store_true")
    p.add_argument("--start", type=float)
    p.add_argument("--stop", type=float)
    p.add_argument("--step", type=float)
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"))
    p.add_argument("--output-interval", type=float)
    p.add_argument("--metrics", action="append", default=[], metavar="SPEC",
                   help="'walking' or FUNC:SIGNAL[-SIGNAL][@T0:T1], e.g. rms:controller.e1@2: (repeatable; "
                        "default: walking metrics if the result has them, else max_abs of every output)")
    p.add_argument("--transient", type=float, default=2.0, help="seconds excluded from the walking metrics")
    add_cluster_arguments(p)
    p.add_argument("--out", help="output folder (default results/sweep/<system>)")
    p.add_argument("--series", action="store_true", help="also write every run's time series to DIR/series/")
    p.add_argument("--retry-failed", action="store_true", help="when resuming, run failed cases again")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--verbose", action="store_true", help="one line per finished run")
    p.set_defaults(handler=_handle)
    return p



def _handle(a) -> int:
    from .sweep import handle
    return handle(a)
