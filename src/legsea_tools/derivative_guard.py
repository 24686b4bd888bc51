"""The rounding/holding balance behind ``ControllerParams.derivative_min_step``.

The backward difference (x2,k - x2,k-1)/h of the controller (docs/model.md, "Implicit terms")
has two errors on a short sample interval h: rounding of the two samples, at most
2 eps |phi'| / h (eps the double precision unit roundoff, IEEE 754), and -- if the last estimate
is held instead -- the change of phi'' over h, at most |phi'''| h (Taylor). They balance at
h* = sqrt(2 eps |phi'| / |phi'''|). This measures |phi'| and |phi'''| on the default walk (in-process
closed loop, 0.1 ms, phi'' from the model so that the measurement does not depend on the
quantity measured) and prints h* and both errors at a few h.

    python -m legsea_tools.derivative_guard
"""
from __future__ import annotations

import numpy as np


def balance(stop: float = 10.0, step: float = 1e-4, after: float = 2.0):
    from legsea_core import closed_loop as cl
    from legsea_core.params import ControllerParams
    rows = cl.simulate(control=ControllerParams(derivative_mode="model"), step=step, stop=stop)
    t = np.asarray(rows["time"])
    w = np.asarray(rows["plant.phi_dot"])
    jerk = np.gradient(np.gradient(w, t), t)
    keep = t > after
    W, J = float(np.max(np.abs(w[keep]))), float(np.max(np.abs(jerk[keep])))
    eps = float(np.finfo(float).eps)
    return W, J, float(np.sqrt(2.0 * eps * W / J)), eps


def main() -> None:
    W, J, hstar, eps = balance()
    print(f"max |phi'| = {W:.3g} rad/s, max |phi'''| = {J:.3g} rad/s^3 (2-10 s of the default walk, 0.1 ms)")
    print(f"h* = sqrt(2 eps |phi'| / |phi'''|) = {hstar:.3g} s")
    for h in (1e-13, 1e-11, 1e-9, 1e-7, 1e-5):
        print(f"h = {h:g} s: rounding 2 eps |phi'| / h = {2 * eps * W / h:.3g}, "
              f"holding |phi'''| h = {J * h:.3g} rad/s^2")


if __name__ == "__main__":
    main()
