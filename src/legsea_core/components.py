"""The seven components, each declared once, and the walking loop's wiring.

``PLANT`` (LegSeaPlant), ``MRAC`` (MracBacksteppingController), ``PID``
(PidController), ``GAIT`` (GaitReference), ``SIGNAL`` (SignalSource), ``DELAY``
(SampleDelay: the plant's outputs one communication step late, the rig's measurement
delay of docs/hil.md), ``SENSOR`` (NoisySensor: measurement noise, legsea_core.sensor): see
:class:`legsea_core.component.Component` for what a declaration holds and
legsea_fmi.ComponentSlave for the FMU built from it. ``WIRES`` is the walking
loop (reference -> controller <-> plant), used by the in-process loop
(closed_loop) and the system file generator (legsea_tools.ssd); it is checked
against the declarations at import (every end exists, units agree).
"""
from __future__ import annotations

import math
from typing import Dict, Tuple

from . import controller as _mrac
from . import pid as _pid
from . import plant as _plant
from . import reference as _ref
from . import signal as _signal
from . import sensor as _sensor
from . import supply as _supply
from .component import Component, ParameterGroup, Signal, StepRejected
from .errors import ParameterError
from .geometry import HALF_PI, singular_angle
from .params import ControllerParams, PlantParams, PlantSetup, ReferenceParams
from .pid import PidParams

# ------------------------------------------------------------------------------ plant

PLANT_INPUTS = (Signal("U_eq", "m/s2", "SEA control input U_eq (Eq. 22)"),
                Signal("tau_D", "N.m", "disturbance torque tau_D (Eq. 1)"))
PLANT_OUTPUTS = (Signal("phi", "rad", "link angle phi = x1"),
                 Signal("phi_dot", "rad/s", "link rate x2"),
                 Signal("tau_sea", "N.m", "SEA torque z1 = Delta/G (Eq. 24)"),
                 Signal("tau_sea_dot", "N.m/s", "SEA torque rate z2 (Eq. 25)"),
                 Signal("delta", "m", "spring deflection Delta = x_C - x_0 (Eq. 22)"),
                 Signal("L_sea", "m", "SEA length (Eq. 10)"),
                 Signal("F_sea", "N", "SEA force -k Delta (Eq. 7)"),
                 Signal("U_v", "V", "motor voltage U_v* = 5.68 (zeta x_C' - U_eq) at the end of the last step, "
                        "with the U_eq held over it, after the supply limit U_v_max; 0 before the first step "
                        "(Eqs. 17-22, docs/model.md)"))

# the plant's FMU state: the RK4 state (legsea_core.plant) and the U_eq held over the last step (for U_v)
U_HELD = 4


def _plant_constants(p: PlantParams, setup: PlantSetup, supply: _supply.MotorSupply):
    return p.derived(), setup, supply.limit(), supply.U_v_scale


def _plant_initial(k, t0):
    pc, su = k[0], k[1]
    return _plant.initial_state(pc, su.phi0, su.phi_dot0, su.tau0, su.tau_dot0) + [0.0]


def _plant_voltage(k, x) -> float:
    """The output U_v: the voltage at the state x with the U_eq held over the last step."""
    return _supply.applied_voltage(k[0], x[_plant.PHI], x[_plant.PHI_DOT], x[U_HELD], k[2], k[3])


def _plant_evaluate(k, x, u, h):
    return _plant.outputs(x, k[0]) + (_plant_voltage(k, x),), None


def _plant_directional(k, x, u, h, du):
    """The outputs are functions of the state alone (Eqs. (7), (10), (24), (25); U_v of the U_eq held
    over the last step, part of the state): every derivative with respect to U_eq and tau_D is 0."""
    return [0.0] * len(PLANT_OUTPUTS)


def _plant_step(k, x, u, t, h, aux):
    pc, su = k[0], k[1]
    x = _plant.advance(x[:U_HELD], u, pc, t, h, su.max_internal_step, k[2]) + [float(u[_plant.U_EQ])]
    lever = math.sin(x[_plant.PHI] + pc.alpha + HALF_PI - pc.sigma)
    if math.isfinite(lever) and lever <= 1e-3:   # non-finite states: the output check reports them
        lo = singular_angle(pc)
        raise StepRejected(
            f"after the step to t={round(t + h, 12)!r} the link angle phi={x[_plant.PHI]:.6g} rad left the "
            f"SEA's working range ({lo:.4f}, {lo + math.pi:.4f}) rad, where its lever arm "
            "d6 d7 sin(delta)/L is positive")
    return x


