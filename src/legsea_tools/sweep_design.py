"""The design of a sweep (``cosim sweep``, docs/studies.md): run settings and FMU values from the
command line, grids, distributions and their draws, and the sizing of a design before it runs.

A name with a dot (``plant.D``) is an FMU parameter or input start value; a name without one
is a run setting (:data:`SETTINGS`).
"""
from __future__ import annotations

import math
import os
import re
import statistics
from dataclasses import dataclass
from itertools import product
from typing import Any, Dict, List, Sequence, Tuple

from cosim.errors import ConfigError

SETTINGS = ("start", "stop", "step", "algorithm", "output_interval")


class SweepError(ConfigError):
    """Bad sweep input (a grid, a distribution, a metric, an option); exit 2."""

    def __init__(self, message: str):
        super().__init__([message])


def _value(text: str):
    """A number if it parses as one, else the stripped string."""
    s = text.strip()
    try:
        v = float(s)
    except ValueError:
        return s
    return v


def _name_value(text: str, option: str) -> Tuple[str, str]:
    name, sep, rest = text.partition("=")
    name = name.strip()
    if not sep or not name or not rest.strip():
        raise SweepError(f"{option} {text!r}: expected NAME=VALUES")
    if "." not in name and name not in SETTINGS:
        raise SweepError(f"{option} {text!r}: {name!r} is neither INSTANCE.VARIABLE nor a run "
                         f"setting ({', '.join(SETTINGS)})")
    return name, rest.strip()


def parse_grid(text: str) -> Tuple[str, List[Any]]:
    """``NAME=START:STOP:COUNT[:log]`` (inclusive, evenly or log spaced) or ``NAME=V1,V2,...``."""
    name, spec = _name_value(text, "--grid")
    if ":" in spec and "," not in spec:
        parts = spec.split(":")
        log = len(parts) == 4 and parts[3].strip() == "log"
        if len(parts) not in (3, 4) or (len(parts) == 4 and not log):
            raise SweepError(f"--grid {text!r}: expected START:STOP:COUNT or START:STOP:COUNT:log")
        try:
            a, b = float(parts[0]), float(parts[1])
            n = int(parts[2])
        except ValueError:
            raise SweepError(f"--grid {text!r}: START and STOP must be numbers and COUNT an integer") from None
        if n < 1 or not (math.isfinite(a) and math.isfinite(b)):
            raise SweepError(f"--grid {text!r}: COUNT must be at least 1 and START, STOP finite")
        if log and not (a > 0 and b > 0):
            raise SweepError(f"--grid {text!r}: a log grid needs START and STOP > 0")
        if n == 1:
            return name, [a]
        if log:
            la, lb = math.log(a), math.log(b)
            vals = [math.exp(la + (lb - la) * i / (n - 1)) for i in range(n)]
            vals[0], vals[-1] = a, b
        else:
            vals = [a + (b - a) * i / (n - 1) for i in range(n)]
            vals[-1] = b
        return name, vals
    items = [s for s in (x.strip() for x in spec.split(",")) if s]
    if not items:
        raise SweepError(f"--grid {text!r}: no values")
    vals = [_value(s) for s in items]
    if any(isinstance(v, float) for v in vals) and not all(isinstance(v, float) for v in vals):
        vals = items                                    # mixed: all strings
    if len(set(map(repr, vals))) != len(vals):
        raise SweepError(f"--grid {text!r}: repeated values")
    return name, vals


@dataclass(frozen=True)
class Distribution:
    """A one-dimensional distribution sampled by its inverse CDF from u in (0, 1)."""
    kind: str
    args: Tuple[float, ...]

    KINDS = {"uniform": ("a", "b"), "normal": ("mu", "sd"), "loguniform": ("a", "b"),
             "lognormal": ("mu", "sigma"), "triangular": ("a", "c", "b")}

    def ppf(self, u: float) -> float:
        k, p = self.kind, self.args
        if k == "uniform":
            return p[0] + (p[1] - p[0]) * u
        if k == "normal":
            return statistics.NormalDist(p[0], p[1]).inv_cdf(u)
        if k == "loguniform":
            return math.exp(math.log(p[0]) + (math.log(p[1]) - math.log(p[0])) * u)
        if k == "lognormal":
            return math.exp(statistics.NormalDist(p[0], p[1]).inv_cdf(u))
        a, c, b = p                                     # triangular
        fc = (c - a) / (b - a)
        return a + math.sqrt(u * (b - a) * (c - a)) if u < fc else b - math.sqrt((1 - u) * (b - a) * (b - c))

    def __str__(self) -> str:
        return f"{self.kind}({', '.join(repr(a) for a in self.args)})"


