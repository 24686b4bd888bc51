"""The argument parser of ``cosim``: the generic commands, their options, the plugins' run
arguments and commands, and the exit codes shown by ``cosim --help`` (:data:`EXIT_CODES`).

Exit codes, for every command:
  0    success
  1    the work ran and failed: the simulation failed mid-run (the rows so far are
       written), the comparison found differences, validate/doctor found problems in an
       FMU, or the results could not be written where asked (they went to a fallback
       file, whose path is printed)
  2    the user's input is wrong: arguments, the system file, its FMUs, parameter values
       an FMU rejects when instantiated or initialized, the output path; nothing is
       written and no earlier result is touched
  3    an internal error (a bug): one line, please report it (COSIM_DEBUG=1 shows the
       traceback)
  130  interrupted (SIGINT/SIGTERM): a run stops between steps and writes the rows so far
       with "status": "interrupted" in the sidecar; a second interrupt aborts at once
"""
from __future__ import annotations

import argparse
from typing import Any, List

from .cli_commands import _cmd_check, _cmd_compare, _cmd_doctor, _cmd_validate
from .cli_options import _hook
from .cli_run import _cmd_run

EXIT_CODES = __doc__[__doc__.index("Exit codes"):]


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _add_run_options(p: argparse.ArgumentParser) -> None:
    from .driver import ALGORITHMS      # the registry, with every scheme registered
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="INST.VAR=VALUE",
                   help="set a parameter or input start value, e.g. --set plant.D=0.8 (repeatable)")
    p.add_argument("--allow-unconnected", action="store_true",
                   help="let inputs that are neither connected nor set keep their start values")
    p.add_argument("--algorithm", choices=tuple(ALGORITHMS),
                   help="master algorithm (default: the system's, else gauss-seidel; docs/cosim.md)")
    p.add_argument("--algorithm-option", dest="algorithm_options", action="append", default=[],
                   metavar="KEY=VALUE", help="an option of the algorithm, e.g. order=1, method=newton, "
                   "tol=1e-9, refresh=true (repeatable; each algorithm's options in docs/cosim.md)")
    p.add_argument("--implementation", dest="implementations", action="append", default=[],
                   metavar="COMPONENT=KIND", help="run a component as ModelExchange (integrated by the "
                   "master) or CoSimulation, whatever the system file says (repeatable)")


