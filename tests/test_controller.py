import math

import pytest

from legsea_core import controller as ctl
from legsea_core import plant as pl
from legsea_core.params import ControllerParams, PlantParams, ReferenceParams
from legsea_core.reference import fourier


def test_lyapunov_solution_for_Q_diag_3_1():
    P = ctl.solve_lyapunov(((0.0, 1.0), (-6.0, -4.0)), ((3.0, 0.0), (0.0, 1.0)))
    assert P[0][0] == pytest.approx(17 / 8, rel=1e-12) and P[0][1] == pytest.approx(1 / 4, rel=1e-12)
    assert P[1][1] == pytest.approx(3 / 16, rel=1e-12)


def test_printed_P_is_not_a_lyapunov_solution():
    # paper's P = [[3/8, 1/4], [1/4, 3/16]] gives an indefinite Q (docs/model.md)
    A = ((0.0, 1.0), (-6.0, -4.0))
    P = ((3 / 8, 1 / 4), (1 / 4, 3 / 16))
    Q = [[-sum(A[k][i] * P[k][j] + P[i][k] * A[k][j] for k in range(2)) for j in range(2)] for i in range(2)]
    assert Q == [[pytest.approx(3.0, rel=1e-12), pytest.approx(1.75, rel=1e-12)], [pytest.approx(1.75, rel=1e-12), pytest.approx(1.0, rel=1e-12)]]
    assert Q[0][0] * Q[1][1] - Q[0][1] ** 2 < 0
    # ... but its P B equals the solution's, which is all Eqs. (45), (54) use
    assert ctl.constants(ControllerParams(P=((17 / 8, 1 / 4), (1 / 4, 3 / 16)))).PB == (1 / 4, 3 / 16)


def test_zero_error_means_zero_adaptation():
    cc = ctl.constants(ControllerParams(xm0=(0.3, 0.1)))
    s = ctl.initial_state(cc.params)
    u = [0.4, 0.0, 0.0, 0.3, 0.1, 0.2, 0.0]     # X = Xm exactly
    ev = ctl.evaluate(cc, s, u, 1e-3)
    assert ev.out.e1 == 0.0 and ev.out.e2 == 0.0
    assert ev.dstate[2:] == (0.0, 0.0, 0.0, 0.0, 0.0)
    s1 = ctl.step(cc, s, u, 1e-3)
    assert s1[ctl.KX1:ctl.TH2 + 1] == s[ctl.KX1:ctl.TH2 + 1]


def test_reference_model_euler_step_eq34():
    cc = ctl.constants(ControllerParams(xm0=(0.1, -0.2)))
    s = ctl.initial_state(cc.params)
    u = [0.5, 0, 0, 0, 0, 0, 0]
    s1 = ctl.step(cc, s, u, 1e-3)
    assert s1[ctl.XM1] == pytest.approx(0.1 + 1e-3 * (-0.2), rel=1e-12)
    assert s1[ctl.XM2] == pytest.approx(-0.2 + 1e-3 * (-6 * 0.1 - 4 * -0.2 + 6 * 0.5), rel=1e-12)


def test_adaptation_law_eq45_signs():
    cc = ctl.constants(ControllerParams())
    s = ctl.initial_state(cc.params)
    x1, x2, r = 0.2, 0.1, 0.3
    ev = ctl.evaluate(cc, s, [r, 0, 0, x1, x2, 0, 0], 1e-3)
    sig = 0.25 * x1 + 3 / 16 * x2          # e^T P B with Xm = 0
    assert ev.dstate[2] == pytest.approx(-4000 * x1 * sig, rel=1e-12)
    assert ev.dstate[3] == pytest.approx(-50 * x2 * sig, rel=1e-12)
    assert ev.dstate[4] == pytest.approx(-2000 * r * sig, rel=1e-12)
    assert ev.dstate[5] == pytest.approx(-50 * math.sin(x1) * sig, rel=1e-12)
    assert ev.dstate[6] == pytest.approx(-50 * sig, rel=1e-12)


