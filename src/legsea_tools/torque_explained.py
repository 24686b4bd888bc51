"""The torque, explained by the physics (docs/model.md, "The torque, explained").

    python -m legsea_tools.torque_explained            # the two tables
    python -m legsea_tools.torque_explained --check    # the in-process loop against the FMU run

With Table I the link is damping-dominated (D/J = 90.7 1/s), so the torque the SEA must give is
the inverse dynamics of the trajectory the link follows, Eq. (28) solved for tau_SEA with tau_D = 0:

    tau = J phi'' + D phi' + m g d3 sin(phi).

Our loop makes the link follow the reference model's x_m (Eq. 34), not the gait r. This prints

1. the inverse-dynamics table: the range [min, max] of each term (inertia, damping, gravity) and
   of their sum, over one steady-state gait cycle, for the link following r and following x_m,
   at gait periods T = 0.5 ... 5 s (x_m in steady state: each harmonic of r through
   x_m1/r = b2 / (s^2 - a22 s - a21), :func:`steady_xm`);
2. the gait-period sensitivity of the torque and tracking claims, from 10 s closed-loop walks
   (in-process, legsea_core.closed_loop, 1 ms, Gauss-Seidel, the paper's laws): the range of
   tau_SEA after 2 s, max |e1| after 2 s and max |x1 - r| after 2 s per T.
"""
from __future__ import annotations

import math
from typing import Dict, Sequence, Tuple

import numpy as np

PERIODS = (0.5, 1.0, 1.5, 2.0, 3.0, 5.0)


