"""Runs of the ME group that the tests check and docs/modelexchange.md measures:
``python -m cosim.me_bench`` prints, per case, wall time, CVODE steps/RHS evaluations and the
error against the reference (FMI Reference FMUs, dcmotorMETest, the coupled analytic pair)."""
from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .master import cell
from .modelexchange import MEGroup

def _shared() -> Path:
    """../shared beside the checkout (the nearest ancestor holding ``shared/``: a worktree
    sits deeper than the main checkout)."""
    for d in Path(__file__).resolve().parents:
        if (d / "shared" / "reference-fmus").is_dir():
            return d / "shared"
    return Path(__file__).resolve().parents[1].parent / "shared"


SHARED = _shared()
REF = Path(os.environ.get("COSIM_REFERENCE_FMUS", SHARED / "reference-fmus")).resolve()
THIRD = Path(os.environ.get("COSIM_THIRD_PARTY", SHARED / "third-party")).resolve()
C_SOURCES = Path(__file__).resolve().parents[1] / "tests" / "data" / "me_fmus"


def load(fmu: str, folder: str):
    """(model description read with validate=False, unzip dir) of ``fmu`` extracted into
    ``folder``."""
    from fmpy import extract, read_model_description
    md = read_model_description(fmu, validate=False)
    return md, extract(fmu, unzipdir=folder)


def run_grid(group: MEGroup, grid: Sequence[float], record: Dict[str, Sequence[str]]):
    """Step ``group`` over the communication points ``grid`` (grid[0] is where it stands);
    rows of ``record`` ({member: [variables]}) at every point reached."""
    def row(t):
        return [t] + [group.get(m, v) for m, vs in record.items() for v in vs]
    rows = [row(grid[0])]
    t = grid[0]
    for tn in grid[1:]:
        t = group.do_step(t, tn - t)
        if group.ended_by:
            rows.append(row(t))
            break
        t = tn                       # the grid's own value, not an accumulated sum
        rows.append(row(t))
    return rows


def write_csv(path: str, names: List[str], rows) -> str:
    with open(path, "w", newline="") as f:
        f.write(",".join(f'"{n}"' for n in ["time"] + names) + "\n")
        for r in rows:
            f.write(",".join(cell(tuple(v) if isinstance(v, list) else v) for v in r) + "\n")
    return path


# -- the Reference FMUs ---------------------------------------------------------------------
def reference_case(version: str, model: str, folder: str, rtol: Optional[float] = None):
    """``model``'s ME interface alone on its published output grid (start and stop from that
    grid). Returns (group stats + wall, csv path, output names, group's events)."""
    fmu = REF / version / f"{model}.fmu"
    md, unzip = load(str(fmu), os.path.join(folder, f"{version}_{model}"))
    with open(REF / f"{model}_out.csv") as f:
        grid = [float(r["time"]) for r in csv.DictReader(f)]
    outs = [v.name for v in md.modelVariables if v.causality == "output"
            and v.type not in ("Clock",)]
    g = MEGroup([(model, md, unzip)], rtol=rtol)
    t0 = time.perf_counter()
    g.instantiate()
    g.initialize(grid[0], grid[-1])
    rows = run_grid(g, grid, {model: outs})
    wall = time.perf_counter() - t0
    st = g.stats()
    st.update(wall=wall, ended_by=g.ended_by, rtol=g.rtol, events=list(g.events))
    g.terminate()
    g.free()
    path = write_csv(os.path.join(folder, f"{version}_{model}.csv"), outs, rows)
    return st, path, outs


# -- dcmotorMETest --------------------------------------------------------------------------
DCMOTOR_MEMBERS = ("edrive_mass", "emachine_model", "stimuli_model")


def dcmotor_case(folder: str, rtol: float = 1e-4, step: float = 1e-3):
    """The three Dymola FMUs of ../dcmotor/dcmotor.ssp as ME in one group, no connections
    (as OMSimulator's script dcmotorMETest/omsimulator.py: rtol 1e-4, stop 10 s), recorded
    every ``step`` under OMSimulator's column names (``default.<fmu>.<variable>``)."""
    ssp = THIRD / "dcmotor" / "dcmotor.ssp"
    with zipfile.ZipFile(ssp) as z:
        z.extractall(os.path.join(folder, "ssp"))
    with open(THIRD / "dcmotorMETest" / "omsimulator_result.csv") as f:
        header = next(csv.reader(f))[1:]
    members, record = [], {}
    for name in DCMOTOR_MEMBERS:
        md, unzip = load(os.path.join(folder, "ssp", "resources", f"{name}.fmu"),
                         os.path.join(folder, name))
        members.append((name, md, unzip))
        known = {v.name for v in md.modelVariables}
        record[name] = [c.split(".", 2)[2] for c in header
                        if c.split(".")[1] == name and c.split(".", 2)[2] in known]
    g = MEGroup(members, rtol=rtol)
    n = int(round(10.0 / step))
    grid = [k * step for k in range(n + 1)]
    t0 = time.perf_counter()
    g.instantiate()
    g.initialize(0.0, 10.0)
    rows = run_grid(g, grid, record)
    wall = time.perf_counter() - t0
    st = g.stats()
    st.update(wall=wall)
    g.terminate()
    g.free()
    names = [f"default.{m}.{v}" for m, vs in record.items() for v in vs]
    return st, write_csv(os.path.join(folder, "dcmotor_me.csv"), names, rows), names


