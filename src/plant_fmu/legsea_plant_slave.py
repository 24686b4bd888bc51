"""FMU slave `LegSeaPlant`: the leg + SEA plant (thin adapter over legsea_core.plant).

Inputs U_eq, tau_D; outputs phi, phi_dot, tau_sea, tau_sea_dot, delta, L_sea,
F_sea. Fixed-step RK4 with ``max_internal_step``: each communication step is
split into the fewest equal substeps not larger than it, so any
communication step size works. No physics here: see legsea_core.plant.
"""

from pythonfmu import Fmi2Slave

import math

import legsea_fmi as fmi
from legsea_core import geometry
from legsea_core import plant as core
from legsea_core.params import PlantParams


@fmi.slave
class LegSeaPlant(Fmi2Slave):
    author = "legsea project"
    description = ("Humanoid lower limb (L-shaped link) driven by a linear series elastic actuator: "
                   "Eqs. (1)-(32) of Luu et al., 'Hybrid Adaptive Control for Series Elastic Actuator "
                   "of Humanoid Robot'. RK4 with a fixed internal step.")

    _state_attrs = ("x", "t")
    _output_dependencies = {}  # no direct feedthrough: outputs are functions of the state

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fmi.plant_parameters(self, PlantParams(), derived_note="; 0 -> derived (docs/model.md)")
        self.phi0, self.phi_dot0, self.tau0, self.tau_dot0 = 0.2, 0.0, 0.0, 0.0
        fmi.parameter(self, "phi0", "initial link angle x1(0) (Section 4)", "rad", "fixed")
        fmi.parameter(self, "phi_dot0", "initial link rate x2(0)", "rad/s", "fixed")
        fmi.parameter(self, "tau0", "initial SEA torque z1(0)", "N.m", "fixed")
        fmi.parameter(self, "tau_dot0", "initial SEA torque rate z2(0)", "N.m/s", "fixed")
        self.max_internal_step = 1e-3
        fmi.parameter(self, "max_internal_step", "largest RK4 substep", "s", "fixed")
        self.U_eq, self.tau_D = 0.0, 0.0
        fmi.input_(self, "U_eq", "SEA control input U_eq (Eq. 22)", "m/s2")
        fmi.input_(self, "tau_D", "disturbance torque tau_D (Eq. 1)", "N.m")
        self._out = [0.0] * 7
        for i, (name, desc, unit) in enumerate((
                ("phi", "link angle phi = x1", "rad"),
                ("phi_dot", "link rate x2", "rad/s"),
                ("tau_sea", "SEA torque z1 = Delta/G (Eq. 24)", "N.m"),
                ("tau_sea_dot", "SEA torque rate z2 (Eq. 25)", "N.m/s"),
                ("delta", "spring deflection Delta = x_C - x_0 (Eq. 22)", "m"),
                ("L_sea", "SEA length (Eq. 10)", "m"),
                ("F_sea", "SEA force -k Delta (Eq. 7)", "N"))):
            fmi.output(self, name, desc, unit, index=i)
        self.x = None
        self.t = 0.0
        self._initialized = False
        self._pc = None

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.t = float(start_time)

    def _configure(self, keep_state=False):
        self._pc = fmi.plant_params(self).derived()
        if not self.max_internal_step > 0.0:
            raise ValueError(f"`max_internal_step` must be positive, got {self.max_internal_step!r}")
        if not keep_state and not self._initialized:
            self.x = core.initial_state(self._pc, self.phi0, self.phi_dot0, self.tau0, self.tau_dot0)

    def _refresh(self):
        self._out = list(core.outputs(self.x, self._pc))

    def _step(self, t, h):
        x = core.advance(self.x, (self.U_eq, self.tau_D), self._pc, t, h, self.max_internal_step)
        lever = math.sin(geometry.delta(self._pc, x[core.PHI]))
        if math.isfinite(lever) and lever <= 1e-3:   # non-finite states are reported by the caller
            lo = geometry.singular_angle(self._pc)
            self._fail(f"after the step to t={round(t + h, 12)!r} the link angle phi={x[core.PHI]:.6g} rad left the "
                       f"SEA's working range ({lo:.4f}, {lo + math.pi:.4f}) rad, where its lever arm "
                       "d6 d7 sin(delta)/L is positive")
            return False
        self.x = x
        self.t = t + h
        return True