def _parser(plugins: List[Any]) -> argparse.ArgumentParser:
    names = ", ".join(getattr(p, "name", "?") for p in plugins)
    ap = _Parser(prog="cosim", formatter_class=argparse.RawDescriptionHelpFormatter,
                 description="FMI 2.0 co-simulation master (fmpy)"
                 + (f", with the commands of: {names}" if names else "")
                 + ". Run `cosim COMMAND --help` for each command.",
                 epilog=EXIT_CODES.rstrip() + "\n")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    r = sub.add_parser("run", help="run a system (.ssd/.ssp)"
                       + ("; default: the plugin's system" if plugins else ""))
    r.add_argument("system", nargs="?", help="SSP system file (default: the one a plugin names)")
    r.add_argument("--start", type=float, help="start time [s] (default: the .ssd's, else 0)")
    r.add_argument("--stop", type=float, help="stop time [s] (default: the .ssd's DefaultExperiment)")
    r.add_argument("--step", type=float, help="communication step size [s] (default: the .ssd's)")
    r.add_argument("--isolate", action="store_true",
                   help="run every FMU in a worker process of its own: a crashing FMU fails the run "
                        "(exit 1, the rows so far written) instead of killing it")
    r.add_argument("--tolerance", type=float, default=None, metavar="RTOL",
                   help="relative tolerance of the Model Exchange integrator (default: the .ssd's annotation, "
                        "else the ME FMUs' DefaultExperiment, else 1e-6), also handed to every FMU's own "
                        "solver (default there: the annotation's, else none)")
    r.add_argument("--event-mode", choices=("auto", "off"), default="auto",
                   help="FMI 3 Co-Simulation FMUs that declare hasEventMode run in Event Mode: their "
                        "events handled by the master, their next time event landed on by variable-step "
                        "algorithms (default auto; off: none)")
    r.add_argument("--clock", choices=("grid", "sum"), default=None,
                   help="fixed-step communication times: grid (t_k = start + k*step, the default) or "
                        "sum (a running sum t_k+1 = t_k + step, as OMSimulator; default: the .ssd's annotation)")
    r.add_argument("--step-timeout", type=float, default=None, metavar="SECONDS",
                   help="a call into an FMU that takes longer fails the run (exit 1, rows kept); "
                        "implies --isolate")
    r.add_argument("--output-interval", type=float, help="recording interval [s], a multiple of --step")
    r.add_argument("--order", help="Gauss-Seidel stepping order, comma separated component names")
    r.add_argument("--out", help="CSV to write (default results/<system name>.csv); a .json sidecar "
                   "is written next to it; a name ending in .parquet writes Parquet")
    r.add_argument("--format", dest="out_format", choices=("csv", "parquet"),
                   help="output format (default: from the --out suffix, else csv)")
    r.add_argument("--record", metavar="GLOBS",
                   help="record only the outputs matching these comma-separated glob patterns, "
                   "e.g. 'plant.*,controller.U_eq' (time is always recorded)")
    r.add_argument("--max-values", type=float, default=-1, metavar="N",
                   help="refuse runs recording more than N values (rows x columns; default 2e8 "
                   "for the CSV; 0 = no limit)")
    r.add_argument("--realtime", type=float, nargs="?", const=1.0, default=None, metavar="FACTOR",
                   help="hold each step to the wall clock: FACTOR 1 (the default) = real time, "
                        "0.5 = half speed; achieved timing in the sidecar's 'realtime' (docs/hil.md)")
    r.add_argument("--overrun", choices=("warn", "stop"), default="warn",
                   help="with --realtime: a step that starts late counts and the run ends with a "
                        "warning (warn), or the run stops there, exit 1, rows kept (stop)")
    r.add_argument("--overrun-tolerance", type=float, default=None, metavar="SECONDS",
                   help="with --realtime: lateness that counts as an overrun (default 10%% of a period)")
    r.add_argument("--quiet", action="store_true", help="no progress and no metrics")
    _add_run_options(r)
    r.set_defaults(cosim_command=_cmd_run)

    c = sub.add_parser("check", help="check a system without running it; report every problem")
    c.add_argument("system")
    c.add_argument("--no-instantiate", action="store_true",
                   help="skip instantiating and initializing the FMUs once (in a child process)")
    _add_run_options(c)
    c.set_defaults(cosim_command=_cmd_check)

    v = sub.add_parser("validate", help="validate FMUs (fmpy's checks of the modelDescription)")
    v.add_argument("fmus", nargs="+")
    v.set_defaults(cosim_command=_cmd_validate)

    cp = sub.add_parser("compare", help="compare a result CSV with a reference inside a tube; "
                        "exit 0 all pass, 1 some fail, 2 error")
    cp.add_argument("test", help="test result: FMPy CSV, csv-compare ';' CSV, libcosim CSV or folder")
    cp.add_argument("reference", help="reference result, same formats")
    cp.add_argument("--rtol-t", type=float, default=0.002, help="relative time tolerance (of the time span)")
    cp.add_argument("--atol-t", type=float, default=0.0, help="absolute time tolerance [s]")
    cp.add_argument("--rtol-y", type=float, default=0.002, help="relative value tolerance")
    cp.add_argument("--atol-y", type=float, default=0.0, help="absolute value tolerance")
    cp.add_argument("--nominal", type=float, default=0.001, help="floor of the value scale")
    cp.add_argument("--tol", dest="signal_tols", action="append", default=[], metavar="GLOB:KEY=V,...",
                    help="tolerances for matching signals, e.g. 'controller.K*:rtol_y=0.01,atol_y=1e-6'")
    cp.add_argument("--signals", action="append", default=[], metavar="GLOB",
                    help="compare only reference signals matching GLOB (repeatable)")
    cp.add_argument("--window", metavar="T0:T1", help="compare only t in [T0, T1] (either may be empty)")
    cp.add_argument("--map", dest="maps", action="append", default=[], metavar="TEST=REF",
                    help="rename a test signal to the reference's name (repeatable)")
    cp.add_argument("--nominals-from", metavar="SIDECAR.json",
                    help="use the FMUs' nominal attributes (FMUs named in a run's sidecar) as floors")
    cp.add_argument("--report", metavar="DIR", help="write summary.json, a CSV and PNG per signal, index.html")
    cp.add_argument("--failed-only", action="store_true", help="report files for failed signals only")
    cp.add_argument("--no-plots", action="store_true", help="no PNG files in the report")
    cp.set_defaults(cosim_command=_cmd_compare)

    dr = sub.add_parser("doctor", help="check an FMU and print what a host process needs to load it")
    dr.add_argument("fmu", help=".fmu file or unzipped FMU folder")
    dr.add_argument("--env", action="store_true", help="print only the KEY=VALUE lines a non-Python host needs")
    dr.set_defaults(cosim_command=_cmd_doctor)

    from .pack import add_command as _add_pack   # cosim pack (cosim/pack.py)
    _add_pack(sub)

    for p in plugins:
        _hook(p, "add_run_arguments", r)
        _hook(p, "add_commands", sub)
    return ap