def parse_sample(text: str) -> Tuple[str, Distribution]:
    """``NAME=normal(MU,SD)`` | ``uniform(A,B)`` | ``loguniform(A,B)`` | ``lognormal(MU,SIGMA)``
    | ``triangular(A,MODE,B)``."""
    name, spec = _name_value(text, "--sample")
    m = re.fullmatch(r"\s*([a-z]+)\s*\((.*)\)\s*", spec)
    kinds = ", ".join(f"{k}({','.join(v)})" for k, v in Distribution.KINDS.items())
    if not m or m.group(1) not in Distribution.KINDS:
        raise SweepError(f"--sample {text!r}: expected one of {kinds}")
    kind = m.group(1)
    try:
        args = tuple(float(x) for x in m.group(2).split(","))
    except ValueError:
        raise SweepError(f"--sample {text!r}: the arguments must be numbers") from None
    want = Distribution.KINDS[kind]
    if len(args) != len(want) or not all(math.isfinite(a) for a in args):
        raise SweepError(f"--sample {text!r}: {kind} takes {len(want)} finite numbers ({', '.join(want)})")
    if kind in ("uniform", "loguniform") and not args[1] > args[0]:
        raise SweepError(f"--sample {text!r}: needs B > A")
    if kind == "loguniform" and not args[0] > 0:
        raise SweepError(f"--sample {text!r}: loguniform needs A > 0")
    if kind in ("normal", "lognormal") and not args[1] > 0:
        raise SweepError(f"--sample {text!r}: the standard deviation must be positive")
    if kind == "triangular" and not (args[0] <= args[1] <= args[2] and args[2] > args[0]):
        raise SweepError(f"--sample {text!r}: needs A <= MODE <= B and B > A")
    return name, Distribution(kind, args)


def design(grids: Sequence[Tuple[str, List[Any]]] = (), samples: Sequence[Tuple[str, Distribution]] = (),
           n: int = 0, seed: int = 0, method: str = "random") -> List[Dict[str, Any]]:
    """The cases' swept values: product of the grids x (n draws if any samples).

    Draws: one uniform matrix U (n x len(samples)) from numpy's PCG64(seed),
    plain (``random``) or stratified per column (``lhs``: one draw in each of n
    equal strata, strata permuted independently per column), mapped through each
    distribution's inverse CDF. The same n draws are used at every grid point.
    """
    import numpy as np
    check_size(grids, samples, n)                   # before the draws are allocated
    names = [g[0] for g in grids] + [s[0] for s in samples]
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:
        raise SweepError(f"{', '.join(dup)} given more than once (in --grid/--sample)")
    if method not in ("random", "lhs"):
        raise SweepError(f"--design must be 'random' or 'lhs', got {method!r}")
    draws: List[Dict[str, Any]] = [{}]
    if samples:
        if n < 1:
            raise SweepError(f"--samples must be at least 1 with --sample, got {n}")
        rng = np.random.Generator(np.random.PCG64(seed))
        d = len(samples)
        if method == "random":
            u = rng.random((n, d))
        else:
            u = np.empty((n, d))
            for j in range(d):
                u[:, j] = (rng.permutation(n) + rng.random(n)) / n
        u = np.clip(u, 1e-12, 1.0 - 1e-12)          # inv_cdf needs the open interval
        draws = [{name: float(dist.ppf(float(u[i, j]))) for j, (name, dist) in enumerate(samples)}
                 for i in range(n)]
    elif n:
        raise SweepError("--samples needs at least one --sample")
    out = []
    for combo in product(*[vals for _, vals in grids]):
        point = dict(zip([g[0] for g in grids], combo))
        for dr in draws:
            out.append({**point, **dr})
    return out


# ----------------------------------------------------------------------------- sizing

# A design is a list in memory and each case a task and a row: past these, refuse before anything
# is drawn, started or written (as `cosim run` refuses a run over its row budget).
MAX_RUNS = 100_000            # cases in one sweep (--max-runs; 0 = no limit)
WORKERS_PER_CORE = 4          # local worker processes per core at most (each a process with its FMUs)


def design_size(grids: Sequence[Tuple[str, List[Any]]] = (), samples: Sequence[Tuple[str, Any]] = (),
                n: int = 0) -> int:
    """The number of cases :func:`design` makes: the product of the grids' lengths, times ``n``
    draws if there are samples (an exact integer: no list is made)."""
    total = 1
    for _, vals in grids:
        total *= len(vals)
    return total * (max(int(n), 0) if samples else 1)


def check_size(grids: Sequence[Tuple[str, List[Any]]] = (), samples: Sequence[Tuple[str, Any]] = (),
               n: int = 0, max_runs: int = MAX_RUNS) -> int:
    """The design's size, or a SweepError naming its factors when it is over ``max_runs``."""
    total = design_size(grids, samples, n)
    if max_runs and total > max_runs:
        factors = [f"{name}[{len(vals)}]" for name, vals in grids] + ([f"{n} draws"] if samples else [])
        raise SweepError(f"the design has {total:,} runs ({' x '.join(factors)}), more than the limit of "
                         f"{max_runs:,}; use fewer grid points or --samples, or raise --max-runs (0 = no limit)")
    return total


def check_workers(workers, cores=None, log=None) -> None:
    """Local worker processes: at least 1, at most :data:`WORKERS_PER_CORE` per core (refused
    with the numbers); more than the cores is allowed with a warning (runs queue for the CPU)."""
    if workers is None:
        return
    cores = cores or os.cpu_count() or 1
    if workers < 1:
        raise SweepError(f"--workers must be at least 1, got {workers}")
    if workers > WORKERS_PER_CORE * cores:
        raise SweepError(f"--workers {workers}: more than {WORKERS_PER_CORE} worker processes per core "
                         f"({cores} cores here: at most {WORKERS_PER_CORE * cores}); for more, start a "
                         "cluster and pass --scheduler")
    if workers > cores and log is not None:
        log(f"sweep: warning: --workers {workers} exceeds the {cores} cores here: the runs share the CPU "
            "(each is slower; the total is not faster)")
