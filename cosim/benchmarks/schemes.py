"""The coupling schemes on the benchmarks: the table of docs/cosim.md (scheme × H × error ×
FMU calls), measured through the master (``make coupling-table`` rewrites it).

``python -m cosim.benchmarks.schemes`` prints it; ``--docs FILE`` replaces the part of FILE
between the ``<!-- coupling-table -->`` and ``<!-- /coupling-table -->`` markers."""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
from typing import List, Mapping, Optional, Sequence, Tuple

from .systems import energy_drift, observed_orders, run

H = 0.0125
# (benchmark, label, algorithm, options, steps, extra run keywords)
ROWS: Sequence[Tuple[str, str, str, Mapping[str, object], Sequence[float], Mapping[str, object]]] = (
    ("dualmass", "Jacobi (as libcosim, FMPy)", "jacobi", {}, (H, H / 2, H / 4), {}),
    ("dualmass", "Jacobi, refresh", "jacobi", {"refresh": True}, (H, H / 2, H / 4), {}),
    ("dualmass", "Jacobi, refresh, order 1", "jacobi", {"refresh": True, "order": 1}, (H, H / 2, H / 4), {}),
    ("dualmass", "Jacobi, refresh, order 2", "jacobi", {"refresh": True, "order": 2}, (H, H / 2, H / 4), {}),
    ("dualmass", "Jacobi, refresh, order 1, Hermite", "jacobi", {"refresh": True, "order": 1, "hermite": True},
     (H, H / 2, H / 4), {}),
    ("dualmass", "Jacobi, refresh, order 2, Hermite", "jacobi", {"refresh": True, "order": 2, "hermite": True},
     (H, H / 2, H / 4), {}),
    ("dualmass", "Gauss-Seidel", "gauss-seidel", {}, (H, H / 2, H / 4), {}),
    ("dualmass", "implicit, fixed-point, order 2", "implicit", {"method": "fixed-point", "order": 2}, (H,), {}),
    ("dualmass", "implicit, Newton, order 2", "implicit", {"method": "newton", "order": 2}, (H,), {}),
    ("dualmass", "Jacobi, refresh, order 1, 30 s", "jacobi", {"refresh": True, "order": 1}, (0.3, 0.5), {"stop": 30.0}),
    ("dualmass", "implicit, Newton, order 1, 30 s", "implicit", {"method": "newton", "order": 1}, (0.3, 0.5), {"stop": 30.0}),
    ("dualmass", "implicit, Newton, order 2, 30 s", "implicit", {"method": "newton", "order": 2}, (0.3, 0.5), {"stop": 30.0}),
    ("loop", "Jacobi", "jacobi", {}, (0.01,), {}),
    ("loop", "implicit, Newton", "implicit", {"method": "newton"}, (0.01,), {}),
    ("loop", "implicit, fixed-point", "implicit", {"method": "fixed-point"}, (0.01,), {}),
    ("linloop", "implicit, Newton (a0 = 2)", "implicit", {"method": "newton", "tol": 1e-14}, (0.1,),
     {"params": {"a": {"a0": 2.0}}}),
    ("quartercar", "Jacobi, refresh, order 1", "jacobi", {"refresh": True, "order": 1}, (5e-3, 2.5e-3), {}),
    ("quartercar", "adaptive (order 2, rtol 3e-3)", "adaptive", {"order": 2, "rtol": 3e-3, "atol": 3e-5}, (5e-3,), {}),
    ("springs", "Gauss-Seidel", "gauss-seidel", {}, (0.01,), {}),
    ("springs", "Jacobi", "jacobi", {}, (0.01,), {}),
    ("discard", "adaptive (order 1)", "adaptive", {"order": 1, "rtol": 1e-4}, (0.0125,), {}),
)


def _fmt(x: float) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.3g}"


def table(folder: Optional[str] = None) -> List[str]:
    """The markdown table, one row per (benchmark, scheme, H)."""
    if folder is None:                 # the FMUs and systems of this table only: removed after
        with tempfile.TemporaryDirectory(prefix="cosim_schemes_") as tmp:
            return table(tmp)
    lines = ["| benchmark | scheme | H [s] | error (all) | error (positions) | doStep calls | notes |",
             "|---|---|---|---|---|---|---|"]
    for name, label, alg, opts, steps, kw in ROWS:
        errs, rows = [], []
        for h in steps:
            r = run(name, alg, h, options=opts or None, folder=folder, **kw)
            errs.append(r.error_positions if math.isfinite(r.error_positions) else r.error)
            note = ""
            if r.status != "ok":
                note = r.message.split(" (iteration")[0][:110]
            elif name == "springs":
                note = f"energy drift {energy_drift(r):.2g} J"
            rows.append([name, label, f"{h:g}", _fmt(r.error if r.status == "ok" else None),
                         _fmt(r.error_positions if r.status == "ok" else None), str(r.do_steps), note])
        if len(steps) > 1 and all(math.isfinite(e) and e > 0 for e in errs) and kw.get("stop") is None:
            rows[-1][-1] = "observed orders " + ", ".join(f"{p:.3f}" for p in observed_orders(list(steps), errs))
        lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.benchmarks.schemes", description=__doc__)
    ap.add_argument("--docs", help="the markdown file whose marked part is replaced")
    a = ap.parse_args(argv)
    lines = table()
    if not a.docs:
        print("\n".join(lines))
        return 0
    begin, end = "<!-- coupling-table -->", "<!-- /coupling-table -->"
    with open(a.docs, encoding="utf-8") as f:
        text = f.read()
    if begin not in text or end not in text:
        print(f"{a.docs}: no {begin} ... {end} markers", file=sys.stderr)
        return 2
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    with open(a.docs, "w", encoding="utf-8") as f:
        f.write(head + begin + "\n" + "\n".join(lines) + "\n" + end + tail)
    print(f"wrote {len(lines) - 2} rows into {a.docs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