def _flow(cc, pc, s, x, t, U, eps):
    """Advance plant (RK4, U held), controller state and reference by eps along the nominal flow."""
    ref = ReferenceParams()
    u = list(fourier(ref, t)) + list(pl.outputs(x, pc)[:4])
    ev = ctl.evaluate(cc, s, u, 0.0)
    s1 = list(s)
    for i, d in enumerate(ev.dstate):
        s1[i] = s[i] + eps * d
    x1 = pl.advance(x, (U, 0.0), pc, t, eps, eps)
    u1 = list(fourier(ref, t + eps)) + list(pl.outputs(x1, pc)[:4])
    return ctl.evaluate(cc, s1, u1, 0.0), ev


def test_analytic_derivatives_of_v_x_and_v_1_match_the_flow():
    # nominal plant = simulated plant and tau_D = 0: v_x' and v_1' of the chain rule are exact
    cc = ctl.constants(ControllerParams(Kx0=(0.3, -0.1), Kr0=0.4, Theta0=(0.8, 0.05), xm0=(0.1, 0.2)))
    pc = PlantParams().derived()
    s = ctl.initial_state(cc.params)
    x = pl.initial_state(pc, 0.25, 0.4, 0.3, 1.0)
    t, U, eps = 0.13, 0.2, 1e-6
    ev_p, ev0 = _flow(cc, pc, s, x, t, U, eps)
    ev_m, _ = _flow(cc, pc, s, x, t, U, -eps)
    fd_vx = (ev_p.out.v_x - ev_m.out.v_x) / (2 * eps)
    fd_v1 = (ev_p.out.v_1 - ev_m.out.v_1) / (2 * eps)
    assert ev0.v_x_dot == pytest.approx(fd_vx, rel=1e-5)
    assert ev0.v_1_dot == pytest.approx(fd_v1, rel=1e-4)


def test_f2_of_eq30_is_the_plant_torque_acceleration():
    # z1'' = f2(X2) + U/G with f2 of Eq. (30), taken from the plant simulation (Eq. 22)
    cc = ctl.constants(ControllerParams())
    pc = PlantParams().derived()
    x = pl.initial_state(pc, 0.25, 0.4, 0.3, 1.0)
    U, h = 0.7, 1e-5
    z = [pl.outputs(pl.advance(x, (U, 0.0), pc, 0.0, dt, dt) if dt else x, pc).tau_sea
         for dt in (-h, 0.0, h)]
    z_dd = (z[2] - 2 * z[1] + z[0]) / (h * h)
    y = pl.outputs(x, pc)
    ev = ctl.evaluate(cc, ctl.initial_state(cc.params), [0, 0, 0, y.phi, y.phi_dot, y.tau_sea, y.tau_sea_dot], 0.0)
    from legsea_core.geometry import G
    assert ev.f2 + U / G(pc, y.phi) == pytest.approx(z_dd, rel=1e-4)
    # Eq. (55) drops the zeta terms: it differs by -zeta (z2 G + z1 G') / G
    ev55 = ctl.evaluate(ctl.constants(ControllerParams(f2_mode="eq55")), ctl.initial_state(cc.params),
                        [0, 0, 0, y.phi, y.phi_dot, y.tau_sea, y.tau_sea_dot], 0.0)
    assert ev55.f2 != pytest.approx(ev.f2, rel=1e-3)