PLANT = Component(
    name="LegSeaPlant",
    description=("Humanoid lower limb (L-shaped link) driven by a linear series elastic actuator: "
                 "Eqs. (1)-(32) of Luu et al., 'Hybrid Adaptive Control for Series Elastic Actuator "
                 "of Humanoid Robot'. RK4 with a fixed internal step."),
    parameters=(ParameterGroup(PlantParams), ParameterGroup(PlantSetup), ParameterGroup(_supply.MotorSupply)),
    inputs=PLANT_INPUTS, outputs=PLANT_OUTPUTS,
    feedthrough={},   # outputs are functions of the state (U_v: of the U_eq held over the last step)
    constants=_plant_constants, initial_state=_plant_initial, evaluate=_plant_evaluate, step=_plant_step,
    check_experiment=lambda k, start, stop: _plant.check_experiment(k[1].max_internal_step, start, stop),
    # at initialization too: the outputs are the initial state's (phi0, ..., the parameters),
    # whatever U_eq and tau_D are (a host then sees no algebraic loop at start-up)
    initial_feedthrough={}, directional=_plant_directional)

# ------------------------------------------------------------------------------ controllers

# the measurements and reference every controller takes (same names, so they swap)
CONTROLLER_INPUTS = (Signal("r", "rad", "reference angle"), Signal("r_dot", "rad/s", "reference rate"),
                     Signal("r_ddot", "rad/s2", "reference acceleration"),
                     Signal("x1", "rad", "measured link angle phi"), Signal("x2", "rad/s", "measured link rate"),
                     Signal("z1", "N.m", "measured SEA torque"), Signal("z2", "N.m/s", "measured SEA torque rate"))
_ALL_IN = tuple(s.name for s in CONTROLLER_INPUTS)
# the MRAC controller's tracking mode (legsea_core.prefilter) also needs r_dddot (the PID has no such input)
MRAC_INPUTS = CONTROLLER_INPUTS + (Signal("r_dddot", "rad/s3", "reference jerk (tracking mode only)"),)
_MRAC_IN = tuple(s.name for s in MRAC_INPUTS)

MRAC_OUTPUTS = (Signal("U_eq", "m/s2", "control input of the SEA (Eq. 58)"),
                Signal("v_x", "N.m", "MRAC torque command (Eq. 35)"),
                Signal("v_1", "N.m/s", "back-stepping pseudo-control (Eq. 54)"),
                Signal("xm1", "rad", "reference model angle (Eq. 34)"),
                Signal("xm2", "rad/s", "reference model rate (Eq. 34)"),
                Signal("e1", "rad", "model-following error x1 - xm1 (Eq. 39)"),
                Signal("e2", "rad/s", "model-following error x2 - xm2 (Eq. 39)"),
                # units from Eq. (35), v_x [N.m] = Kx1 x1 + Kx2 x2 + Kr r + Theta1 sin x1 + Theta2
                Signal("Kx1", "N.m/rad", "adaptive gain K_x1 (Eq. 45)"),
                Signal("Kx2", "N.m.s/rad", "adaptive gain K_x2 (Eq. 45)"),
                Signal("Kr", "N.m/rad", "adaptive gain K_r (Eq. 45)"),
                Signal("Theta1", "N.m", "adaptive gain Theta_1 (Eq. 45)"),
                Signal("Theta2", "N.m", "adaptive gain Theta_2 (Eq. 45)"))


def _mrac_evaluate(cc, s, u, h):
    ev = _mrac.evaluate(cc, s, u, h)
    return ev.out, ev


def _mrac_step(cc, s, u, t, h, ev):
    return _mrac.step_with(cc, s, h, ev)


MRAC = Component(
    name="MracBacksteppingController",
    description=("Model reference adaptive control with back-stepping for the SEA-driven leg: "
                 "Eqs. (33)-(58) of Luu et al.; P solved from Q (Eq. 40) unless P11, P12, P22 are set."),
    parameters=(ParameterGroup(ControllerParams),),
    inputs=MRAC_INPUTS, outputs=MRAC_OUTPUTS,
    # in tracking mode the command r_c (and so v_x) depends on r, r', r'' (docs/model.md)
    feedthrough={"U_eq": _MRAC_IN, "v_1": _MRAC_IN, "v_x": ("r", "r_dot", "r_ddot", "x1", "x2"),
                 "e1": ("x1",), "e2": ("x2",)},
    constants=_mrac.constants, initial_state=lambda cc, t0: _mrac.initial_state(cc.params),
    evaluate=_mrac_evaluate, step=_mrac_step, latch=_mrac.latch, step_uses_evaluation=True,
    sample_interval=lambda s: s[_mrac.DT],
    # exact, by complex step through the evaluation (legsea_core.complexstep)
    directional=_mrac.directional)

