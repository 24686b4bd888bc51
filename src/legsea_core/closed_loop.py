"""In-process sampled-data closed loop, without FMI (verification and baseline).

It reproduces, call for call, what the co-simulation master does with the
reference, controller and plant FMUs (docs/cosim.md), wired as
:data:`legsea_core.components.WIRES` says (the same wires the system files use):

- ``gauss-seidel`` (default), order reference -> plant -> controller: the
  plant integrates [t_k, t_k+1] with U_k held; the controller then receives
  r(t_k+1), X(t_k+1), advances its state and outputs U_k+1 from them.
- ``jacobi``: all FMUs receive the outputs at t_k and step in parallel; the
  controller's U is therefore one communication step late.
"""
from __future__ import annotations

import math
from typing import Callable, Dict, List, Optional, Tuple

from . import controller as mrac
from . import pid as pid_mod
from . import plant as pl
from . import supply as sup
from .components import GAIT, MRAC, PID, PLANT, WIRES, wires_for
from .params import ControllerParams, PlantParams, ReferenceParams
from .pid import PidParams
from .reference import fourier_jerk

RefFn = Callable[[float], Tuple[float, float, float]]

PLANT_OUT = PLANT.output_names()
CTRL_OUT = MRAC.output_names()
REF_OUT = GAIT.output_names()


def _plan(controller):
    """Per controller input, where it comes from: (0 = reference, 1 = plant, output index)."""
    src = {(b, i): (a, o) for a, o, b, i in wires_for({"reference": GAIT, "controller": controller,
                                                        "plant": PLANT})}
    roles = {"reference": (0, GAIT), "plant": (1, PLANT)}
    plan = []
    for name in controller.input_names():
        role, out = src[("controller", name)]
        k, comp = roles[role]
        plan.append((k, comp.output_names().index(out)))
    return plan


def columns(ctrl_out=CTRL_OUT) -> List[str]:
    """Column names, as the master writes them (``instance.variable``)."""
    return (["time"] + [f"reference.{n}" for n in REF_OUT] + [f"plant.{n}" for n in PLANT_OUT]
            + [f"controller.{n}" for n in ctrl_out])


def simulate(plant: PlantParams = PlantParams(), control=None,
             reference: Optional[RefFn] = None, *, step: float = 1e-3, stop: float = 10.0,
             start: float = 0.0, phi0: float = 0.2, phi_dot0: float = 0.0, tau0: float = 0.0,
             tau_dot0: float = 0.0, max_internal_step: float = 1e-3,
             tau_D: Callable[[float], float] = lambda t: 0.0, scheme: str = "gauss-seidel",
             record_every: int = 1, supply: sup.MotorSupply = sup.MotorSupply()) -> Dict[str, List[float]]:
    """Run the closed loop on the grid t_k = start + k*step; return columns of floats.

    ``control`` is a ControllerParams (MRAC back-stepping, default) or a PidParams.
    ``reference(t)`` returns (r, r', r'') or (r, r', r'', r_dddot); r_dddot = 0 when not given
    (it is used only by the MRAC tracking mode).
    Stops early (and says so in ``result['status']``) if a state becomes non-finite.
    ``record_every`` = n records every n-th step only (long walks: less memory).
    ``supply`` is the plant's motor supply limit (legsea_core.supply; none by default); the column
    ``plant.U_v`` is the plant FMU's output: the voltage at each recorded sample with the U_eq held
    over the step that ended there (0 at the start).
    """
    if not step > 0.0:
        raise ValueError(f"`step` must be positive, got {step!r}")
    if not stop > start:
        raise ValueError(f"`stop` must be greater than `start`, got {stop!r} <= {start!r}")
    if not (isinstance(record_every, int) and record_every >= 1):
        raise ValueError(f"`record_every` must be a positive integer, got {record_every!r}")
    if scheme not in ("gauss-seidel", "jacobi"):
        raise ValueError(f"`scheme` must be 'gauss-seidel' or 'jacobi', got {scheme!r}")
    control = control if control is not None else ControllerParams()
    ctl, decl = (pid_mod, PID) if isinstance(control, PidParams) else (mrac, MRAC)
    plan = _plan(decl)
    i_u = decl.output_names().index(next(o for a, o, b, i in WIRES if a == "controller" and i == "U_eq"))

    def measure(y_ref, y_pl):
        ys = (y_ref, y_pl)
        return [ys[k][j] for k, j in plan]
    ref0 = reference if reference is not None else (lambda t, p=ReferenceParams(): fourier_jerk(p, t))

    def ref(t):
        y = tuple(ref0(t))
        return y if len(y) == 4 else y + (0.0,)
    pc = plant.derived()
    lim, vscale = supply.limit(), supply.U_v_scale
    cc = ctl.constants(control)
    n_steps = int(round((stop - start) / step))

    x = pl.initial_state(pc, phi0, phi_dot0, tau0, tau_dot0)
    s = ctl.initial_state(control)
    y_ref = ref(start)
    y_pl = pl.outputs(x, pc)
    u_c = measure(y_ref, y_pl)
    y_c = ctl.outputs(cc, s, u_c)

    ctrl_out = type(y_c)._fields
    cols = columns(ctrl_out)
    rows: Dict[str, List[float]] = {k: [] for k in cols}

    def record(t):
        rows["time"].append(t)
        for n, v in zip(REF_OUT, y_ref):
            rows[f"reference.{n}"].append(v)
        for n, v in zip(PLANT_OUT, y_pl):   # the state's outputs; U_v (it reads U_eq) below
            rows[f"plant.{n}"].append(v)
        rows["plant.U_v"].append(sup.applied_voltage(pc, x[pl.PHI], x[pl.PHI_DOT], u_held, lim, vscale))
        for n, v in zip(ctrl_out, y_c):
            rows[f"controller.{n}"].append(v)

    u_held = 0.0   # the U_eq held over the last step (the plant's U_v reads it)
    record(start)
    status = "ok"
    for k in range(n_steps):
        t = start + k * step
        t1 = start + (k + 1) * step
        if scheme == "gauss-seidel":
            y_ref = ref(t1)
            u_held = y_c[i_u]
            x = pl.advance(x, (u_held, tau_D(t)), pc, t, step, max_internal_step, lim)
            y_pl = pl.outputs(x, pc)
            s = ctl.latch(s, u_c)
            u_c = measure(y_ref, y_pl)
            s = ctl.step(cc, s, u_c, step)
            y_c = ctl.outputs(cc, s, u_c)
        else:
            u_new = measure(y_ref, y_pl)
            s = ctl.latch(s, u_c)
            u_c = u_new
            u_held = y_c[i_u]
            x = pl.advance(x, (u_held, tau_D(t)), pc, t, step, max_internal_step, lim)
            s = ctl.step(cc, s, u_c, step)
            y_ref = ref(t1)
            y_pl = pl.outputs(x, pc)
            y_c = ctl.outputs(cc, s, u_c)
        if (k + 1) % record_every == 0:
            record(t1)
        if not all(math.isfinite(v) for v in x) or not math.isfinite(y_c.U_eq):
            status = f"non-finite state at t={t1!r}"
            break
    rows["status"] = status  # type: ignore[assignment]
    return rows
