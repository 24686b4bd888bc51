"""A sweep's figures (metric vs parameter, heat maps, histograms, a scatter matrix) and its
``summary.md``."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any, List, Mapping, Optional, Sequence

from cosim.util import require

from .sweep_design import SETTINGS
from .sweep_engine import _fmt
from .sweep_tables import TIMING_COLUMNS


def headline_metrics(df, limit: int = 4) -> List[str]:
    prefer = ("max_abs_e1_after", "peak_abs_tau_sea", "max_abs_tau_sea_after", "rms_e1_after",
              "max_abs_x1_minus_r_after")
    cols = [c for c in metric_columns(df)]
    picked = [c for c in prefer if c in cols]
    picked += [c for c in cols if c not in picked and ":" in c]
    return picked[:limit] if picked else cols[:limit]


def metric_columns(df) -> List[str]:
    skip = {"index", "key", "status", "message", "steps", "t_last", "seed", *TIMING_COLUMNS}
    import pandas as pd
    return [c for c in df.columns if c not in skip and (":" in c or ("." not in c and c not in SETTINGS))
            and pd.api.types.is_float_dtype(df[c]) and c not in ("all_finite", "transient_s", "t_end")]


def plots(df, out: Path, grid_names: Sequence[str], sample_names: Sequence[str],
          metrics: Optional[Sequence[str]] = None, prefix: str = "") -> List[Path]:
    """Metric vs parameter (grids), heat map (two grid parameters), histograms and a
    scatter matrix (samples). Returns the PNGs written."""
    matplotlib = require("matplotlib", "a sweep's figures (or --no-plots)")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd
    out.mkdir(parents=True, exist_ok=True)
    ok = df[df["status"] == "ok"]
    mets = list(metrics or headline_metrics(df))
    paths: List[Path] = []
    numeric_grid = [g for g in grid_names if pd.api.types.is_numeric_dtype(df[g])]

    def save(fig, name):
        p = out / f"{prefix}{name}.png"
        fig.tight_layout()
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)

    if grid_names and not sample_names and len(ok):
        _grid_figures(df, ok, mets, grid_names, numeric_grid, save)
    if sample_names and len(ok):
        _sample_figures(df, ok, mets, sample_names, save)
    return paths


def _grid_figures(df, ok, mets, grid_names, numeric_grid, save) -> None:
    """Each metric against the first numeric grid parameter (a line per value of the others);
    a heat map per metric when there are two grid parameters."""
    import matplotlib.pyplot as plt
    import numpy as np
    x = numeric_grid[0] if numeric_grid else grid_names[0]
    others = [g for g in grid_names if g != x]
    for m in mets:
        fig, ax = plt.subplots(figsize=(7, 4))
        groups = ok.groupby(others) if others else [((), ok)]
        for label, g in groups:
            g = g.sort_values(x)
            lab = ", ".join(f"{o}={_fmt(v)}" for o, v in zip(others, label if isinstance(label, tuple)
                                                             else (label,))) if others else None
            ax.plot(g[x].to_numpy() if x in numeric_grid else g[x].astype(str), g[m], "o-", ms=3, label=lab)
        failed = df[df["status"] != "ok"]
        if len(failed) and x in numeric_grid:
            ax.plot(failed[x], np.full(len(failed), np.nanmax(ok[m]) if len(ok) else 0), "rx",
                    label="failed")
        ax.set(xlabel=x, ylabel=m, title=f"{m} vs {x}")
        if x in numeric_grid and len(ok) and (ok[x] > 0).all() and ok[x].max() / max(ok[x].min(), 1e-300) > 50:
            ax.set_xscale("log")
        ax.grid(alpha=0.3)
        if others and len(ax.get_lines()) <= 12:
            ax.legend(fontsize=7)
        save(fig, f"{_slug(m)}_vs_{_slug(x)}")
    if len(grid_names) == 2:
        a, b = grid_names
        for m in mets:
            pv = df.assign(v=np.where(df["status"] == "ok", df[m], np.nan)).pivot_table(
                index=b, columns=a, values="v", aggfunc="mean", dropna=False)
            fig, ax = plt.subplots(figsize=(7, 4.5))
            im = ax.imshow(pv.to_numpy(dtype=float), origin="lower", aspect="auto", cmap="viridis")
            ax.set_xticks(range(len(pv.columns)), [_fmt(v) for v in pv.columns], rotation=45, fontsize=7)
            ax.set_yticks(range(len(pv.index)), [_fmt(v) for v in pv.index], fontsize=7)
            ax.set(xlabel=a, ylabel=b, title=f"{m} (blank: failed)")
            fig.colorbar(im, ax=ax)
            save(fig, f"heatmap_{_slug(m)}")


def _sample_figures(df, ok, mets, sample_names, save) -> None:
    """A histogram per metric and a scatter matrix of the sampled parameters and metrics."""
    import matplotlib.pyplot as plt
    import numpy as np
    import pandas as pd
    for m in mets:
        v = ok[m].to_numpy(dtype=float)
        v = v[np.isfinite(v)]
        if not v.size:
            continue
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.hist(v, bins=min(40, max(5, int(np.sqrt(v.size)))), color="C0", alpha=0.8)
        ax.axvline(np.median(v), color="k", ls="--", lw=1, label=f"median {np.median(v):.4g}")
        ax.set(xlabel=m, ylabel="runs", title=f"{m}: {v.size} ok runs of {len(df)}")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        save(fig, f"hist_{_slug(m)}")
    cols = [s for s in sample_names if pd.api.types.is_numeric_dtype(df[s])] + mets[:2]
    if len(cols) >= 2:
        from pandas.plotting import scatter_matrix
        axes = scatter_matrix(ok[cols].astype(float), figsize=(2 + 1.6 * len(cols),) * 2, s=6,
                              alpha=0.5, diagonal="hist")
        for a in np.ravel(axes):
            a.xaxis.label.set_size(7)
            a.yaxis.label.set_size(7)
            a.tick_params(labelsize=6)
        fig = np.ravel(axes)[0].figure
        fig.suptitle("Monte Carlo: sampled parameters and metrics (ok runs)")
        save(fig, "scatter_matrix")


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", s).strip("_")


def summary_md(df, title: str, info: Mapping[str, Any], grid_names: Sequence[str],
               sample_names: Sequence[str], pngs: Sequence[Path] = (), metrics: Optional[Sequence[str]] = None) -> str:
    import numpy as np
    ok = df[df["status"] == "ok"]
    n, nf = len(df), int((df["status"] != "ok").sum())
    mets = list(metrics or headline_metrics(df))
    lines = [f"# {title}", ""]
    for k, v in info.items():
        lines.append(f"- {k}: {v}")
    lines += [f"- runs: {n}, ok: {n - nf}, failed: {nf} ({100.0 * nf / max(1, n):.1f} %)", ""]
    if len(ok) and mets:
        lines += ["| metric | min | 5 % | median | 95 % | max |", "|---|---|---|---|---|---|"]
        for m in mets:
            v = ok[m].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            if v.size:
                q = np.percentile(v, [5, 50, 95])
                lines.append(f"| {m} | {v.min():.4g} | {q[0]:.4g} | {q[1]:.4g} | {q[2]:.4g} | {v.max():.4g} |")
        lines.append("")
    if grid_names and not sample_names and n <= 200:
        lines += ["| " + " | ".join(list(grid_names) + ["status"] + mets) + " |",
                  "|" + "---|" * (len(grid_names) + 1 + len(mets))]
        for _, r in df.iterrows():
            lines.append("| " + " | ".join([_fmt(r[g]) for g in grid_names] + [r["status"]] +
                                           [f"{r[m]:.4g}" if r["status"] == "ok" else "–" for m in mets]) + " |")
        lines.append("")
    if nf:
        lines.append("Failed runs (first 10):")
        lines.append("")
        for _, r in df[df["status"] != "ok"].head(10).iterrows():
            ps = ", ".join(f"{g}={_fmt(r[g])}" for g in list(grid_names) + list(sample_names))
            lines.append(f"- #{r['index']} {ps}: {r['message']}")
        lines.append("")
    for p in pngs:
        lines.append(f"![{p.stem}]({p.name})")
    return "\n".join(lines) + "\n"
