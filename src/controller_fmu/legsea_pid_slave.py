"""FMU slave `PidController`: cascade joint-angle / SEA-torque PID (thin adapter over legsea_core.pid).

The same inputs as MracBacksteppingController (r, r_dot, r_ddot, x1, x2, z1, z2)
and its U_eq output, so walking_pid.ssd swaps it in with the same connections.
"""
from pythonfmu import Fmi2Slave

import legsea_fmi as fmi
from legsea_core import pid as core
from legsea_core.pid import PidParams

_SCALARS = ("Kp_angle", "Ki_angle", "Kd_angle", "Kp_torque", "Ki_torque", "Kd_torque",
            "gravity_ff", "tau_max", "U_max")
_OUTPUTS = (("U_eq", "control input of the SEA (Eq. 22)", "m/s2"),
            ("tau_ref", "torque demand of the angle loop", "N.m"),
            ("xm1", "reference model angle (Eq. 34)", "rad"),
            ("xm2", "reference model rate (Eq. 34)", "rad/s"),
            ("e1", "x1 - xm1", "rad"), ("e2", "x2 - xm2", "rad/s"),
            ("I_angle", "angle loop integral", "rad.s"), ("I_torque", "torque loop integral", "N.m.s"))
_ALL_IN = tuple(n for n, _, _ in fmi.CONTROLLER_INPUTS)


@fmi.slave
class PidController(Fmi2Slave):
    author = "legsea project"
    description = ("Cascade PID for the SEA-driven leg: joint-angle PID with gravity feed-forward giving a "
                   "torque demand, SEA-torque PID giving U_eq; output limits and anti-windup.")

    _state_attrs = ("s",)
    _output_dependencies = {"U_eq": _ALL_IN, "tau_ref": ("r", "r_dot", "x1", "x2"),
                            "e1": ("x1",), "e2": ("x2",)}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = PidParams()
        for name in _SCALARS:
            meta = PidParams.meta(name)
            setattr(self, name, float(getattr(d, name)))
            fmi.parameter(self, name, meta["description"], meta["unit"])
        for name in ("Am",):
            for i in range(2):
                for j in range(2):
                    attr = f"{name}{i + 1}{j + 1}"
                    setattr(self, attr, float(d.Am[i][j]))
                    fmi.parameter(self, attr, f"reference model A_m (Eq. 34), element ({i + 1},{j + 1})", "1")
        for name, desc in (("Bm", "reference model B_m (Eq. 34)"), ("xm0", "reference model initial state")):
            for i in range(2):
                attr = f"{name}_{i + 1}"
                setattr(self, attr, float(getattr(d, name)[i]))
                fmi.parameter(self, attr, f"{desc}, element {i + 1}", "1",
                              "fixed" if name == "xm0" else "tunable")
        fmi.plant_parameters(self, d.nominal, name_prefix="nominal.", attr_prefix="nominal_",
                             description_prefix="controller's nominal ")
        self.track = d.track
        fmi.string(self, "track", description="follow 'reference_model' (Eq. 34, as the MRAC) or 'reference' r")
        fmi.controller_inputs(self)
        self._out = [0.0] * len(_OUTPUTS)
        for i, (name, desc, unit) in enumerate(_OUTPUTS):
            fmi.output(self, name, desc, unit, index=i)
        self.s = None
        self._pc = None
        self._initialized = False

    def _inputs(self):
        return [self.r, self.r_dot, self.r_ddot, self.x1, self.x2, self.z1, self.z2]

    def _configure(self, keep_state=False):
        p = PidParams(**{n: getattr(self, n) for n in _SCALARS}, track=self.track,
                      Am=((self.Am11, self.Am12), (self.Am21, self.Am22)), Bm=(self.Bm_1, self.Bm_2),
                      xm0=(self.xm0_1, self.xm0_2), nominal=fmi.plant_params(self, "nominal_"))
        self._pc = core.constants(p)
        if not keep_state and not self._initialized:
            self.s = core.initial_state(p)

    def _refresh(self):
        self._out = list(core.outputs(self._pc, self.s, self._inputs()))

    def _step(self, t, h):
        self.s = core.step(self._pc, self.s, self._inputs(), h)
        return True