def test_difference_mode_estimates_phi_ddot_from_the_previous_sample():
    cc = ctl.constants(ControllerParams(derivative_mode="difference"))
    s = ctl.latch(ctl.initial_state(cc.params), [0, 0, 0, 0.1, 0.5, 0, 0])
    ev = ctl.evaluate(cc, s, [0, 0, 0, 0.1, 0.52, 0.0, 0], 1e-3)
    assert ev.x2dot == pytest.approx(20.0, rel=1e-12)
    cc_m = ctl.constants(ControllerParams(derivative_mode="model"))
    ev_m = ctl.evaluate(cc_m, s, [0, 0, 0, 0.1, 0.52, 0.0, 0], 1e-3)
    assert ev_m.x2dot == pytest.approx((-0.5 * 0.52 - 2 * 9.81 * 0.0525 * math.sin(0.1)) / (2 * 0.0525 ** 2), rel=1e-12)


def test_filtered_mode_low_passes_the_difference():
    cc = ctl.constants(ControllerParams(derivative_mode="filtered", derivative_tau=0.004))
    s = ctl.latch(ctl.initial_state(cc.params), [0, 0, 0, 0.0, 0.0, 0, 0])
    ev = ctl.evaluate(cc, s, [0, 0, 0, 0.0, 0.02, 0, 0], 1e-3)
    assert ev.x2dot == pytest.approx(0.2 * 20.0, rel=1e-12)  # a = h / (tau + h) = 0.2, previous filter state 0


# ---------------------------------------------------------------- a tiny last step

N_TINY = 120          # 1 ms samples before the remnant step
TINY = 1e-13          # the remnant a host's accumulated time leaves (OMSimulator does)


def _drive(set_inputs, get_u, do_step, n=N_TINY, h=1e-3, last_x2_error=0.0):
    """Gauss-Seidel-like loop of a controller (through its FMI-style calls) on the in-process plant,
    then one step of TINY. Returns (inputs fed, U_eq after each sample, U after the tiny step,
    U at the sample after it)."""
    pc = PlantParams().derived()
    ref = ReferenceParams()
    x = pl.initial_state(pc, 0.25, 0.0, 0.3, 0.0)
    fed, us = [], []
    t = 0.0

    def sample(t, err=0.0):
        y = pl.outputs(x, pc)
        u = list(fourier(ref, t)) + [y.phi, y.phi_dot + err, y.tau_sea, y.tau_sea_dot]
        set_inputs(u)
        fed.append(u)
        return get_u()

    for k in range(n + 1):
        t = k * h
        U = sample(t)
        us.append(U)
        step = h if k < n else TINY
        x = pl.advance(x, (U, 0.0), pc, t, step, 1e-3)
        do_step(t, step)
    after_step = get_u()          # outputs served after the tiny step, before new inputs
    after_sample = sample(n * h + TINY, last_x2_error)
    return fed, us, after_step, after_sample


def _law_with_x2dot(cc, s, u, x2dot):
    """U_eq of Eq. (58) at state s and inputs u with phi'' = x2dot, built by hand: a previous sample
    1 ms back whose backward difference is exactly x2dot (up to rounding)."""
    s1 = list(s)
    s1[ctl.MEM_X2], s1[ctl.MEM_VALID], s1[ctl.DT] = u[ctl.X2] - x2dot * 1e-3, 1.0, 1e-3
    return ctl.evaluate(cc, s1, u, 1e-3).out.U_eq


def _python_slave(reals=(), strings=()):
    from conftest import load_slave
    mod = load_slave("src/controller_fmu/legsea_mrac_slave.py")
    s = mod.MracBacksteppingController(instance_name="tiny", resources=".")
    vr = {v.name: v.value_reference for v in s.vars.values()}
    s.setup_experiment(0.0, None, None)
    for name, value in reals:
        s.set_real([vr[name]], [value])
    for name, value in strings:
        s.set_string([vr[name]], [value])
    s.exit_initialization_mode()
    names = [vr[n] for n in ctl.INPUT_NAMES[:7]]
    return s, (lambda u: s.set_real(names, u)), (lambda: s.get_real([vr["U_eq"]])[0]), s.do_step


