"""The bursting map as a figure (docs/robust.md, "The bursting map"): one cell per communication
step × φ̈ mode × algorithm × adaptation, coloured by the time of the first burst (none: white;
a walk that failed: a cross), read from the map's table rows as ``legsea_tools.burst_map`` writes
them (``burst_map.md``, or the tables copied into docs/robust.md).

    python -m legsea_tools.burst_map_figure docs/robust.md docs/img/burst_map.png
"""
from __future__ import annotations

import math
import re
import sys
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from .burst_map import ADAPTATION, ALGORITHMS, MODES, STEPS_MS

ROW = re.compile(r"^\| (0\.25|0\.5|1|2) \| (\w+) \| ([\w-]+) \| (on|off) \| (YES|no|FAILED[^|]*?) \|([^|]*)\|")


def cells(text: str) -> Dict[Tuple[float, str, str, str], Optional[float]]:
    """(step ms, mode, algorithm, adaptation) -> first burst [s]; math.inf for no burst, nan for a
    failed walk."""
    out = {}
    for line in text.splitlines():
        m = ROW.match(line)
        if m:
            step, mode, alg, ada, burst, first = m.groups()
            out[(float(step), mode, alg, ada)] = (float(first.strip()) if burst == "YES" else
                                                  math.inf if burst == "no" else math.nan)
    return out


def draw(found: Dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    rows = [(m, a) for m in MODES for a in ADAPTATION]
    cols = [(alg, s) for alg in ALGORITHMS for s in STEPS_MS]
    grid = np.full((len(rows), len(cols)), np.nan)
    fig, ax = plt.subplots(figsize=(9, 4))
    for i, (mode, ada) in enumerate(rows):
        for j, (alg, step) in enumerate(cols):
            v = found.get((step, mode, alg, ada))
            if v is None:
                ax.text(j, i, "?", ha="center", va="center")
            elif math.isnan(v):
                ax.text(j, i, "×", ha="center", va="center", fontsize=14)
            elif math.isinf(v):
                ax.text(j, i, "no", ha="center", va="center", fontsize=8)
            else:
                grid[i, j] = v
                ax.text(j, i, f"{v:.1f}", ha="center", va="center", fontsize=8)
    im = ax.imshow(grid, cmap="autumn", vmin=0.0, vmax=25.0, aspect="auto")   # every burst here is before 25 s
    ax.set_xticks(range(len(cols)), [f"{a}\n{s:g} ms" for a, s in cols], fontsize=8)
    ax.set_yticks(range(len(rows)), [f"{m}, adaptation {a}" for m, a in rows], fontsize=8)
    ax.set_title("First burst [s] in 600 s walks (no: none; ×: the walk failed)")
    fig.colorbar(im, ax=ax, label="first burst [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m legsea_tools.burst_map_figure TABLES.md OUT.png", file=sys.stderr)
        return 2
    try:
        found = cells(Path(argv[0]).read_text())
    except OSError as exc:
        print(f"burst_map_figure: error: cannot read {argv[0]!r}: {exc.strerror}", file=sys.stderr)
        return 2
    if not found:
        print(f"burst_map_figure: error: {argv[0]!r} holds no row of the bursting map", file=sys.stderr)
        return 2
    draw(found, argv[1])
    print(f"wrote {argv[1]} ({len(found)} of 48 cells)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
