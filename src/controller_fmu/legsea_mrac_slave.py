"""FMU slave `MracBacksteppingController` (thin adapter over legsea_core.controller).

Inputs r, r_dot, r_ddot (reference) and x1 = phi, x2 = phi_dot, z1 = tau_SEA,
z2 = tau_SEA_dot (measurements); outputs U_eq and the controller's signals.
U_eq depends directly on the inputs (direct feedthrough, declared in the
ModelStructure). Its states are advanced per communication step.
"""
from pythonfmu import Fmi2Slave

import legsea_fmi as fmi
from legsea_core import controller as core
from legsea_core.params import ControllerParams

_MATRICES = {"gamma_x": "adaptation gain gamma_x (Eq. 45)",
             "gamma_theta": "adaptation gain gamma_theta (Eq. 45)",
             "Am": "reference model matrix A_m (Eq. 34)",
             "Q": "Lyapunov weight Q (Eq. 40)"}
_SCALARS = {"gamma_r": ("adaptation gain gamma_r (Eq. 45)", "1"),
            "k1": ("back-stepping gain k1 (Eq. 54)", "1/s"),
            "k2": ("back-stepping gain k2 (Eq. 58)", "1/s"),
            "derivative_tau": ("time constant of the filtered derivative", "s"),
            "Kr0": ("initial K_r estimate", "1")}
# robust adaptation (legsea_core.adaptation): descriptions and units from ControllerParams
_SCALARS.update({n: (ControllerParams.meta(n)["description"], ControllerParams.meta(n)["unit"])
                 for n in ControllerParams.field_names()
                 if n in ("sigma_mod", "e_mod", "dead_zone") or n.startswith("proj_")})
_STRINGS = ("projection", "tracking")   # robust projection, tracking mode (legsea_core.prefilter)
_VECTORS = {"Bm": ("reference model input B_m (Eq. 34)", "1"),
            "Kx0": ("initial K_x estimate", "1"),
            "Theta0": ("initial Theta estimate", "1"),
            "xm0": ("reference model initial state", "1")}
_OUTPUTS = (("U_eq", "control input of the SEA (Eq. 58)", "m/s2"),
            ("v_x", "MRAC torque command (Eq. 35)", "N.m"),
            ("v_1", "back-stepping pseudo-control (Eq. 54)", "N.m/s"),
            ("xm1", "reference model angle (Eq. 34)", "rad"),
            ("xm2", "reference model rate (Eq. 34)", "rad/s"),
            ("e1", "model-following error x1 - xm1 (Eq. 39)", "rad"),
            ("e2", "model-following error x2 - xm2 (Eq. 39)", "rad/s"),
            ("Kx1", "adaptive gain K_x1 (Eq. 45)", "1"),
            ("Kx2", "adaptive gain K_x2 (Eq. 45)", "1"),
            ("Kr", "adaptive gain K_r (Eq. 45)", "1"),
            ("Theta1", "adaptive gain Theta_1 (Eq. 45)", "1"),
            ("Theta2", "adaptive gain Theta_2 (Eq. 45)", "1"))
_ALL_IN = tuple(n for n, _, _ in fmi.CONTROLLER_INPUTS) + ("r_dddot",)


@fmi.slave
class MracBacksteppingController(Fmi2Slave):
    author = "legsea project"
    description = ("Model reference adaptive control with back-stepping for the SEA-driven leg: "
                   "Eqs. (33)-(58) of Luu et al.; P solved from Q (Eq. 40) unless P11, P12, P22 are set.")

    _state_attrs = ("s",)
    _output_dependencies = {"U_eq": _ALL_IN, "v_1": _ALL_IN, "v_x": ("r", "r_dot", "r_ddot", "x1", "x2"),
                            "e1": ("x1",), "e2": ("x2",)}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = ControllerParams()
        for name, desc in _MATRICES.items():
            m = getattr(d, name)
            for i in range(2):
                for j in range(2):
                    attr = f"{name}{i + 1}{j + 1}"
                    setattr(self, attr, float(m[i][j]))
                    fmi.parameter(self, attr, f"{desc}, element ({i + 1},{j + 1})", "1")
        for name, (desc, unit) in _SCALARS.items():
            setattr(self, name, float(getattr(d, name)))
            fmi.parameter(self, name, desc, unit)
        for name, (desc, unit) in _VECTORS.items():
            v = getattr(d, name)
            for i in range(2):
                attr = f"{name}_{i + 1}"
                setattr(self, attr, float(v[i]))
                fmi.parameter(self, attr, f"{desc}, element {i + 1}", unit,
                              "fixed" if name in ("Kx0", "Theta0", "xm0") else "tunable")
        for attr in ("P11", "P12", "P22"):
            setattr(self, attr, 0.0)
            fmi.parameter(self, attr, "Lyapunov matrix P element; all three 0 -> solve Eq. (40) from Q", "1")
        fmi.plant_parameters(self, d.nominal, name_prefix="nominal.", attr_prefix="nominal_",
                             description_prefix="controller's nominal ")
        self.f2_mode, self.derivative_mode = d.f2_mode, d.derivative_mode
        fmi.string(self, "f2_mode", description="f2 of Eq. (30) 'eq30' (model-consistent) or Eq. (55) 'eq55'")
        fmi.string(self, "derivative_mode", description=(
            "phi'' for v_x', v_1', G'': 'model' (nominal Eq. 28), 'difference' or 'filtered' (of x2)"))
        for name in _STRINGS:
            setattr(self, name, getattr(d, name))
            fmi.string(self, name, description=ControllerParams.meta(name)["description"])
        fmi.controller_inputs(self)
        self.r_dddot = 0.0
        fmi.input_(self, "r_dddot", "reference jerk d3r/dt3 (used by the tracking mode only)", "rad/s3")
        self._out = [0.0] * len(_OUTPUTS)
        for i, (name, desc, unit) in enumerate(_OUTPUTS):
            fmi.output(self, name, desc, unit, index=i)
        self.s = None
        self._cc = None
        self._initialized = False

    def _inputs(self):
        return [self.r, self.r_dot, self.r_ddot, self.x1, self.x2, self.z1, self.z2, self.r_dddot]

    def _params(self):
        mat = {n: ((getattr(self, f"{n}11"), getattr(self, f"{n}12")),
                   (getattr(self, f"{n}21"), getattr(self, f"{n}22"))) for n in _MATRICES}
        vec = {n: (getattr(self, f"{n}_1"), getattr(self, f"{n}_2")) for n in _VECTORS}
        P = None
        if (self.P11, self.P12, self.P22) != (0.0, 0.0, 0.0):
            P = ((self.P11, self.P12), (self.P12, self.P22))
        return ControllerParams(**mat, **vec, **{n: getattr(self, n) for n in _SCALARS}, P=P,
                                nominal=fmi.plant_params(self, "nominal_"), f2_mode=self.f2_mode,
                                derivative_mode=self.derivative_mode,
                                **{n: getattr(self, n) for n in _STRINGS})

    def _configure(self, keep_state=False):
        p = self._params()
        self._cc = core.constants(p)
        if not keep_state and not self._initialized:
            self.s = core.initial_state(p)

    def _on_new_sample(self):
        self.s = core.latch(self.s, self._inputs())

    def _refresh(self):
        self._out = list(core.outputs(self._cc, self.s, self._inputs()))

    def _step(self, t, h):
        self.s = core.step(self._cc, self.s, self._inputs(), h)
        return True