@pytest.mark.parametrize("mode", ["difference", "filtered"])
def test_a_tiny_last_step_holds_the_previous_derivative_python(mode):
    # dividing by the 1e-13 s step gave U_eq ~ 1e9; the guard (derivative_min_step) holds
    # the estimate of the last 1 ms sample and the divisor is the interval the two samples span
    slave, set_inputs, get_u, do_step = _python_slave(strings=[("derivative_mode", mode)])
    fed, us, after_step, after_sample = _drive(set_inputs, get_u, do_step)
    cc = ctl.constants(ControllerParams(derivative_mode=mode))
    s_end = slave.state                                   # after the tiny step, latched at the new sample
    held = s_end[ctl.FILT_X2DOT]
    # the held estimate is the one of the last 1 ms sample: for 'difference' by hand from the inputs fed
    if mode == "difference":
        assert held == pytest.approx((fed[-2][ctl.X2] - fed[-3][ctl.X2]) / 1e-3, rel=1e-9)
    want = _law_with_x2dot(cc, s_end, fed[-1], held)
    assert after_sample == pytest.approx(want, rel=1e-9, abs=1e-9)
    assert after_step == pytest.approx(_law_with_x2dot(cc, s_end, fed[-2], held), rel=1e-6, abs=1e-6)
    bound = 2.0 * max(abs(u) for u in us)                 # bounded: of the run's own size
    assert abs(after_step) < bound and abs(after_sample) < bound, (after_step, after_sample, bound)


@pytest.mark.parametrize("min_step", [1e-9, 0.0])
def test_the_guard_keeps_a_measurement_error_at_the_remnant_sample_from_being_divided_by_it(min_step):
    # with an exact plant the difference over 1e-13 s is still phi'' to rounding; a measurement error
    # of 1e-9 rad/s at that sample (a solver's tolerance, sensor noise) would be amplified 1e13 times
    slave, set_inputs, get_u, do_step = _python_slave(reals=[("derivative_min_step", min_step)])
    _, us, _, after_sample = _drive(set_inputs, get_u, do_step, last_x2_error=1e-9)
    bound = 2.0 * max(abs(u) for u in us)
    if min_step > 0.0:
        assert abs(after_sample) < bound
    else:
        assert abs(after_sample) > 100.0 * bound


def test_min_step_must_be_non_negative():
    from legsea_core.errors import ParameterError
    with pytest.raises(ParameterError, match="`derivative_min_step` must be non-negative"):
        ControllerParams(derivative_min_step=-1e-9)


@pytest.mark.fmu
def test_a_tiny_last_step_holds_the_previous_derivative_c(built_fmus):
    # the C controller FMU through fmpy, the same loop: the same law with the held estimate
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    path = str(built_fmus / "MracBacksteppingControllerNative.fmu")
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="tiny")
    f.instantiate()
    try:
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        names = [vr[n] for n in ctl.INPUT_NAMES[:7]]
        fed, us, after_step, after_sample = _drive(lambda u: f.setReal(names, u),
                                                    lambda: f.getReal([vr["U_eq"]])[0],
                                                    lambda t, h: f.doStep(t, h))
    finally:
        f.terminate()
        f.freeInstance()
    # the Python slave fed the same inputs gives the state; its law at the held estimate is the expected U
    slave, set_inputs, get_u, do_step = _python_slave()
    for k, u in enumerate(fed[:-1]):
        set_inputs(u)
        do_step(k * 1e-3, 1e-3 if k < N_TINY else TINY)
    set_inputs(fed[-1])
    cc = ctl.constants(ControllerParams())
    s_end = slave.state
    assert after_sample == pytest.approx(_law_with_x2dot(cc, s_end, fed[-1], s_end[ctl.FILT_X2DOT]), rel=1e-9, abs=1e-9)
    assert abs(after_step) < 2.0 * max(abs(u) for u in us)


# ---------------------------------------------------------------- non-adaptive back-stepping