# -- the coupled analytic pair (C sources in tests/data/me_fmus) -----------------------------
def build_c_fmu(name: str, out_dir: str, cc: str = "cc") -> str:
    """Compile tests/data/me_fmus/me_linear.c with <name>.xml as its modelDescription into
    <out_dir>/<name>.fmu (FMI 2 ME, linux64), against the FMI 2 headers fmpy ships (as
    cosim.chost does)."""
    import fmpy
    inc = Path(fmpy.__file__).parent / "c-code"
    work = Path(out_dir) / f"{name}_build"
    (work / "binaries" / "linux64").mkdir(parents=True, exist_ok=True)
    shutil.copy(C_SOURCES / f"{name}.xml", work / "modelDescription.xml")
    so = work / "binaries" / "linux64" / f"{name}.so"
    cmd = [cc, "-shared", "-fPIC", "-O2", "-std=c99", f"-I{inc}", f"-I{C_SOURCES}",
           "-o", str(so), str(C_SOURCES / "me_linear.c"), "-lm"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"cc failed for {name}: {p.stderr.strip()}")
    fmu = Path(out_dir) / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        for f in work.rglob("*"):
            if f.is_file():
                z.write(f, f.relative_to(work).as_posix())
    return str(fmu)


def coupled_exact(t: np.ndarray, x0: Tuple[float, float], a: float, b: float, k: float,
                  c: float, c1: float = 0.0) -> np.ndarray:
    """Exact solution of the pair built from tests/data/me_fmus (docs/modelexchange.md):
    x' = A x (``coupled_matrix``), by eigen-decomposition A = V Λ V⁻¹:
    x(t) = V exp(Λ t) V⁻¹ x0."""
    A = coupled_matrix(a, b, k, c, c1)
    lam, V = np.linalg.eig(A)
    w = np.linalg.solve(V, np.asarray(x0, dtype=complex))
    X = (V[None, :, :] * np.exp(np.outer(t, lam))[:, None, :]) @ w
    return X.real


def coupled_matrix(a, b, k, c2, c1=0.0):
    """S1: x1' = -a x1 + u1, y1 = x1 + c1 u1;  S2: x2' = -b x2 + u2, y2 = x2 + c2 u2;
    connections u2 = k y1, u1 = y2. Eliminating the inputs (D = 1 - c1 c2 k ≠ 0):
    u1 = (x2 + c2 k x1)/D,  u2 = k (x1 + c1 u1), so
    A = [[-a + c2 k/D, 1/D], [k + k² c1 c2/D, -b + k c1/D]]
    (c1 = 0: no loop, y1 = x1; c1 ≠ 0: an algebraic loop through both feedthroughs)."""
    D = 1.0 - c1 * c2 * k
    return np.array([[-a + c2 * k / D, 1.0 / D], [k + k * k * c1 * c2 / D, -b + k * c1 / D]])


def coupled_case(folder: str, fmus: Dict[str, str], *, a=1.0, b=2.0, k=0.8, c=0.5,
                 x0=(1.0, 0.0), step=0.01, stop=5.0, rtol=1e-9, factor_k=None,
                 order=("S1", "S2")):
    members = []
    for name in order:
        md, unzip = load(fmus[name], os.path.join(folder, name))
        members.append((name, md, unzip))
    conns = [("S1", "y", "S2", "u", k if factor_k is None else factor_k, 0.0),
             ("S2", "y", "S1", "u", 1.0, 0.0)]
    g = MEGroup(members, conns, rtol=rtol)
    n = int(round(stop / step))
    grid = [i * step for i in range(n + 1)]
    t0 = time.perf_counter()
    g.instantiate()
    g.initialize(0.0, stop, {"S1": {"a": a, "x0": x0[0]}, "S2": {"a": b, "c": c, "x0": x0[1]}})
    rows = run_grid(g, grid, {"S1": ["x", "y"], "S2": ["x", "y"]})
    wall = time.perf_counter() - t0
    st = g.stats()
    st.update(wall=wall)
    g.terminate()
    g.free()
    arr = np.array(rows, dtype=float)
    exact = coupled_exact(arr[:, 0], x0, a, b, k, c)
    err = float(np.max(np.abs(arr[:, [1, 3]] - exact)))
    # the feedthrough: y2 = x2 + c u2 with u2 = k y1 (resolved before S2's y is read)
    err_y = float(np.max(np.abs(arr[:, 4] - (exact[:, 1] + c * k * exact[:, 0]))))
    return st, err, err_y, arr


