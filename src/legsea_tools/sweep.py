"""Parameter sweeps and Monte Carlo studies of any SSP system on Dask (``cosim sweep``).

The engine (docs/studies.md), one module per concept, every name re-exported here:

- :mod:`.sweep_design` - the values of the command line, grids, distributions and their draws
  (random or Latin hypercube, from ``--seed``), and the sizing of a design before it runs; a
  *design* is the product of every ``--grid`` and, with ``--sample``, ``--samples`` draws at
  every grid point; ``--set`` values are fixed in every case;
- :mod:`.sweep_metrics` - what is measured in each run (``--metrics``);
- :mod:`.sweep_cases` - the cases, each keyed by a hash of the system (the .ssd and FMU
  bytes), its settings, values and metrics, so the same command into the same folder skips
  what is done (after an interrupt too), and the same seed gives the same table;
- :mod:`.sweep_cluster` - the Dask cluster (a LocalCluster of single-threaded worker
  processes, or ``--scheduler``); its scratch space in its own temp folder, removed;
- :mod:`.sweep_engine` - the runners and the task a worker runs; a run that fails is a row
  with status ``failed``; a worker that dies is replaced and the case retried once;
- :mod:`.sweep_tables` - ``DIR/done.jsonl``, the table (``runs.parquet``, ``runs.csv``) and
  ``study.json`` (a folder holding another study is refused);
- :mod:`.sweep_report` - PNGs (metric vs parameter, heat maps, histograms, scatter matrix)
  and ``summary.md``;
- :mod:`.sweep_cli` - the command line, light to import.
"""
from __future__ import annotations

from .sweep_cases import (FORMAT, Case, build_cases, case_key, check_names, default_out,  # noqa: F401
                          snap_stop, system_fingerprint, system_outputs)
from .sweep_cli import add_cluster_arguments, add_parser, handle  # noqa: F401
from .sweep_cluster import Cluster, _set_allowed_failures  # noqa: F401
from .sweep_design import (MAX_RUNS, SETTINGS, WORKERS_PER_CORE, Distribution, SweepError,  # noqa: F401
                           _name_value, _value, check_size, check_workers, design, design_size,
                           parse_grid, parse_sample)
from .sweep_engine import (FmuRunner, FunctionRunner, RunOutput, SweepResult, _localize,  # noqa: F401
                           _Progress, _fmt, run_case, run_sweep)
from .sweep_metrics import FUNCS, Metric, compute_metrics, parse_metric, walking_columns_present  # noqa: F401
from .sweep_report import headline_metrics, metric_columns, plots, summary_md  # noqa: F401
from .sweep_tables import (STUDY_FILE, TIMING_COLUMNS, _read_done, claim_folder, metric_order,  # noqa: F401
                           table_of, write_table)
