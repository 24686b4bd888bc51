"""The open choices of the model, measured (docs/model.md, "Open choices").

    python -m legsea_tools.open_choices

Prints, for Table I and the default gait (T = 1 s):

- the sign of alpha: the singular angle phi_s = sigma - alpha - pi/2 (geometry.singular_angle)
  for +alpha (ours) and -alpha, against the gait's range of r;
- the SEA length L_SEA (Eq. 10) over the gait's range of r: its stroke against its shortest length;
- the spring: omega = sqrt(k / m_C) and the damping ratio zeta / (2 omega) of Eq. (22), against the
  gait's highest harmonic;
- m_C by the paper's definition (m_C d6^2 = m d3^2, "the same moment of inertia about E") against
  ours (m_C = m): peak |tau_SEA| and |U_eq| of the 10 s walk (in-process closed loop, 1 ms), both
  plant and controller model with that m_C;
- the non-adaptive back-stepping at the ideal gains (controller.ideal_gains) against the MRAC and
  with phi'' from the model or measured, on the nominal plant and on D, m 20 % high.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np


def gait_range(ref=None, n: int = 4000):
    from legsea_core.params import ReferenceParams
    from legsea_core.reference import fourier
    ref = ref or ReferenceParams()
    r = [fourier(ref, ref.period * k / n)[0] for k in range(n)]
    return min(r), max(r)


def walk(plant, control, stop: float = 10.0):
    from legsea_core import closed_loop as cl
    rows = cl.simulate(plant=plant, control=control, stop=stop)
    t = np.asarray(rows["time"])
    e1 = np.asarray(rows["plant.phi"]) - np.asarray(rows["controller.xm1"])
    mx = lambda a: float(np.max(np.abs(a))) if a.size else math.nan   # noqa: E731  (a run that stopped early)
    return dict(status=rows["status"], tau=mx(np.asarray(rows["plant.tau_sea"])),
                u=mx(np.asarray(rows["controller.U_eq"])), e1_after=mx(e1[t >= 2.0]), e1_last=mx(e1[t >= stop - 1.0]))


def main() -> None:
    from legsea_core import controller as ctl
    from legsea_core.geometry import L_sea, singular_angle
    from legsea_core.params import ControllerParams, PlantParams
    p = PlantParams()
    c = p.derived()
    lo, hi = gait_range()
    print(f"gait r in [{lo:.3f}, {hi:.3f}] rad (T = 1 s)")
    for sign in (+1, -1):
        cs = dataclasses.replace(p, alpha=sign * c.alpha).derived()
        ps = singular_angle(cs)
        print(f"alpha = {sign * c.alpha:+.4f} rad: singular angle {ps:+.3f} rad (and {ps + math.pi:+.3f}); "
              f"{'INSIDE' if lo <= ps <= hi or lo <= ps + math.pi <= hi else 'outside'} the gait")
    Ls = [L_sea(c, lo + (hi - lo) * k / 400) for k in range(401)]
    print(f"L_SEA over the gait: {1e3 * min(Ls):.1f} .. {1e3 * max(Ls):.1f} mm, stroke {1e3 * (max(Ls) - min(Ls)):.1f} mm")
    w = math.sqrt(c.omega2)
    print(f"spring: omega = sqrt(k/m_C) = {w:.1f} rad/s ({w / (2 * math.pi):.1f} Hz), damping ratio "
          f"zeta/(2 omega) = {c.zeta / (2 * w):.3f}; the gait's 4th harmonic: {4 / 1.0:.0f} Hz")
    mc_paper = p.m * p.d3 ** 2 / c.d6 ** 2
    print(f"m_C by the paper's definition m_C d6^2 = m d3^2: {mc_paper:.3f} kg (ours: m = {p.m:g} kg)")
    for name, mc in (("m_C = m", None), ("m_C = m d3^2/d6^2", mc_paper)):
        pl = dataclasses.replace(p, m_C=mc)
        r = walk(pl, ControllerParams(nominal=pl))
        print(f"  {name:18s}: peak |tau_SEA| {r['tau']:.3f} N.m, peak |U_eq| {r['u']:.2f} m/s^2, "
              f"max |e1| after 2 s {r['e1_after']:.4f} rad ({r['status']})")
    c0 = ControllerParams()
    th = ctl.ideal_gains(c0.nominal.derived(), c0.Am, c0.Bm)
    print("ideal gains theta* (Kx1, Kx2, Kr, Theta1, Theta2) = (" + ", ".join(f"{v:.5g}" for v in th) + ")")
    bs = dict(adaptation_scale=0.0, Kx0=th[:2], Kr0=th[2], Theta0=th[3:])
    for plant_name, pl in (("nominal", p), ("D, m +20 %", dataclasses.replace(p, D=1.2 * p.D, m=1.2 * p.m))):
        for law, kw in (("MRAC", {}), ("BS at theta*", bs)):
            for mode in ("difference", "model"):
                r = walk(pl, ControllerParams(derivative_mode=mode, **kw))
                head = f"  {plant_name:10s} {law:12s} phi'' {mode:10s}: "
                print(head + (f"max |e1| after 2 s {r['e1_after']:.4f}, in 9-10 s {r['e1_last']:.5f} rad, "
                              f"peak |tau_SEA| {r['tau']:.3f} N.m" if r["status"] == "ok" else r["status"]))


if __name__ == "__main__":
    main()
