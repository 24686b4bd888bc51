"""The Dask cluster a sweep runs on: a LocalCluster of single-threaded worker processes (one
per core by default; every FMI call of a pythonfmu FMU takes the GIL, so threads would only
queue), or an existing scheduler (``--scheduler``). A worker that dies while running a case is
replaced by its nanny and the case retried once (the scheduler's ``allowed-failures`` is 1).
"""
from __future__ import annotations

import os
import shutil
import tempfile
from typing import Optional

from cosim.util import require

from .sweep_design import SweepError, check_workers


class Cluster:
    """A Dask client: a LocalCluster of single-threaded worker processes, or an existing scheduler."""

    def __init__(self, workers: Optional[int] = None, scheduler: Optional[str] = None, log=None):
        import logging
        dask = require("dask", "cosim sweep (a Dask cluster)")
        distributed = require("distributed", "cosim sweep (a Dask cluster)")
        Client, LocalCluster = distributed.Client, distributed.LocalCluster
        self.cluster = None
        self.scratch = None
        self.log = log or (lambda m: None)
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise SweepError(f"--scheduler {scheduler!r}: cannot connect: {exc}") from None
            # retry a case once when its worker dies, then KilledWorker (recorded as failed)
            self.client.run_on_scheduler(_set_allowed_failures, 1)
        else:
            check_workers(workers, log=self.log)
            n = workers or os.cpu_count() or 1
            # Dask's scratch space (the scheduler's and every worker's dask-scratch-space/) in
            # a folder of this cluster's own in the temp folder, removed by close()
            self.scratch = tempfile.mkdtemp(prefix="cosim-dask-")
            try:
                with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                                      "temporary-directory": self.scratch}):
                    # every server on the loopback only; the HTTP servers on free ports
                    self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                                worker_dashboard_address="127.0.0.1:0",
                                                local_directory=self.scratch, silence_logs=logging.ERROR)
                self.client = Client(self.cluster)
            except BaseException:
                self.close()
                raise
        self.client.wait_for_workers(1, timeout=60)

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def close(self) -> None:
        try:
            client = getattr(self, "client", None)
            if client is not None:
                client.close()
        finally:
            try:
                if self.cluster is not None:
                    self.cluster.close()
            finally:
                if self.scratch is not None:
                    shutil.rmtree(self.scratch, ignore_errors=True)
                    self.scratch = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _set_allowed_failures(n: int, dask_scheduler=None) -> int:
    dask_scheduler.allowed_failures = n
    return n


def quiet_dask_teardown() -> None:
    """Silence Dask's and tornado's loggers below CRITICAL for the rest of the process: after an
    interrupt the cluster closes with runs in flight, and their IO loops log each broken
    connection with a traceback (seen here once in two SIGHUPs)."""
    import logging
    # Dask's logging config gives child loggers levels of their own (tornado.application: error),
    # so each existing one is set, not only the parents
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in ("distributed", "tornado", "asyncio")]
    for name in ["distributed", "tornado", "asyncio", "tornado.application", *names]:
        logging.getLogger(name).setLevel(logging.CRITICAL)
