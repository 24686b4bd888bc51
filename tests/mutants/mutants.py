"""Hand-written mutants for tests/mutants/run.py.

Each mutant replaces every occurrence of ``old`` in ``file`` by ``new``; its
``group`` names the fast tests that must then fail. Patterns are short and
keyed on the formula, not on the surrounding code, so that they survive a
refactor that moves code around; one that no longer matches is reported as
"not found" (update it here), never counted as a kill.
"""

CORE = ["tests/test_formulas.py", "tests/test_geometry.py", "tests/test_plant.py",
        "tests/test_controller.py", "tests/test_params.py", "tests/test_reference.py"]
GROUPS = {
    "core": CORE,
    "robust": ["tests/test_longwalk.py"],
    "slaves": ["tests/test_slave_samples.py", "tests/test_slaves.py"],
    "compare": ["tests/test_compare.py"],
    "master": ["tests/test_master_loop.py", "tests/test_master.py", "tests/test_algorithms.py",
               "tests/test_fmi3_values.py", "tests/test_coupling.py", "tests/test_events.py"],
    "hil": ["tests/test_realtime.py", "tests/test_hil.py", "tests/test_interop.py"],
    "fmi3": ["tests/test_fmi3_builds.py", "tests/test_fmi3_chost.py"],
    "delay": ["tests/test_delay.py"],
    "benchmarks": ["tests/test_benchmarks.py"],
    "sequence": ["tests/test_run_settings_sequence.py"],
    "directional": ["tests/test_directional_python.py", "tests/test_directional.py"],
}

GEO = "src/legsea_core/geometry.py"
PLANT = "src/legsea_core/plant.py"
CTL = "src/legsea_core/controller.py"
PID = "src/legsea_core/pid.py"
REF = "src/legsea_core/reference.py"
PAR = "src/legsea_core/params.py"
FMI = "src/legsea_fmi/fmi2.py"
FMI3 = "src/legsea_fmi/fmi3.py"
COMMON = "src/legsea_fmi/common.py"
LYA = "src/legsea_core/lyapunov.py"
COMPS = "src/legsea_core/components.py"
ADA = "src/legsea_core/adaptation.py"
PRE = "src/legsea_core/prefilter.py"
CMP = "cosim/compare_tube.py"         # the tube, a signal's comparison
CMPREAD = "cosim/compare_read.py"     # reading result files
CLI = "cosim/cli_commands.py"         # cosim compare's options
INST = "cosim/instance.py"            # the instance: the one exchange path, step, read
EVENTS = "cosim/events.py"            # FMI 3 Event Mode
ALG = "cosim/algorithms.py"           # the algorithms
LOOP = "cosim/cosimulation.py"        # instantiate, initialize, the run loop
DRIVER = "cosim/driver.py"            # simulate
SSP = "cosim/ssp.py"                  # the system file's settings
RT = "cosim/realtime.py"              # real-time pacing
TYPES = "cosim/fmitypes.py"
APPROX = "cosim/approximation.py"     # input approximation
COUPLING = "cosim/coupling.py"        # implicit coupling
ADAPT = "cosim/adaptive.py"           # error-controlled steps
LINK = "src/bridge_fmu/legsea_bridge_link.py"
SHIM = "src/pyshim/legsea_pyshim_core.h"      # finding and loading libpython (FMI 2 and 3 shims)
SHIM3 = "src/pyshim/legsea_pyshim3.c"         # the FMI 3 shim's front end
CHOST = "cosim/chost/chost_common.h"           # what the two C hosts share
BRIDGE = "src/bridge_fmu/legsea_bridge_slave.py"
BENCH = "cosim/benchmarks/models.py"             # the benchmark FMUs' declarations
BENCHGEN = "cosim/benchmarks/__init__.py"        # their modelDescription and C header
LTI = "cosim/benchmarks/lti_fmu.c"               # their one C source
EXACT = "cosim/benchmarks/analytic.py"
CSTEP = "src/legsea_core/complexstep.py"         # the complex-step twin's functions
DERIV = "src/legsea_fmi/derivatives.py"          # an instance's directional derivatives
SHIMSLAVES = "src/pyshim/legsea_pyshim_slaves.h"  # the Python slave behind each FMI instance


def _m(name, file, old, new, group):
    return dict(name=name, file=file, old=old, new=new, group=group)