def fmpy_me(version: str, model: str, grid, outs, rtol: float):
    """FMPy's own single-FMU ME run (its CVodeSolver) on ``grid``: an independent
    implementation to compare with. Array outputs become ``name[i]`` columns."""
    import pandas as pd
    from fmpy import simulate_fmu
    r = simulate_fmu(str(REF / version / f"{model}.fmu"), fmi_type="ModelExchange",
                     start_time=grid[0], stop_time=grid[-1], output_interval=grid[1] - grid[0],
                     relative_tolerance=rtol, output=outs)
    cols = {"time": r["time"]}
    for n in outs:
        a = np.asarray(r[n])
        if a.ndim == 1:
            cols[n] = a
        else:
            for i in range(a.shape[1]):
                cols[f"{n}[{i + 1}]"] = a[:, i]
    return pd.DataFrame(cols)


def _maxdiff(a, b) -> float:
    cols = [c for c in b.columns if c != "time" and c in a.columns]
    t = b["time"].to_numpy()
    keep = np.concatenate([np.diff(t) > 0, [True]])        # FMPy repeats event times
    return max(float(np.max(np.abs(np.interp(a["time"].to_numpy(), t[keep],
                                             b[c].to_numpy(dtype=float)[keep])
                                   - a[c].to_numpy(dtype=float)))) for c in cols)


def main(argv=None) -> int:
    import math
    from .compare import Tolerance, compare_files, compare_frames, read_result
    folder = tempfile.mkdtemp(prefix="me_bench_")
    try:
        print("case | wall s | CVODE steps | RHS evals (+ for Jacobians) | events | result")
        for version in ("fmi2", "fmi3"):
            for model in ("BouncingBall", "Dahlquist", "Stair", "VanDerPol", "Feedthrough",
                          "Resource", "StateSpace"):
                if not (REF / version / f"{model}.fmu").exists():
                    continue
                st, path, outs = reference_case(version, model, folder)
                pub = REF / f"{model}_out.csv"
                ours = read_result(path)
                published = read_result(str(pub))
                sigs = [c for c in published.columns if c != "time" and c.split("[")[0] in outs]
                c = compare_files(path, str(pub), tolerance=Tolerance(),
                                  signals=None if version == "fmi3" else sigs)   # y[1]: a glob class
                verdict = f"published: {'pass' if c.passed else 'outside the tube'}"
                if model in ("BouncingBall", "Dahlquist", "VanDerPol", "StateSpace"):
                    fm = fmpy_me(version, model, ours["time"].to_numpy(), outs, st["rtol"])
                    cf = compare_frames(ours, fm, tolerance=Tolerance())
                    verdict += (f" (max |ME - published| {_maxdiff(ours, published):.3g}: the "
                                f"published CS run is explicit Euler); FMPy ME: "
                                f"{'pass' if cf.passed else 'FAIL'}, max diff {_maxdiff(ours, fm):.2g}")
                if model == "Dahlquist":
                    verdict += f"; max |x - e^-t| {float(np.max(np.abs(ours['x'] - np.exp(-ours['time'])))):.2g}"
                first = next((t for t, k in st["events"] if "state" in k), None)
                if first is not None:
                    verdict += (f"; first impact t={first!r}, |t - sqrt(2/9.81)| = "
                                f"{abs(first - math.sqrt(2 / 9.81)):.2g}")
                print(f"{version}/{model} | {st['wall']:.3f} | {st['steps']} | {st['rhsevals']} "
                      f"(+{st['linrhsevals']}) | {len(st['events'])} | {verdict}")
        for step in (1e-3, 1e-2):
            st, path, names = dcmotor_case(folder, step=step)
            c = compare_files(path, str(THIRD / "dcmotorMETest" / "omsimulator_result.csv"),
                              tolerance=Tolerance())
            print(f"dcmotorMETest (3 FMUs, rtol 1e-4, output every {step:g} s) | {st['wall']:.3f} | "
                  f"{st['steps']} | {st['rhsevals']} (+{st['linrhsevals']}) | 0 | OMSimulator: "
                  f"{'pass' if c.passed else 'FAIL'} on {len(c.signals)} signals")
        fmus = {n: build_c_fmu(n, folder) for n in ("S1", "S2")}
        for rtol in (1e-6, 1e-8, 1e-10):
            st, err, err_y, _ = coupled_case(folder, fmus, rtol=rtol, k=0.8)
            print(f"pair S1<->S2 (feedthrough in S2), rtol {rtol:g} | {st['wall']:.3f} | "
                  f"{st['steps']} | {st['rhsevals']} (+{st['linrhsevals']}) | 0 | "
                  f"max |x - exact| {err:.2g}, max |y2 - exact| {err_y:.2g}")
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
