"""MRAC against PID in a set of scenarios (``cosim study``): tables and overlay plots.

``cosim study`` compares three controllers (COMPARISON): the paper's MRAC back-stepping, the same
back-stepping without adaptation at the ideal gains theta* (``bs``: adaptation_scale = 0, Kx0, Kr0,
Theta0 = legsea_core.controller.ideal_gains of the nominal model) and the cascade PID.
Each scenario runs them through the FMUs in the master (1 ms, 10 s):

- ``nominal``: the plant is the controllers' nominal model;
- ``mismatch``: the plant's damping D x2 and mass m x1.2, the controllers keep
  their nominal values;
- ``step``: a disturbance torque step of 0.3 N.m at t = 5 s;
- ``periodic``: a disturbance torque 0.2 sin(2 pi 2 t) N.m.

Metrics after the transient (2 s): max and RMS |x1 - r| and |x1 - xm1|, peak
|tau_SEA| over the run, and the control effort RMS U_eq. Output: study.csv,
study.md, one overlay PNG per scenario, and the .ssd files that were run.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Dict, List

import numpy as np

from . import ROOT

SCENARIOS = {
    "nominal": dict(),
    "mismatch": dict(parameters={"plant": {"D": 1.0, "m": 2.4}}),
    "step": dict(disturbance={"step_height": 0.3, "step_time": 5.0}),
    "periodic": dict(disturbance={"amplitude": 0.2, "frequency": 2.0}),
}
CONTROLLERS = ("mrac", "pid")
# what `cosim study` compares: the paper's MRAC, the same back-stepping without adaptation at the ideal
# gains (legsea_core.controller.ideal_gains, of the controller's nominal model), and the PID
COMPARISON = ("mrac", "bs", "pid")
NAMES = {"mrac": "MRAC", "bs": "BS", "pid": "PID"}
COLORS = {"mrac": "C0", "bs": "C2", "pid": "C3"}


def controller_kwargs(ctl: str, parameters=None) -> Dict[str, object]:
    """walking_ssd keyword arguments of a compared controller: ``bs`` is the MRAC FMU with
    adaptation_scale = 0 and its gains fixed at theta* of the nominal model (Table I)."""
    params = {k: dict(v) for k, v in (parameters or {}).items()}
    if ctl != "bs":
        return {"controller": ctl, "parameters": params}
    from legsea_core.controller import ideal_gains
    from legsea_core.params import ControllerParams
    p = ControllerParams()
    th = ideal_gains(p.nominal.derived(), p.Am, p.Bm)
    params.setdefault("controller", {}).update(
        {"adaptation_scale": 0.0, "Kx0_1": th[0], "Kx0_2": th[1], "Kr0": th[2], "Theta0_1": th[3], "Theta0_2": th[4]})
    return {"controller": "mrac", "parameters": params}


def metrics(df, transient: float = 2.0) -> Dict[str, float]:
    t = df["time"].to_numpy()
    a = t >= t[0] + transient
    x1 = df["plant.phi"].to_numpy()
    er = (x1 - df["reference.r"].to_numpy())[a]
    em = (x1 - df["controller.xm1"].to_numpy())[a]
    u = df["controller.U_eq"].to_numpy()[a]
    rms = lambda v: float(np.sqrt(np.mean(v * v)))
    return {"max_abs_x1_minus_r": float(np.max(np.abs(er))), "rms_x1_minus_r": rms(er),
            "max_abs_x1_minus_xm1": float(np.max(np.abs(em))), "rms_x1_minus_xm1": rms(em),
            "peak_abs_tau_sea": float(np.max(np.abs(df["plant.tau_sea"].to_numpy()))),
            "rms_U_eq": rms(u)}


COLUMNS = ("max_abs_x1_minus_r", "rms_x1_minus_r", "max_abs_x1_minus_xm1", "rms_x1_minus_xm1",
           "peak_abs_tau_sea", "rms_U_eq")
HEADERS = ("max \\|x1−r\\| [rad]", "RMS \\|x1−r\\| [rad]", "max \\|x1−xm1\\| [rad]", "RMS \\|x1−xm1\\| [rad]",
           "peak \\|τ_SEA\\| [N·m]", "RMS U_eq [m/s²]")


# the metrics above as the sweep engine's generic metrics (same formulas, t >= 2 s)
SPECS = {"max_abs_x1_minus_r": "max_abs:plant.phi-reference.r@2:", "rms_x1_minus_r": "rms:plant.phi-reference.r@2:",
         "max_abs_x1_minus_xm1": "max_abs:plant.phi-controller.xm1@2:",
         "rms_x1_minus_xm1": "rms:plant.phi-controller.xm1@2:", "peak_abs_tau_sea": "max_abs:plant.tau_sea",
         "rms_U_eq": "rms:controller.U_eq@2:"}


def run(out: str = "results/study", stop: float = 10.0, step: float = 1e-3, log=print,
        workers=None, scheduler=None, cluster=None, controllers=CONTROLLERS) -> List[Dict[str, object]]:
    """The runs (scenarios × ``controllers``) as one sweep on the engine (Dask; resumed from ``out``),
    their series kept for the plots."""
    import pandas as pd
    from cosim import load_system
    from .scenario import ensure_fmus
    from .ssd import walking_ssd
    from .sweep import FmuRunner, build_cases, run_sweep
    ensure_fmus(log=log)
    out_dir = Path(out)
    (out_dir / "ssd").mkdir(parents=True, exist_ok=True)
    specs, cases = {}, []
    metrics = list(SPECS.values())
    for scen, kw in SCENARIOS.items():
        for ctl in controllers:
            path = out_dir / "ssd" / f"{scen}_{ctl}.ssd"
            other = {k: v for k, v in kw.items() if k != "parameters"}
            path.write_text(walking_ssd(fmu_dir=str(ROOT / "fmus"), stop=stop, step=step, name=f"{scen}_{ctl}",
                                        **controller_kwargs(ctl, kw.get("parameters")), **other))
            name = f"{scen}_{ctl}"
            specs[name] = load_system(str(path))
            cases += build_cases(specs[name], [{}], {}, {"stop": stop, "step": step}, metrics, 2.0, series=True,
                                 system=name, start_index=len(cases))
    res = run_sweep(cases, FmuRunner(specs), metrics=metrics, out=out_dir / "runs", workers=workers,
                    scheduler=scheduler, cluster=cluster, series=True, progress=False,
                    info={"study": "cosim study", "stop": stop, "step": step})
    rows, runs = [], {}
    for c, (_, t) in zip(cases, res.table.iterrows()):
        scen, ctl = c.system.rsplit("_", 1)
        row: Dict[str, object] = {"scenario": scen, "controller": ctl, "status": t["status"]}
        if t["status"] == "ok":
            row.update({k: float(t[v]) for k, v in SPECS.items()})
            runs[(scen, ctl)] = pd.read_parquet(out_dir / "runs" / "series" / f"{c.key}.parquet")
        else:
            row["message"] = t["message"]
        rows.append(row)
        log(f"  {scen:<9} {ctl:<5} {t['status']}" + ("" if t["status"] == "ok" else f": {t['message']}"))
    _write_tables(rows, out_dir)
    _plots(runs, out_dir, controllers)
    return rows


def _write_tables(rows, out_dir: Path) -> None:
    import pandas as pd
    pd.DataFrame(rows).to_csv(out_dir / "study.csv", index=False)
    lines = ["| scenario | controller | " + " | ".join(HEADERS) + " |",
             "|---|---|" + "---|" * len(HEADERS)]
    for r in rows:
        cells = [f"{r[c]:.4g}" if c in r else "failed" for c in COLUMNS]
        lines.append(f"| {r['scenario']} | {NAMES[r['controller']]} | " + " | ".join(cells) + " |")
    (out_dir / "study.md").write_text("\n".join(lines) + "\n")


def _plots(runs, out_dir: Path, controllers=CONTROLLERS) -> None:
    """Per scenario: angle, model-following error, SEA torque and control effort of both
    controllers; the disturbance's start marked; legends outside the curves."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .analysis import label, qlabel
    for scen in SCENARIOS:
        if not all((scen, c) in runs for c in controllers):
            continue
        fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
        a1, a2, a3, a4 = axes
        ref = runs[(scen, "mrac")]
        t = ref["time"].to_numpy()
        a1.plot(t, ref["reference.r"], "k--", lw=1, label="desired $r$")
        a1.plot(t, ref["controller.xm1"], color="0.5", lw=1, label="reference model $x_{m1}$")
        for ctl in controllers:
            df, color, name = runs[(scen, ctl)], COLORS[ctl], NAMES[ctl]
            a1.plot(t, df["plant.phi"], color=color, lw=1.2, label=f"$x_1$ {name}")
            a2.plot(t, df["plant.phi"] - df["controller.xm1"], color=color, lw=1, label=name)
            a3.plot(t, df["plant.tau_sea"], color=color, lw=1, label=name)
            a4.plot(t, df["controller.U_eq"], color=color, lw=1, label=name)
        dist = SCENARIOS[scen].get("disturbance") or {}
        what = ""
        if dist.get("step_height"):
            ts = float(dist.get("step_time", 0.0))
            what = f"disturbance: step of {dist['step_height']:g} N.m at t = {ts:g} s"
            for a in axes:
                a.axvline(ts, color="k", lw=0.8, ls=":", label="disturbance step" if a is a1 else None)
        elif dist.get("amplitude"):
            what = (f"disturbance: {dist['amplitude']:g} sin(2π·{dist.get('frequency', 1.0):g} t) N.m "
                    "from t = 0")
        elif SCENARIOS[scen].get("parameters"):
            what = "plant: " + ", ".join(f"{k} = {v:g}" for k, v in SCENARIOS[scen]["parameters"]["plant"].items())
        a1.set(ylabel=label("plant.phi", "hip angle"),
               title=f"scenario {scen}: " + " vs ".join(NAMES[c] for c in controllers)
               + " (BS: back-stepping, ideal gains, no adaptation)" * ("bs" in controllers) + (f"\n{what}" if what else ""))
        a2.set(ylabel=label("controller.e1", "error $x_1 - x_{m1}$"))
        a2.set_ylim(-0.1, 0.1)
        a3.set(ylabel=qlabel("plant.tau_sea"))
        a4.set(xlabel="time $t$ [s]", ylabel=qlabel("controller.U_eq"))
        for a in axes:
            a.grid(alpha=0.3)
            a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)
        fig.align_ylabels(axes)
        fig.tight_layout()
        fig.savefig(out_dir / f"{scen}.png", dpi=100)
        plt.close(fig)


def main(out: str = "results/study", stop: float = 10.0, workers=None, scheduler=None) -> int:
    rows = run(out, stop, workers=workers, scheduler=scheduler, controllers=COMPARISON)
    print((Path(out) / "study.md").read_text())
    print(f"wrote {os.path.join(out, 'study.csv')}, {os.path.join(out, 'study.md')} and "
          f"{', '.join(s + '.png' for s in SCENARIOS)}")
    # a failed BS run is a finding (the fixed gains do not survive a mismatched plant), not a failed study
    for r in rows:
        if r["status"] != "ok" and r["controller"] == "bs":
            print(f"note: {NAMES['bs']} (back-stepping, ideal gains, no adaptation) failed in scenario "
                  f"{r['scenario']}: {r.get('message', '')}")
    return 0 if all(r["status"] == "ok" for r in rows if r["controller"] != "bs") else 1