PID_OUTPUTS = (Signal("U_eq", "m/s2", "control input of the SEA (Eq. 22)"),
               Signal("tau_ref", "N.m", "torque demand of the angle loop"),
               Signal("xm1", "rad", "reference model angle (Eq. 34)"),
               Signal("xm2", "rad/s", "reference model rate (Eq. 34)"),
               Signal("e1", "rad", "x1 - xm1"), Signal("e2", "rad/s", "x2 - xm2"),
               Signal("I_angle", "rad.s", "angle loop integral"),
               Signal("I_torque", "N.m.s", "torque loop integral"))


def _pid_evaluate(kc, s, u, h):
    ev = _pid.evaluate(kc, s, u)
    return ev.out, ev


PID = Component(
    name="PidController",
    description=("Cascade PID for the SEA-driven leg: joint-angle PID with gravity feed-forward giving a "
                 "torque demand, SEA-torque PID giving U_eq; output limits and anti-windup."),
    parameters=(ParameterGroup(PidParams),),
    inputs=CONTROLLER_INPUTS, outputs=PID_OUTPUTS,
    feedthrough={"U_eq": _ALL_IN, "tau_ref": ("r", "r_dot", "x1", "x2"), "e1": ("x1",), "e2": ("x2",)},
    constants=_pid.constants, initial_state=lambda kc, t0: _pid.initial_state(kc.params),
    evaluate=_pid_evaluate, step=lambda kc, s, u, t, h, ev: _pid.step_with(s, h, ev), latch=_pid.latch,
    step_uses_evaluation=True)

# ------------------------------------------------------------------------------ sources

GAIT = Component(
    name="GaitReference",
    description=("Gait reference for the hip joint: Fourier fit of normative hip flexion "
                 "(docs/model.md) or a user's CSV table, with r, r' and r''."),
    parameters=(ParameterGroup(ReferenceParams), ParameterGroup(_ref.TableSource)),
    inputs=(),
    outputs=(Signal("r", "rad", "reference hip angle"), Signal("r_dot", "rad/s", "reference hip rate"),
             Signal("r_ddot", "rad/s2", "reference hip acceleration"),
             Signal("r_dddot", "rad/s3", "reference hip jerk (for the controller's tracking mode)")),
    feedthrough={},
    constants=_ref.source, initial_state=lambda fn, t0: [t0], check_experiment=_ref.check_experiment,
    evaluate=lambda fn, s, u, h: (fn(s[0]), None), step=lambda fn, s, u, t, h, aux: [t + h])

SIGNAL = Component(
    name="SignalSource",
    description="Test signal: offset + step + sine, for disturbances and inputs.",
    parameters=(ParameterGroup(_signal.SignalParams),),
    inputs=(), outputs=(Signal("y", "1", "the signal"),), feedthrough={},
    constants=lambda p: p, initial_state=lambda p, t0: [t0],
    evaluate=lambda p, s, u, h: ((_signal.value(p, s[0]),), None), step=lambda p, s, u, t, h, aux: [t + h])

# ------------------------------------------------------------------------------ the rig's delay

# SampleDelay: the plant's outputs one communication step late -- what `cosim rig` behind the
# NetworkBridge gives the controller (docs/hil.md, "The exact simulated counterpart").
# Inputs <name>_in (the plant's outputs), outputs <name> (the same signals, delayed), so the
# controller reads it by the plant's names. State: [primed, outputs..., held inputs...].
# - initialization: outputs = inputs (y_0); the first ``latch`` (the first input set after
#   initialization, with the inputs of initialization) primes the state with them;
# - doStep(t_k, h): outputs := the inputs held from the step before; held := the inputs now.
# No direct feedthrough after initialization: the outputs are state (ModelStructure: Outputs
# without dependencies; InitialUnknowns depend on the inputs, the FMI 2 default).
DELAY_INPUTS = tuple(Signal(f"{s.name}_in", s.unit, f"{s.description}: the plant's value now")
                     for s in PLANT_OUTPUTS)
DELAY_OUTPUTS = tuple(Signal(s.name, s.unit, f"{s.description}: the value held one communication step")
                      for s in PLANT_OUTPUTS)
_N_DELAY = len(PLANT_OUTPUTS)


def _delay_initial(k, t0):
    return [0.0] * (1 + 2 * _N_DELAY)        # not primed: the outputs are the inputs


def _delay_primed(u):
    return [1.0] + [float(v) for v in u] + [float(v) for v in u]


def _delay_evaluate(k, s, u, h):
    return (tuple(s[1:1 + _N_DELAY]) if s[0] else tuple(u)), None


def _delay_latch(s, u_previous):
    return s if s[0] else _delay_primed(u_previous)


def _delay_step(k, s, u, t, h, aux):
    if not s[0]:          # no input set since initialization: they are still the initial ones
        s = _delay_primed(u)
    return [1.0] + list(s[1 + _N_DELAY:]) + [float(v) for v in u]