MUTANTS = [
    # ------------------------------------------------------------------ geometry (Eqs. 2-4, 10, 24)
    _m("geo.L_sea.sign_d5", GEO, "(c.d4 * sb - c.d5 * cb))", "(c.d4 * sb + c.d5 * cb))", "core"),
    _m("geo.delta.sign_sigma", GEO, "d = phi + c.alpha + HALF_PI - c.sigma", "d = phi + c.alpha + HALF_PI + c.sigma", "core"),
    _m("geo.L2.sign", GEO, "(c.d6 * (c.d5 * cb - c.d4 * sb) - L1 * L1) / L", "(c.d6 * (c.d5 * cb - c.d4 * sb) + L1 * L1) / L", "core"),
    _m("geo.G2.factor_2", GEO, "* sd * sd - 2.0 * qd * nn)", "* sd * sd - 1.9 * qd * nn)", "core"),
    _m("geo.G1.power", GEO, "G1 = kappa * nn / (sd * sd)", "G1 = kappa * nn / sd", "core"),
    _m("geo.Gtime.phi_dot_squared", GEO, "g2 * phi_dot * phi_dot + g1 * phi_ddot", "g2 * phi_dot + g1 * phi_ddot", "core"),
    _m("geo.gravity.mass_ratio", GEO, "return (c.m / c.m_C)", "return (c.m_C / c.m)", "core"),
    _m("geo.sin_gamma.d7", GEO, "return c.d7 * sd / L", "return c.d6 * sd / L", "core"),
    _m("geo.G.sign", GEO, "kappa = -1.0 / (c.k * c.d6 * c.d7)", "kappa = 1.0 / (c.k * c.d6 * c.d7)", "core"),
    # ------------------------------------------------------------------ plant (Eqs. 7, 9, 10, 22-25, 28, RK4)
    _m("plant.rhs.tau_D_sign", PLANT, "sphi + u[1] + tau) / c.J", "sphi - u[1] + tau) / c.J", "core"),
    _m("plant.rhs.damping_index", PLANT, "(-c.D * w - c.m", "(-c.D * phi - c.m", "core"),
    _m("plant.rhs.F_R_sign", PLANT, "u_eq - fr_over_mc - c.zeta", "u_eq + fr_over_mc - c.zeta", "core"),
    _m("plant.rhs.zeta_index", PLANT, "c.zeta * dld - c.omega2 * dl", "c.zeta * dl - c.omega2 * dl", "core"),
    _m("plant.rhs.tau_sign", PLANT, "tau = -c.k * dl * arm", "tau = c.k * dl * arm", "core"),
    _m("plant.rhs.mass_ratio", PLANT, "fr_over_mc = (c.m / c.m_C)", "fr_over_mc = (c.m_C / c.m)", "core"),
    _m("plant.rk4.stage_index", PLANT, "(x0 + h2 * b0, x1 + h2 * b1", "(x0 + h2 * b0, x1 + h2 * a1", "core"),
    _m("plant.rk4.last_stage_half", PLANT, "rhs(t + h, (x0 + h * c0", "rhs(t + h, (x0 + h2 * c0", "core"),
    _m("plant.rk4.weight", PLANT, "x1 + h6 * (a1 + 2.0 * b1", "x1 + h6 * (a1 + 1.0 * b1", "core"),
    _m("plant.outputs.tau_dot_sign", PLANT, "(dld - tau * g1 * w) / g0", "(dld + tau * g1 * w) / g0", "core"),
    _m("plant.outputs.F_sea_sign", PLANT, "dl, L, -c.k * dl)", "dl, L, c.k * dl)", "core"),
    _m("plant.initial_state.rate", PLANT, "tau_dot0 * g0 + tau0 * g1 * phi_dot0", "tau_dot0 * g0 + tau0 * g1", "core"),
    _m("plant.advance.substep", PLANT, "h = step / n", "h = step / (n + 1)", "core"),
    _m("plant.substeps.floor", PLANT, "int(math.ceil(n - 1e-9))", "int(math.floor(n + 0.5))", "core"),
    # ------------------------------------------------------------------ controller (Eqs. 28, 30, 34, 35, 39, 40, 45, 54, 55, 58)
    _m("ctl.Gdd.x2_squared", CTL, "Gdd = G2 * x2 * x2 + G1 * x2dot", "Gdd = G2 * x2 + G1 * x2dot", "core"),
    _m("ctl.Gd.rate", CTL, "    Gd = G1 * x2\n", "    Gd = G1 * x1\n", "core"),
    _m("ctl.kernel.G1_G2_swapped", CTL, "L, _, _, sd, _, G0, G1, G2 = kernel(c, x1, 2, m)", "L, _, _, sd, _, G0, G2, G1 = kernel(c, x1, 2, m)", "core"),
    _m("ctl.grav.sin", CTL, "grav = gravity_term(c, sx, L, sd)", "grav = gravity_term(c, cx, L, sd)", "core"),
    _m("ctl.f2_30.grav_sign", CTL, "c.zeta * Gd) - grav) / G0", "c.zeta * Gd) + grav) / G0", "core"),
    _m("ctl.f2_30.zeta_sign", CTL, "(2.0 * Gd + c.zeta * G0)", "(2.0 * Gd - c.zeta * G0)", "core"),
    _m("ctl.f2_55.factor_2", CTL, "f2 = (-2.0 * z2 * Gd", "f2 = (-z2 * Gd", "core"),
    _m("ctl.U58.z1_term_sign", CTL, "p.k2 * (z2 - v_1) - (z1 - v_x))", "p.k2 * (z2 - v_1) + (z1 - v_x))", "core"),
    _m("ctl.U58.k2", CTL, "p.k2 * (z2 - v_1)", "p.k1 * (z2 - v_1)", "core"),
    _m("ctl.v1_54.factor_2", CTL, "v_x_d - 2.0 * sig * Lam", "v_x_d - 1.0 * sig * Lam", "core"),
    _m("ctl.v1dot.index", CTL, "p.k1 * (z2 - v_x_d)", "p.k1 * (z2 - v_x)", "core"),
    _m("ctl.vxdd.factor_2", CTL, "+ 2.0 * (kx1_d * x2", "+ 1.0 * (kx1_d * x2", "core"),
    _m("ctl.vx35.theta2_sign", CTL, "kr * r + t1 * sx + t2\n", "kr * r + t1 * sx - t2\n", "core"),
    _m("ctl.law45.Kx1_index", CTL, "-(gx11 * x1 + gx12 * x2) * sa", "-(gx11 * x1 + gx12 * x1) * sa", "core"),
    _m("ctl.law45.Kr_sign", CTL, "kr_d = -gr * r * sa", "kr_d = gr * r * sa", "core"),
    _m("ctl.law45.Theta_regressor", CTL, "t1_d = -(gt11 * sx", "t1_d = -(gt11 * cx", "core"),
    _m("ctl.sig.PB_swap", CTL, "sig = PB0 * e1 + PB1 * e2", "sig = PB1 * e1 + PB0 * e2", "core"),
    _m("ctl.sig_dot.sign", CTL, "PB0 * (x2 - xmd1)", "PB0 * (x2 + xmd1)", "core"),
    _m("ctl.refmodel34.index", CTL, "xmd2 = a21 * xm1 + a22 * xm2", "xmd2 = a21 * xm2 + a22 * xm1", "core"),
    _m("ctl.x2dot.gravity_sign", CTL, "(-c.D * x2 - mgd * sx + z1) / c.J", "(-c.D * x2 + mgd * sx + z1) / c.J", "core"),
    _m("ctl.x2ddot.input", CTL, "mgd * cx * x2 + z2) / c.J", "mgd * cx * x2 + z1) / c.J", "core"),
    _m("ctl.filter.gain", CTL, "h / (p.derivative_tau + h)", "h / p.derivative_tau", "core"),
    _m("ctl.difference.divide", CTL, "raw = (x2 - s[MEM_X2]) / h", "raw = (x2 - s[MEM_X2]) * h", "core"),
    _m("ctl.step.filter_pending", CTL, "new[FILT_PENDING] = ev.x2dot", "new[FILT_PENDING] = 0.0", "core"),
    _m("ctl.latch.index", CTL, "new[MEM_X2] = previous_inputs[X2]", "new[MEM_X2] = previous_inputs[X1]", "core"),
    _m("ctl.lyapunov.trace", LYA, "[b, a + d, c]", "[b, a - d, c]", "core"),
    _m("ctl.lyapunov.offdiag_half", LYA, "-0.5 * (Q[0][1] + Q[1][0])", "-1.0 * (Q[0][1] + Q[1][0])", "core"),
    _m("ctl.constants.PB_index", CTL, "PB=(P[0][1], P[1][1])", "PB=(P[0][0], P[1][1])", "core"),
    _m("ctl.constants.Lambda", CTL, "Lam=1.0 / nominal.J", "Lam=1.0 / nominal.m", "core"),
    # ------------------------------------------------------------------ PID
    _m("pid.Kd_angle.rate", PID, "p.Kd_angle * ed", "p.Kd_angle * e", "core"),
    _m("pid.k_u.omega2", PID, "k_u = G(c, x1) * c.omega2", "k_u = G(c, x1)", "core"),
    _m("pid.Kd_torque.sign", PID, "- p.Kd_torque * z2)", "+ p.Kd_torque * z2)", "core"),
    _m("pid.antiwindup.angle", PID, "ia = 0.0 if (raw != tau_ref and e * raw > 0) else e", "ia = e", "core"),
    _m("pid.antiwindup.torque", PID, "it = 0.0 if (sat_dir != 0 and (k_u * et) * sat_dir > 0) else et", "it = et", "core"),
    _m("pid.track.target", PID, "th, thd = xm1, xm2", "th, thd = r, rd", "core"),
    _m("pid.limit.tau", PID, "tau_ref = max(-p.tau_max, min(p.tau_max, raw))", "tau_ref = raw", "core"),
    _m("pid.ff.gravity", PID, "p.gravity_ff * tau_grav", "tau_grav", "core"),
    # ------------------------------------------------------------------ reference
    _m("ref.fourier.angle_addition", REF, "cs * c1 - sn * s1", "cs * c1 + sn * s1", "core"),
    _m("ref.fourier.rddot_power", REF, "thdd += -wn * wn * (a * cs + b * sn)", "thdd += -wn * (a * cs + b * sn)", "core"),
    _m("ref.fourier.scale", REF, "k = p.scale * DEG", "k = DEG", "core"),
    _m("ref.spline.rhs_factor", REF, "rhs = 6.0 * (", "rhs = 3.0 * (", "core"),
    _m("ref.spline.slope_sign", REF, "(-(3 * a * a - 1) * ms[i]", "((3 * a * a - 1) * ms[i]", "core"),
    _m("ref.spline.curvature_index", REF, "ydd = a * ms[i] + b * ms[i + 1]", "ydd = a * ms[i] + a * ms[i + 1]", "core"),
    _m("ref.table.hold_start", REF, "return ys[0], 0.0, 0.0", "return ys[1], 0.0, 0.0", "core"),
    # ------------------------------------------------------------------ params
    _m("params.d6.d3_dropped", PAR, "math.hypot(self.d1, self.d2 + self.d3)", "math.hypot(self.d1, self.d2)", "core"),
    _m("params.sigma.swapped", PAR, "math.atan2(self.d5, self.d4)", "math.atan2(self.d4, self.d5)", "core"),
    _m("params.J.lever", PAR, "J=self.m * self.d3 ** 2", "J=self.m * self.d2 ** 2", "core"),
    _m("params.m_C.default", PAR, "m_C = self.m_C if self.m_C is not None else self.m", "m_C = self.m", "core"),
    _m("params.validate.m_positive", PAR, 'positive=name not in ("D", "g")', 'positive=name not in ("D", "g", "m")', "core"),
    _m("params.validate.hurwitz", PAR, "a[0][0] + a[1][1] < 0.0", "a[0][0] + a[1][1] < 10.0", "core"),
    _m("params.validate.spd_det", PAR, "m[0][0] * m[1][1] - m[0][1] * m[1][0] > 0.0", "True", "core"),
    _m("params.check.nonnegative", PAR, "if nonnegative and value < 0.0:", "if nonnegative and value < -1.0:", "core"),
    _m("params.check.finite", PAR, "if not math.isfinite(value):", "if False:", "core"),
    _m("params.validate.degenerate", PAR, "< 1e-9:", "< -1.0:", "core"),
    _m("params.validate.k2", PAR, '_check_number("k2", self.k2, positive=True)', '_check_number("k2", self.k2)', "core"),
    _m("ref.table.strictly_increasing", REF, "if i and not times[i] > times[i - 1]:", "if i and times[i] < times[i - 1]:", "core"),
    _m("ref.table.finite_values", REF, "if not (math.isfinite(times[i]) and math.isfinite(values[i])):", "if not math.isfinite(times[i]):", "core"),
    _m("cmp.reader.first_column", CMPREAD, 'if first_col.lower() != "time":', "if False:", "compare"),
    # ------------------------------------------------------------------ slaves (legsea_fmi and the slave modules)
    # ------------------------------------------------------------------ robust laws and tracking mode (docs/robust.md)
    _m("ada.sigma.sign", ADA, "d = [d[i] - leak[i] for i in range(5)]", "d = [d[i] + leak[i] for i in range(5)]", "robust"),
    _m("ada.emod.abs", ADA, "w = rb.sigma + rb.nu * m.fabs(s)", "w = rb.sigma + rb.nu * s", "robust"),
    _m("ada.theta0.ignored", ADA, "dev = [theta[i] - rb.theta0[i] for i in range(5)]", "dev = [theta[i] for i in range(5)]", "robust"),
    _m("ada.deadzone.offset", ADA, "        return s - g0, s_d", "        return s, s_d", "robust"),
    _m("ada.projection.direction", ADA, "(theta[i] >= rb.hi[i] and d[i].real > 0.0)", "(theta[i] >= rb.hi[i] and d[i].real < 0.0)", "robust"),
    _m("ada.clip.bounds", ADA, "min(rb.hi[i], max(rb.lo[i], theta[i]))", "max(rb.lo[i], theta[i])", "robust"),
    _m("pre.command.a1", PRE, "(r_dd + a1 * r_d + a0 * r) / b", "(r_dd + a0 * r_d + a1 * r) / b", "robust"),
    _m("pre.command.rate", PRE, "(r_ddd + a1 * r_dd + a0 * r_d) / b", "(r_ddd + a1 * r_dd) / b", "robust"),
    # the slaves are ComponentSlave (src/legsea_fmi) over the declarations (src/legsea_core/components.py);
    # the behaviour both FMI versions share is src/legsea_fmi/common.py, mutated here through the FMI 2 FMUs
    _m("slave.output_index_shift", COMMON, "        return float(self._ev[0][i])", "        return float(self._ev[0][i - 1])", "slaves"),
    _m("slave.state.internal_not_saved", COMMON, '"state": copy.deepcopy(self.state)', '"state": None', "slaves"),
    _m("slave.inputs_not_stale", COMMON, "            self._ev_inputs_stale = True", "            pass", "slaves"),
    _m("slave.feedthrough_ignored", COMMON, "(self._ev_inputs_stale and self._direct[i])", "(self._ev_inputs_stale and False)", "slaves"),
    _m("slave.new_sample_hook", COMMON, "                self.state = latch(self.state, list(self._u))", "                pass", "slaves"),
    _m("slave.error_still_steps", COMMON, "{self.error}\")\n            return False", "{self.error}\")\n            return True", "slaves"),
    _m("slave.step_rejected_ok", COMMON, "            self._fail(str(exc))\n            return False", "            self._fail(str(exc))\n            return True", "slaves"),
    _m("slave.modelstructure_dependencies", COMMON, "deps = sorted(key[i] for i in self._dependencies.get(s.name, ()))",
       "deps = []", "slaves"),
    _m("slave.non_finite_passes", COMMON, "            if not math.isfinite(v):", "            if math.isnan(v) and False:", "slaves"),
    _m("slave.experiment_not_checked", COMMON, "        if check is not None and self.error is None", "        if False and check is not None", "slaves"),
    _m("slave.fmi2.stop_time_dropped", FMI, 'self._exit_initialization(getattr(self, "_stop", None))', "self._exit_initialization(None)", "slaves"),
    _m("slave.fmi2.error_not_logged", FMI, "self.log(message, Fmi2Status.error)", "self.log(message, Fmi2Status.warning)", "slaves"),
    # the FMI 3 adapter (src/legsea_fmi/fmi3.py), through its built FMUs (its tests compare them with the
    # FMI 2 builds, so a mutant of the shared behaviour changes both alike: those are the slaves group's)
    # the ModelStructure is written once (common.py, _structure) and keyed per version: FMI 3 by value reference
    _m("fmi3.modelstructure_keyed_by_index", FMI3, "structure = self._structure(vr)",
       "structure = self._structure({n: i + 1 for i, n in enumerate(vr)})", "fmi3"),
    _m("fmi3.start_time_not_checked", FMI3, "        if current_time != self.time:", "        if False:", "fmi3"),
    _m("fmi3.float64_not_served", FMI3, "        return self._get_values(vrs)", "        return [0.0 for _ in vrs]", "fmi3"),
    _m("fmi3.inputs_not_set", FMI3, "        self._set_values(vrs, values)", "        pass", "fmi3"),
    # the FMI 3 shim (src/pyshim): libpython loaded without global symbols, so pythonfmu3's library
    # cannot resolve the Python C API; the reason not logged at instantiation
    _m("fmi3.shim_libpython_local", SHIM, "py = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);", "py = dlopen(lib, RTLD_NOW | RTLD_LOCAL);", "fmi3"),
    _m("fmi3.shim_problem_not_logged", SHIM3, 'if (!ok) log(env, fmi3Error, "logStatusError", text);', "if (!ok) (void)0;", "fmi3"),
    _m("slave.plant.singularity_check", "src/legsea_core/components.py", "lever <= 1e-3", "lever <= -1e-3", "slaves"),
    # ------------------------------------------------------------------ comparison (cosim/compare.py, cli)
    _m("cmp.dt.min", CMP, "dt = max(tol.atol_t, tol.rtol_t", "dt = min(tol.atol_t, tol.rtol_t", "compare"),
    _m("cmp.dy.abs_rmax", CMP, "max(rmax - rmin, abs(rmin), tol.nominal)", "max(rmax - rmin, abs(rmax), tol.nominal)", "compare"),
    _m("cmp.dy.no_abs_rmin", CMP, "max(rmax - rmin, abs(rmin), tol.nominal)", "max(rmax - rmin, tol.nominal)", "compare"),
    _m("cmp.dy.atol_ignored", CMP, "dy = max(tol.atol_y, ", "dy = max(0.0, ", "compare"),
    _m("cmp.envelope.knots_ignored", CMP, "np.maximum(np.maximum(ra, rb), kmax) + dy", "np.maximum(ra, rb) + dy", "compare"),
    _m("cmp.envelope.lower_sign", CMP, "np.minimum(np.minimum(ra, rb), kmin) - dy", "np.minimum(np.minimum(ra, rb), kmin) + dy", "compare"),
    _m("cmp.envelope.one_sided", CMP, "b = np.clip(t + dt, t_ref[0], t_ref[-1])", "b = np.clip(t, t_ref[0], t_ref[-1])", "compare"),
    _m("cmp.error.upper_only", CMP, "err = np.maximum(0.0, y - upper) + np.maximum(0.0, lower - y)", "err = np.maximum(0.0, y - upper)", "compare"),
    _m("cmp.window.upper_ignored", CMP, "hi = np.inf if hi_w is None else hi_w", "hi = np.inf", "compare"),
    _m("cmp.window.lower_ignored", CMP, "lo = -np.inf if lo_w is None else lo_w", "lo = -np.inf", "compare"),
    _m("cmp.window.exclusive", CMP, "m = (t_ref >= lo) & (t_ref <= hi)", "m = (t_ref > lo) & (t_ref < hi)", "compare"),
    _m("cmp.coverage.start", CMP, "t_test[0] > t_ref[0] + dt", "t_test[0] > t_ref[0] + 100 * dt", "compare"),
    _m("cmp.coverage.end", CMP, "t_test[-1] < t_ref[-1] - dt", "t_test[-1] < t_ref[-1] - 100 * dt", "compare"),
    _m("cmp.max_error_time.always", CMP, "float(t[k]) if res.violations else None", "float(t[k])", "compare"),
    _m("cmp.integrated.half", CMP, "np.sum(0.5 * (err[1:] + err[:-1])", "np.sum((err[1:] + err[:-1])", "compare"),
    _m("cmp.per_signal.first_wins", CMP, "            tol = t\n", "            tol = t\n            break\n", "compare"),
    _m("cmp.nominals.ignored", CMP, "max(tol.nominal, abs(nominals[name]))", "tol.nominal", "compare"),
    _m("cmp.reader.separator", CMPREAD, 'sep = ";" if head.count(";") > head.count(",") else ","', 'sep = ","', "compare"),
    _m("cmp.reader.libcosim_stamp", CMPREAD, r'r"_\d{8}_\d{6}_\d+$"', r'r"_\d{9}_\d{6}_\d+$"', "compare"),
    _m("cmp.reader.libcosim_strings", CMPREAD, "df = df[[c for c in df.columns if pd.api.types.is_numeric_dtype(df[c])]]", "pass", "compare"),
    _m("cmp.reader.rename_ignored", CMPREAD, "    df = df.rename(columns=dict(mapping))\n", "    df = df\n", "compare"),
    _m("cmp.reader.folder_time_check", CMPREAD, "rtol=0, atol=1e-9)", "rtol=0, atol=1e9)", "compare"),
    _m("cmp.reader.time_decreasing", CMPREAD, "if np.any(np.diff(t) < 0):", "if False:", "compare"),
    _m("cmp.cli.map_direction", CLI, "mapping[k.strip()] = v.strip()", "mapping[v.strip()] = k.strip()", "compare"),
    _m("cmp.cli.exit_fail", CLI, "return 0 if c.passed else 1", "return 0", "compare"),
    _m("cmp.cli.window_upper", CLI, "float(hi) if hi.strip() else None)", "None)", "compare"),
    # ------------------------------------------------------------------ master (cosim/master.py)
    _m("master.time_grid", LOOP, "t, hk = start + k * h, h\n", "t, hk = start + (k + 1) * h, h\n", "master"),
    _m("master.offset_dropped", INST, "f * seq[si].values[so] + o", "f * seq[si].values[so]", "master"),
    _m("master.factor_dropped", INST, "f * seq[si].values[so] + o", "seq[si].values[so] + o", "master"),
    _m("master.status_error_ignored", INST, "if st > 1:", "if st > 3:", "master"),
    _m("master.jacobi_is_gauss_seidel", DRIVER, "make(name, algorithm_options)", "make('gauss-seidel', algorithm_options)", "master"),
    _m("master.gauss_seidel_is_jacobi", DRIVER, "make(name, algorithm_options)", "make('jacobi', algorithm_options)", "master"),
    _m("master.jacobi_steps_before_exchange", ALG, "            for inst in seq:\n                inst.set_inputs(seq, t)\n        for inst in seq:\n            inst.step(t, h)",
       "            for inst in seq:\n                inst.step(t, h)\n        for inst in seq:\n            inst.set_inputs(seq, t)", "master"),
    _m("master.record_every", LOOP, "(done % every == 0)", "(done % every == 1)", "master"),
    _m("master.record_time", LOOP, "self.t = start + done * h", "self.t = start + k * h", "master"),
    _m("master.step_counter", LOOP, "                done = k + 1\n", "                done = k\n", "master"),
    _m("master.variable_step_overshoots", LOOP, "h_max = target - t", "h_max = target - t + 0.1", "master"),
    _m("master.init_propagation", LOOP, "for _ in range(len(seq)):", "for _ in range(0):", "master"),
    _m("master.init_log_check", LOOP, "if any(s >= 3 for s, _ in inst.logs):", "if False:", "master"),
    _m("master.wiring_output_index", LOOP, "src.out_index[con.start_connector]", "src.out_index[con.start_connector] - 1", "master"),
    _m("master.float32_read_as_integer", TYPES, '"Float32": c.c_float,', '"Float32": c.c_int32,', "master"),
    _m("master.lagrange_slope", APPROX, "l0, l1, l2 = a[0] * a[1] / den, (a[0] + a[1]) / den, 2.0 / den",
       "l0, l1, l2 = a[0] * a[1] / den, (a[0] - a[1]) / den, 2.0 / den", "master"),
    _m("master.no_implicit_first_step", "cosim/algorithms.py", "if self.order == 2 and len(self.hist.times) == 1 and self._implicit_first_step(t, h):",
       "if False:", "master"),
    _m("master.no_implicit_first_step_jacobi", "cosim/algorithms.py",
       "if self.order == 2 and not self.hermite and len(self.hist.times) == 1 and self._implicit_first_step(t, h):",
       "if False:", "master"),
    _m("master.hermite_chain_rule_dropped", APPROX, "if any(si not in done for si, so, f, o in inst.inputs):\n                    continue\n                for d in range(1, q + 1):",
       "if True:\n                    pass\n                for d in range(0):", "master"),
    _m("master.newton_sign", COUPLING, "du = np.linalg.solve(grp[\"J\"], -np.asarray(r))", "du = np.linalg.solve(grp[\"J\"], np.asarray(r))", "master"),
    _m("master.divergence_unseen", COUPLING, "self._diverged(grp, t, r, it, \"diverges\")", "pass", "master"),
    _m("master.discard_not_retried", ADAPT, "if not exc.discarded:", "if True:", "master"),
    _m("master.doubling_estimate_ignored", ADAPT, "return self._norm([a - b for a, b in zip(small, big)], small) / (2.0 ** self.p - 1.0)",
       "return 0.0", "master"),
    _m("master.fmi3_labels_as_fmi2", INST, "self.fn = CALLS[self.fmi3]", "self.fn = CALLS[False]", "master"),

    _m("hil.pacing_early", RT, "deadline = w0[0] + (t - start) / factor", "deadline = w0[0] + (t - start) / factor - period", "hil"),
    _m("hil.overruns_not_counted", RT, "self.overruns += 1", "self.overruns += 0", "hil"),
    _m("hil.pacing_slow", RT, "deadline = w0[0] + (t - start) / factor", "deadline = w0[0] + (t - start) / factor * 1.05", "hil"),
    _m("hil.tolerance_doubled", RT, "            if lateness > tol:", "            if lateness > 2 * tol:", "hil"),
    _m("hil.no_spin", RT, "sleep(deadline - spin - now)", "sleep(deadline - now)", "hil"),
    _m("hil.lost_not_counted", LINK, "self.lost += 1", "self.lost += 0", "hil"),
    _m("hil.late_not_counted", LINK, "self.late += 1", "self.late += 0", "hil"),
    _m("hil.chost_hold_skips_the_last_row", CHOST, "while (row + 1 < in->n_rows &&", "while (row + 2 < in->n_rows &&", "hil"),
    # ------------------------------------------------------------------ the Python FMUs' directional derivatives
    _m("dd.complex_abs_wrong_sign", CSTEP, "    return -z if z.real < 0.0 else z", "    return z if z.real < 0.0 else -z", "directional"),
    _m("dd.seed_on_the_next_input", DERIV, "        du[i] += float(dv)", "        du[(i + 1) % len(du)] += float(dv)", "directional"),
    _m("dd.shim2_not_intercepted", "src/pyshim/legsea_pyshim.c",
       "    int rc = slaves_directional(c, u, nu, z, nz, dv, dz, &e, msg, sizeof msg);",
       "    int rc = slaves_directional(c, u, nu, z, nz, dv, dz, &e, msg, sizeof msg) * 0 - 1;", "directional"),
    _m("dd.shim3_not_intercepted", SHIM3,
       "        rc = slaves_directional(instance, unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity, &e, msg, sizeof msg);",
       "        rc = slaves_directional(instance, unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity, &e, msg, sizeof msg) * 0 - 1;",
       "directional"),
    _m("dd.slave_kept_after_free", SHIMSLAVES, "        py.DecRef(e->slave);\n        py.Release(g);\n    }\n    free(e);",
       "        py.Release(g);\n    }\n    free(e);", "directional"),
    _m("dd.not_declared", "src/legsea_tools/build.py", "    return decl is not None and decl.directional is not None",
       "    return False", "directional"),
    _m("fmi3.chost_output_precision", CHOST, 'fprintf(fout, ",%.17g", vals[j]);', 'fprintf(fout, ",%.15g", vals[j]);', "fmi3"),
    _m("hil.shim_no_pythonhome", SHIM, 'setenv("PYTHONHOME", home, 0)', "(void)0", "hil"),
    _m("hil.welcome_only_at_exit", BRIDGE, "if not self._initialized and self._net is None and self.error is None:",
       "if False:", "hil"),
    # ------------------------------------------------------------------ SampleDelay (docs/hil.md)
    _m("delay.no_shift", COMPS, "return [1.0] + list(s[1 + _N_DELAY:]) + [float(v) for v in u]",
       "return [1.0] + [float(v) for v in u] + [float(v) for v in u]", "delay"),
    _m("delay.outputs_not_shifted", COMPS, "return [1.0] + list(s[1 + _N_DELAY:]) + [float(v) for v in u]",
       "return [1.0] + list(s[1:1 + _N_DELAY]) + [float(v) for v in u]", "delay"),
    _m("delay.not_primed", COMPS, "return s if s[0] else _delay_primed(u_previous)", "return s", "delay"),
    _m("delay.no_initial_feedthrough", COMPS, "if s[0] else tuple(u)), None", "if s[0] else tuple(s[1:8])), None",
       "delay"),
    _m("delay.init_inputs_stale_ignored", COMMON, "(self._ev_inputs_stale and not self._initialized)", "(False)",
       "delay"),
    # ------------------------------------------------------------------ FMI 3 Event Mode (tests/test_events.py)
    _m("events.not_handled_after_step", INST, "if ev.value and st <= 1 and me.event_mode:", "if False:", "master"),
    _m("events.next_event_not_restored", EVENTS, "            self.next_event = state.next_event", "            pass", "master"),
    _m("events.next_event_not_announced", EVENTS, "return te if te is not None and te > t else None", "return None", "master"),
    # ------------------------------------------------------------------ what the master hands the FMUs, and when
    _m("sequence.values_after_init", LOOP, "if settable_instantiated(var):", "if not settable_instantiated(var):",
       "sequence"),
    _m("sequence.refresh_all_first_only", ALG, 'list(self.seq) if self.refresh == "all"',
       'list(self.seq)[:1] if self.refresh == "all"', "sequence"),
    _m("sequence.clock_sum_exact_step", LOOP, "advance(t, hk)", "advance(t, h)", "sequence"),
    _m("sequence.annotation_clock_ignored", SSP, '            spec.clock = s.get("clock")',
       "            pass", "sequence"),
    # ------------------------------------------------------------------ coupling benchmarks (docs/benchmarks.md)
    _m("bench.s1_spring_sign", BENCH, '(v, x): f"-{k}/{m}"', '(v, x): f"{k}/{m}"', "benchmarks"),
    _m("bench.s2_feedthrough_not_declared", BENCHGEN, "known = set(o.C) | set(o.D)", "known = set(o.C)", "benchmarks"),
    _m("bench.wheel_suspension_stiffness", BENCH, '("v_w", "x_w"): "-(k_w + k_c)/m_w"', '("v_w", "x_w"): "-(k_w - k_c)/m_w"',
       "benchmarks"),
    _m("bench.springs_coupling_energy", BENCH, '(f"u{j}", f"u{j}"): "k12"', '(f"u{j}", f"u{j}"): "0.5*k12"', "benchmarks"),
    _m("bench.taylor_coefficient", LTI, "term[i] /= k;", "term[i] /= k + 1;", "benchmarks"),
    _m("bench.input_polynomial_half", LTI, "h * (s->u[j][1] + 0.5L * h * s->u[j][2])", "h * (s->u[j][1] + h * s->u[j][2])",
       "benchmarks"),
    _m("bench.input_chain", LTI, "M[(iu1 + j) * NM + iu2 + j] = h;", "M[(iu1 + j) * NM + iu2 + j] = 0.5 * h;", "benchmarks"),
    _m("bench.energy_second_derivative", LTI, "acc += z1[i] * q * z1[j] + z[i] * q * z2[j];", "acc += z[i] * q * z2[j];",
       "benchmarks"),
    _m("bench.jacobian_D_sign", LTI, "*out = kx >= 0 ? s->C[i * NXa + kx] : s->D[i * NUa + ku];",
       "*out = kx >= 0 ? s->C[i * NXa + kx] : -s->D[i * NUa + ku];", "benchmarks"),
    _m("bench.state_not_restored", LTI, "    k->s = *(state_t *)state;\n",
       "    { double x0 = k->s.x[0]; k->s = *(state_t *)state; k->s.x[0] = x0; }\n", "benchmarks"),
    _m("bench.discard_limit", LTI, "if (h > s->p[VR_H_MAX - VR_P])", "if (h > 2 * s->p[VR_H_MAX - VR_P])", "benchmarks"),
    _m("bench.derivatives_not_reset", LTI, "u[1] = u[2] = 0.0;", "(void)0;", "benchmarks"),
    _m("bench.exact_dualmass_c2", EXACT, "-(c1 + c2) / m1, k2 / m1, c2 / m1]", "-(c1 + c2) / m1, k2 / m1, -c2 / m1]",
       "benchmarks"),
    _m("bench.exact_quartercar_road", EXACT, "b = np.array([0.0, kw * z / mw, 0.0, 0.0])",
       "b = np.array([0.0, kw * z / mc, 0.0, 0.0])", "benchmarks"),
]