def test_ideal_gains_by_hand():
    # Table I: J = m d3^2 = 2 * 0.0525^2 = 0.0055125; A_m = [[0, 1], [-6, -4]], B_m = [0, 6]
    th = ctl.ideal_gains(PlantParams().derived(), ((0.0, 1.0), (-6.0, -4.0)), (0.0, 6.0))
    J = 0.0055125
    assert th == pytest.approx((-6 * J, 0.5 - 4 * J, 6 * J, 2 * 9.81 * 0.0525, 0.0), rel=1e-12, abs=1e-15)
    with pytest.raises(ValueError):
        ctl.ideal_gains(PlantParams().derived(), ((-1.0, 1.0), (-6.0, -4.0)), (0.0, 6.0))


def test_adaptation_scale_zero_freezes_the_gains_and_drops_their_derivatives():
    th = (0.3, -0.2, 0.4, 0.9, 0.05)
    p = ControllerParams(adaptation_scale=0.0, Kx0=th[:2], Kr0=th[2], Theta0=th[3:], derivative_mode="model")
    cc = ctl.constants(p)
    s = ctl.initial_state(p)
    r, rd, x1, x2, z1 = 0.4, 0.7, 0.25, 0.3, 0.2
    ev = ctl.evaluate(cc, s, [r, rd, -1.0, x1, x2, z1, 0.1], 1e-3)
    assert ev.dstate[2:] == (0.0,) * 5
    # by hand, without gain derivatives: v_x = theta . psi, v_x' = Kx1 x2 + Kx2 x2' + Kr r' + Theta1 cos(x1) x2
    c = p.nominal.derived()
    x2dot = (-c.D * x2 - c.m * c.g * c.d3 * math.sin(x1) + z1) / c.J
    v_x = th[0] * x1 + th[1] * x2 + th[2] * r + th[3] * math.sin(x1) + th[4]
    v_x_d = th[0] * x2 + th[1] * x2dot + th[2] * rd + th[3] * math.cos(x1) * x2
    sig = 0.25 * x1 + 3 / 16 * x2                   # e^T P B with X_m = 0
    assert ev.out.v_x == pytest.approx(v_x, rel=1e-12)
    assert ev.v_x_dot == pytest.approx(v_x_d, rel=1e-12)
    assert ev.out.v_1 == pytest.approx(v_x_d - 2 * sig / c.J - 30.0 * (z1 - v_x), rel=1e-12)
    # and v_1' (Eq. 54 differentiated), r'' = -1, z2 = 0.1: v_x'' = Kx1 x2' + Kx2 x2'' + Kr r'' + Theta1 (cos x1 x2)'
    z2, rdd = 0.1, -1.0
    x2ddot = (-c.D * x2dot - c.m * c.g * c.d3 * math.cos(x1) * x2 + z2) / c.J
    v_x_dd = th[0] * x2dot + th[1] * x2ddot + th[2] * rdd + th[3] * (-math.sin(x1) * x2 * x2 + math.cos(x1) * x2dot)
    sig_d = 0.25 * x2 + 3 / 16 * (x2dot - 6.0 * r)
    assert ev.v_1_dot == pytest.approx(v_x_dd - 2 * sig_d / c.J - 30.0 * (z2 - v_x_d), rel=1e-12)
    s1 = ctl.step(cc, s, [r, rd, -1.0, x1, x2, z1, 0.1], 1e-3)
    assert s1[ctl.KX1:ctl.TH2 + 1] == list(th)
    # a half scale halves every law
    half = ctl.evaluate(ctl.constants(ControllerParams(adaptation_scale=0.5)), s, [r, rd, -1.0, x1, x2, z1, 0.1], 1e-3)
    full = ctl.evaluate(ctl.constants(ControllerParams()), s, [r, rd, -1.0, x1, x2, z1, 0.1], 1e-3)
    assert half.dstate[2:] == pytest.approx([0.5 * d for d in full.dstate[2:]], rel=1e-12)