def gait(ref, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r, r', r'' of the Fourier gait (legsea_core.reference.fourier) on the array t."""
    from legsea_core.reference import fourier
    v = np.array([fourier(ref, float(x)) for x in t])
    return v[:, 0], v[:, 1], v[:, 2]


def steady_xm(ref, Am, Bm, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x_m1 and its first two derivatives in steady state (Eq. 34 driven by the Fourier gait):
    the DC part and each harmonic n of r through H(s) = ((s - a22) b1 + a12 b2) / det(sI - Am)."""
    (a11, a12), (a21, a22) = Am
    b1, b2 = Bm

    def H(s):
        return ((s - a22) * b1 + a12 * b2) / ((s - a11) * (s - a22) - a12 * a21)

    k = ref.scale * math.pi / 180.0
    w = 2.0 * math.pi / ref.period
    x = np.full(t.shape, H(0.0).real * (ref.offset + k * ref.c0))
    xd, xdd = np.zeros(t.shape), np.zeros(t.shape)
    for n, (a, b) in enumerate(zip(ref.a, ref.b), start=1):
        jw = 1j * n * w
        z = H(jw) * k * complex(a, -b) * np.exp(jw * t)
        x, xd, xdd = x + z.real, xd + (jw * z).real, xdd + (jw * jw * z).real
    return x, xd, xdd


def inverse_dynamics(c, phi, phi_d, phi_dd) -> Dict[str, np.ndarray]:
    """The terms of Eq. (28) solved for tau_SEA (tau_D = 0) on a trajectory (c: PlantConstants)."""
    terms = {"inertia J phi''": c.J * np.asarray(phi_dd), "damping D phi'": c.D * np.asarray(phi_d),
             "gravity m g d3 sin phi": c.m * c.g * c.d3 * np.sin(np.asarray(phi))}
    terms["total"] = sum(terms.values())
    return terms


def table(periods: Sequence[float] = PERIODS, n: int = 2000):
    """{(T, 'r' or 'x_m'): {term: (min, max)}} over one cycle."""
    from legsea_core.params import ControllerParams, PlantParams, ReferenceParams
    c = PlantParams().derived()
    p = ControllerParams()
    out = {}
    for T in periods:
        ref = ReferenceParams(period=T)
        t = np.linspace(0.0, T, n, endpoint=False)
        for name, traj in (("r", gait(ref, t)), ("x_m", steady_xm(ref, p.Am, p.Bm, t))):
            out[(T, name)] = {k: (float(v.min()), float(v.max())) for k, v in inverse_dynamics(c, *traj).items()}
    return out


def sensitivity(periods: Sequence[float] = PERIODS, stop: float = 10.0):
    """{T: metrics} of the 10 s closed-loop walk at gait period T (in-process loop)."""
    from legsea_core import closed_loop as cl
    from legsea_core.params import ReferenceParams
    from legsea_core.reference import fourier
    out = {}
    for T in periods:
        ref = ReferenceParams(period=T)
        rows = cl.simulate(reference=lambda t, ref=ref: fourier(ref, t), stop=stop)
        t = np.asarray(rows["time"])
        a = t >= 2.0
        x1 = np.asarray(rows["plant.phi"])
        tau = np.asarray(rows["plant.tau_sea"])[a]
        out[T] = dict(status=rows["status"], tau=(float(tau.min()), float(tau.max())) if tau.size else (math.nan,) * 2,
                      e1=float(np.max(np.abs((x1 - np.asarray(rows["controller.xm1"]))[a]))) if a.any() else math.nan,
                      er=float(np.max(np.abs((x1 - np.asarray(rows["reference.r"]))[a]))) if a.any() else math.nan)
    return out


def equivalence(stop: float = 10.0) -> Dict[str, float]:
    """max |FMU run - in-process loop| per signal for the nominal walk (scenarios' walking system through
    the master, Python FMUs): the in-process loop used above is the same computation."""
    import tempfile
    from pathlib import Path
    from cosim import load_system, simulate
    from legsea_core import closed_loop as cl
    from . import ROOT
    from .scenario import ensure_fmus
    from .ssd import walking_ssd
    ensure_fmus(log=lambda m: None)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "walking.ssd"
        path.write_text(walking_ssd(fmu_dir=str(ROOT / "fmus"), stop=stop))
        df = simulate(load_system(str(path)), stop=stop).df
    r = cl.simulate(stop=stop)
    return {c: float(np.max(np.abs(df[c].to_numpy() - np.asarray(r[c]))))
            for c in ("plant.phi", "plant.tau_sea", "controller.U_eq", "controller.xm1")}


def ideal_start(stop: float = 10.0) -> Tuple[float, float]:
    """(time, value) of the peak |tau_SEA| of the MRAC walk whose gains start at theta*
    (legsea_core.controller.ideal_gains) instead of 0."""
    from legsea_core import closed_loop as cl
    from legsea_core.controller import ideal_gains
    from legsea_core.params import ControllerParams
    p = ControllerParams()
    th = ideal_gains(p.nominal.derived(), p.Am, p.Bm)
    rows = cl.simulate(control=ControllerParams(Kx0=th[:2], Kr0=th[2], Theta0=th[3:]), stop=stop)
    tau = np.abs(np.asarray(rows["plant.tau_sea"]))
    k = int(np.argmax(tau))
    return float(rows["time"][k]), float(tau[k])


def main(argv=None) -> None:
    import sys
    from legsea_core.params import PlantParams
    if "--check" in (sys.argv[1:] if argv is None else argv):
        print("max |FMU - in-process| (nominal 10 s walk): " + ", ".join(f"{k} {v:.2g}" for k, v in equivalence().items()))
        return
    c = PlantParams().derived()
    print(f"D/J = {c.D / c.J:.1f} 1/s (J = m d3^2 = {c.J:.6g} kg m^2): damping-dominated")
    t, tau = ideal_start()
    print(f"the MRAC started at the ideal gains theta*: peak |tau_SEA| {tau:.3f} N.m at t = {t:.3f} s")
    tab = table()
    terms = list(next(iter(tab.values())))
    print("| T [s] | followed | " + " | ".join(terms) + " |")
    print("|---|---|" + "---|" * len(terms))
    for (T, name), v in tab.items():
        print(f"| {T:g} | {name} | " + " | ".join(f"[{lo:.2f}, {hi:.2f}]" for lo, hi in v.values()) + " |")
    print()
    print("| T [s] | τ_SEA after 2 s [N·m] | max \\|e1\\| after 2 s [rad] | max \\|x1 − r\\| after 2 s [rad] |")
    print("|---|---|---|---|")
    for T, m in sensitivity().items():
        if m["status"] != "ok":
            print(f"| {T:g} | {m['status']} | | |")
        else:
            print(f"| {T:g} | [{m['tau'][0]:.3f}, {m['tau'][1]:.3f}] | {m['e1']:.4f} | {m['er']:.3f} |")


if __name__ == "__main__":
    main()