DELAY = Component(
    name="SampleDelay",
    description=("The plant's measured outputs one communication step late: after doStep(t_k, h) the "
                 "outputs are the inputs of the step before (the rig's measurement delay, docs/hil.md); "
                 "at initialization the outputs are the inputs."),
    parameters=(),
    inputs=DELAY_INPUTS, outputs=DELAY_OUTPUTS,
    feedthrough={},   # outputs are state (after initialization)
    constants=lambda: (), initial_state=_delay_initial, evaluate=_delay_evaluate, step=_delay_step,
    latch=_delay_latch)

# ------------------------------------------------------------------------------ the noisy sensor

# NoisySensor: the four plant outputs the controllers read (x1, x2, z1, z2), with seeded Gaussian
# noise and the encoder's rounding (legsea_core.sensor), under the plant's names, so that every
# wire from the plant to the controller can start at the sensor instead (walking_noisy.ssd).
# State: [sample counter k]; the outputs at sample k are a function of (seed, k, the inputs).
_SENSED = ("phi", "phi_dot", "tau_sea", "tau_sea_dot")
SENSOR_INPUTS = tuple(Signal(f"{n}_in", PLANT.signal(n).unit, f"{PLANT.signal(n).description}: the true value")
                      for n in _SENSED)
SENSOR_OUTPUTS = tuple(Signal(n, PLANT.signal(n).unit, f"{PLANT.signal(n).description}: as measured (noise, "
                                                        "encoder rounding)") for n in _SENSED)

SENSOR = Component(
    name="NoisySensor",
    description=("The link angle, rate and SEA torque (and its rate) as the controller measures them: "
                 "seeded Gaussian noise and an encoder's rounding of the angle (docs/robust.md, "
                 "'Measurement noise'); same seed, same run bit for bit."),
    parameters=(ParameterGroup(_sensor.SensorParams),),
    inputs=SENSOR_INPUTS, outputs=SENSOR_OUTPUTS,
    feedthrough={o.name: (i.name,) for o, i in zip(SENSOR_OUTPUTS, SENSOR_INPUTS)},
    constants=_sensor.constants, initial_state=lambda k, t0: [0.0],
    evaluate=lambda k, s, u, h: (_sensor.measure(k, int(s[0]), u), None),
    step=lambda k, s, u, t, h, aux: [s[0] + 1.0])

COMPONENTS: Dict[str, Component] = {c.name: c for c in (PLANT, MRAC, PID, GAIT, SIGNAL, DELAY, SENSOR)}

# ------------------------------------------------------------------------------ the walking loop

# roles of the loop and what fills them by default
ROLES: Dict[str, Component] = {"reference": GAIT, "controller": MRAC, "plant": PLANT}
# (from role, output, to role, input)
WIRES: Tuple[Tuple[str, str, str, str], ...] = (
    ("reference", "r", "controller", "r"), ("reference", "r_dot", "controller", "r_dot"),
    ("reference", "r_ddot", "controller", "r_ddot"), ("plant", "phi", "controller", "x1"),
    ("plant", "phi_dot", "controller", "x2"), ("plant", "tau_sea", "controller", "z1"),
    ("plant", "tau_sea_dot", "controller", "z2"), ("controller", "U_eq", "plant", "U_eq"))
# wires made only where both ends exist (the MRAC's r_dddot; a PID has no such input)
OPTIONAL_WIRES: Tuple[Tuple[str, str, str, str], ...] = (("reference", "r_dddot", "controller", "r_dddot"),)


def wires_for(roles: Dict[str, Component] = ROLES) -> Tuple[Tuple[str, str, str, str], ...]:
    """WIRES plus the optional wires whose two ends exist in ``roles``."""
    return WIRES + tuple(w for w in OPTIONAL_WIRES
                         if w[1] in roles[w[0]].output_names() and w[3] in roles[w[2]].input_names())


def check_wires(roles: Dict[str, Component] = ROLES, wires=None) -> None:
    """Every wire joins an existing output to an existing input of the same unit."""
    for a, o, b, i in (wires_for(roles) if wires is None else wires):
        src, dst = roles[a], roles[b]
        if o not in src.output_names():
            raise ParameterError(f"wire {a}.{o} -> {b}.{i}: {src.name} has no output {o!r}")
        if i not in dst.input_names():
            raise ParameterError(f"wire {a}.{o} -> {b}.{i}: {dst.name} has no input {i!r}")
        if src.signal(o).unit != dst.signal(i).unit:
            raise ParameterError(f"wire {a}.{o} -> {b}.{i}: unit {src.signal(o).unit!r} != "
                                 f"{dst.signal(i).unit!r}")


check_wires()
check_wires({"reference": GAIT, "controller": PID, "plant": PLANT})