def test_ideal_back_stepping_follows_the_model_up_to_a_first_order_sampling_error():
    # nominal plant = the controller's model, tau_D = 0, phi'' from the model: in continuous time the
    # matching gains make e -> 0; what is left after the start is the zero-order hold's, O(h)
    from legsea_core import closed_loop as cl
    p0 = ControllerParams()
    th = ctl.ideal_gains(p0.nominal.derived(), p0.Am, p0.Bm)
    p = ControllerParams(adaptation_scale=0.0, Kx0=th[:2], Kr0=th[2], Theta0=th[3:], xm0=(0.2, 0.0),
                         derivative_mode="model")
    late = []
    for h in (1e-3, 5e-4):
        r = cl.simulate(control=p, stop=6.0, step=h)
        t = r["time"]
        late.append(max(abs(a - b) for tt, a, b in zip(t, r["plant.phi"], r["controller.xm1"]) if tt >= 5.0))
    assert late[0] < 2e-3                                     # 1.1e-3 rad measured
    assert late[0] / late[1] == pytest.approx(2.0, rel=0.1)   # first order in h


@pytest.mark.fmu
@pytest.mark.parametrize("scale", [0.0, 0.5])
def test_c_controller_scales_the_laws_as_the_python_core(built_fmus, tmp_path, scale):
    # the C controller's test hook (legsea_mrac_evaluate/step) against legsea_core, random states, to 1e-12
    import random
    from conftest import native_mrac
    evaluate = native_mrac(built_fmus, tmp_path)
    rng = random.Random(5)
    th = ctl.ideal_gains(PlantParams().derived(), ((0.0, 1.0), (-6.0, -4.0)), (0.0, 6.0))
    p = ControllerParams(adaptation_scale=scale, Kx0=th[:2], Kr0=th[2], Theta0=th[3:], sigma_mod=0.1)
    cc = ctl.constants(p)
    for _ in range(20):
        s = ctl.initial_state(p)
        s[ctl.XM1:ctl.TH2 + 1] = [rng.uniform(-0.4, 0.4) for _ in range(7)]
        s[ctl.MEM_X2], s[ctl.MEM_VALID], s[ctl.DT] = rng.uniform(-2, 2), 1.0, 1e-3
        u = [rng.uniform(-0.3, 0.6), rng.uniform(-2, 2), rng.uniform(-20, 20), rng.uniform(-0.3, 0.8),
             rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-30, 30), 0.0]
        ev = ctl.evaluate(cc, s, u, 1e-3)
        want = list(ev.out) + list(ev.dstate) + [ev.x2dot]
        out = evaluate(p, (b"eq30", b"difference", b"off", b"off"), s, u, 1e-3)
        assert len(out) == len(want) and all(abs(a - b) <= 1e-12 * max(1.0, abs(b)) for a, b in zip(out, want)), (out, want)
        if scale == 0.0:
            assert out[14:19] == [0.0] * 5          # the gains' derivatives


def test_the_study_runs_the_back_stepping_at_the_ideal_gains_without_adaptation():
    from legsea_tools.study import COMPARISON, controller_kwargs
    assert COMPARISON == ("mrac", "bs", "pid")
    kw = controller_kwargs("bs", {"plant": {"D": 1.0}})
    th = ctl.ideal_gains(PlantParams().derived(), ((0.0, 1.0), (-6.0, -4.0)), (0.0, 6.0))   # the nominal model's
    assert kw["controller"] == "mrac" and kw["parameters"]["plant"] == {"D": 1.0}
    assert kw["parameters"]["controller"] == {"adaptation_scale": 0.0, "Kx0_1": th[0], "Kx0_2": th[1],
                                              "Kr0": th[2], "Theta0_1": th[3], "Theta0_2": th[4]}
    assert controller_kwargs("pid") == {"controller": "pid", "parameters": {}}
