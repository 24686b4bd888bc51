"""The coupling benchmark FMUs (cosim/benchmarks): each against its exact solution alone, its
FMI capabilities (state, derivatives, discard), and the coupled benchmarks under the current
master against the analytic solutions and an independent in-process co-simulation."""
import math

import numpy as np
import pytest
from scipy.linalg import expm

from cosim.benchmarks import CALLS, MODELS, analytic, build, build_all, guid_of, model_description, systems
from cosim.errors import ConfigError

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_all(tmp_path_factory.mktemp("bench_fmus"))


@pytest.fixture(scope="module")
def folder(tmp_path_factory, fmus):
    return dict(folder=tmp_path_factory.mktemp("bench_ssd"), fmu_dir=next(iter(fmus.values())).parent)


class Slave:
    """An FMU instance through fmpy's FMU2Slave, with the raw status of doStep."""

    def __init__(self, path, name="t", params=None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.logs = []

        def logger(env, inst, status, category, message):
            self.logs.append((status, category.decode(), message.decode()))
        import ctypes
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy.logging import addLoggerProxy      # formats the variadic message
        self._logger = fmi2CallbackLoggerTYPE(logger)
        self.cb = fmi2CallbackFunctions()
        self.cb.logger = self._logger
        self.cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(self.cb))
        self.f = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path)),
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.f.instantiate(loggingOn=True, callbacks=self.cb)
        self.f.setupExperiment(startTime=0.0)
        self.f.enterInitializationMode()
        for k, v in (params or {}).items():
            self.f.setReal([self.vr[k]], [float(v)])
        self.f.exitInitializationMode()

    def get(self, *names):
        return self.f.getReal([self.vr[n] for n in names])

    def set(self, **values):
        self.f.setReal([self.vr[k] for k in values], list(values.values()))

    def set_derivs(self, name, d1, d2):
        self.f.setRealInputDerivatives([self.vr[name]] * 2, [1, 2], [d1, d2])

    def out_derivs(self, name):
        return self.f.getRealOutputDerivatives([self.vr[name]] * 2, [1, 2])

    def raw_step(self, t, h):
        """fmi2DoStep's status, from the library itself (fmpy's wrapper raises above Warning)."""
        import ctypes
        fn = self.f.dll.fmi2DoStep
        fn.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        fn.restype = ctypes.c_int
        return fn(self.f.component, t, h, 1)

    def close(self):
        self.f.terminate()
        self.f.freeInstance()


# ----------------------------------------------------------------------------- the FMUs alone

def test_every_model_description_passes_fmpy_validation(fmus):
    from fmpy.validation import validate_fmu
    for name, path in fmus.items():
        assert validate_fmu(str(path)) == [], name


def test_model_structure_dependencies_are_the_true_ones(fmus):
    from fmpy import read_model_description
    md = read_model_description(str(fmus["dualmass_s2"]))
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert deps["F"] == ["v1", "v2", "x1", "x2"]          # direct feedthrough from x1, v1
    assert deps["x2"] == ["x2"] and deps["v2"] == ["v2"] and deps[CALLS] == []
    der = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.derivatives}
    assert der == {"der(x2)": ["v2"], "der(v2)": ["v1", "v2", "x1", "x2"]}
    s1 = read_model_description(str(fmus["dualmass_s1"]))
    assert {u.variable.name: [d.name for d in u.dependencies] for u in s1.outputs}["x1"] == ["x1"]
    cs = md.coSimulation
    assert (cs.canGetAndSetFMUstate, cs.canSerializeFMUstate, cs.canInterpolateInputs,
            cs.maxOutputDerivativeOrder, cs.providesDirectionalDerivative,
            cs.canHandleVariableCommunicationStepSize) == (True, True, True, 2, True, True)
    units = {v.name: v.declaredType.unit if v.declaredType else v.unit for v in md.modelVariables}
    assert units["F"] == "N" and units["k2"] == "N/m" and units["E2"] == "J"


def _augmented(A, B, b0, h):
    """expm of [x; u; u'; u''; 1] over h (scipy's Pade, independent of lti_fmu.c's Taylor)."""
    n, m = B.shape
    N = n + 3 * m + 1
    M = np.zeros((N, N))
    M[:n, :n], M[:n, n:n + m], M[:n, -1] = A, B, b0
    for j in range(m):
        M[n + j, n + m + j] = 1.0
        M[n + m + j, n + 2 * m + j] = 1.0
    return expm(M * h)


def test_polynomial_input_is_integrated_exactly_with_variable_steps(fmus):
    """S1 driven by F(t) = f0 + f1 t + f2 t^2/2 (value and derivatives set at each step's start)
    over uneven steps equals the exact solution (one expm over the whole horizon) to 1e-12."""
    p = analytic.DUALMASS
    A = np.array([[0, 1], [-p["k1"], -p["c1"]]])
    B = np.array([[0.0], [1.0]])
    f0, f1, f2 = 0.7, -0.3, 0.05
    s = Slave(fmus["dualmass_s1"], params={"x1_start": 0.2, "v1_start": -0.1})
    t = 0.0
    for h in [0.013, 0.3, 0.0007, 1.1, 0.25] * 4:
        s.set(F=f0 + f1 * t + 0.5 * f2 * t * t)
        s.set_derivs("F", f1 + f2 * t, f2)
        s.f.doStep(t, h)
        t += h
    x1, v1 = s.get("x1", "v1")
    exact = _augmented(A, B, np.zeros(2), t) @ np.array([0.2, -0.1, f0, f1, f2, 1.0])
    assert abs(x1 - exact[0]) < 1e-12 and abs(v1 - exact[1]) < 1e-12
    # the input the FMU holds after the steps is the polynomial at t
    assert s.get("F")[0] == pytest.approx(f0 + f1 * t + 0.5 * f2 * t * t, abs=1e-12)
    s.close()


def test_setting_an_input_value_resets_its_derivatives(fmus):
    """A master that sets values only gets inputs held constant, even after another master
    (or an earlier step) set derivatives: fmi2SetReal of an input clears them."""
    a, b = Slave(fmus["dualmass_s1"], "a"), Slave(fmus["dualmass_s1"], "b")
    a.set(F=2.0)
    a.set_derivs("F", 5.0, -7.0)
    a.f.doStep(0.0, 0.1)
    b.f.doStep(0.0, 0.1)
    b.f.setFMUstate(a.f.getFMUstate())
    for s in (a, b):
        s.set(F=1.0)
    b.set_derivs("F", 0.0, 0.0)
    a.f.doStep(0.1, 0.2)
    b.f.doStep(0.1, 0.2)
    assert a.get("x1", "v1", "F") == b.get("x1", "v1", "F")
    a.close()
    b.close()


def test_affine_term_and_large_steps_quarter_car_wheel(fmus):
    """The wheel alone (undamped, omega = sqrt(k_w/m_w) = 61 rad/s) with a constant suspension
    force: x_w = x_e (1 - cos omega t), x_e = z + F/k_w. One step of 3 s (29 periods; the FMU
    scales and squares 15 times) is within 1e-12 of the amplitude x_e omega = 7.5 m/s
    (measured 2.4e-12 relative on v_w, 2.5e-14 on x_w)."""
    p = analytic.QUARTERCAR
    s = Slave(fmus["quartercar_wheel_d"])
    s.set(F=300.0)
    s.f.doStep(0.0, 3.0)
    w = math.sqrt(p["k_w"] / p["m_w"])
    xe = p["z_road"] + 300.0 / p["k_w"]
    x, v = s.get("x_w", "v_w")
    assert abs(x - xe * (1 - math.cos(3 * w))) < 1e-12 * xe * w
    assert abs(v - xe * w * math.sin(3 * w)) < 1e-11 * xe * w
    s.close()


def test_exact_interface_drives_s1_at_third_order(fmus):
    """S1 driven by the exact coupling force of the monolithic solution, F and its first two
    derivatives at each step's start: the error is that of the quadratic input alone, third
    order in h (it would be first order if the derivatives were ignored)."""
    p = analytic.DUALMASS
    A = analytic.dualmass_matrix(p)
    cF = np.array([-p["k2"], -p["c2"], p["k2"], p["c2"]])
    errs = []
    for h in (0.005, 0.0025):
        n = int(round(10.0 / h))
        X = analytic.linear_response(A, [0, 0, 0.5, 0], np.arange(n + 1) * h)
        s = Slave(fmus["dualmass_s1"])
        err = 0.0
        for k in range(n):
            s.set(F=cF @ X[k])
            s.set_derivs("F", cF @ A @ X[k], cF @ A @ A @ X[k])
            s.f.doStep(k * h, h)
            err = max(err, np.max(np.abs(np.array(s.get("x1", "v1")) - X[k + 1, :2])))
        s.close()
        errs.append(err)
    order = math.log(errs[0] / errs[1]) / math.log(2)
    print(f"S1 driven by the exact F (order-2 input): errors {errs[0]:.3g} (h=0.005), "
          f"{errs[1]:.3g} (h=0.0025), observed order {order:.3f}")
    assert errs[1] < 3e-7
    assert 2.9 < order < 3.1


def test_dualmass_exact_value():
    assert float(analytic.dualmass([10.0])["s1.x1"][0]) == pytest.approx(0.0510408141, abs=1e-10)
    # the eigendecomposition against scipy's expm
    A = analytic.dualmass_matrix(analytic.DUALMASS)
    assert np.allclose(analytic.linear_response(A, [0, 0, 0.5, 0], [3.7])[0],
                       expm(3.7 * A) @ [0, 0, 0.5, 0], rtol=0, atol=1e-13)


def test_springs_exact_solution_is_the_modal_one():
    t = np.linspace(0, 5, 101)
    a, b = analytic.springs(t), analytic.springs_closed_form(t)
    for k in b:
        assert np.max(np.abs(a[k] - b[k])) < 1e-11, k


def test_quartercar_settles_at_the_road_height():
    r = analytic.quartercar([0.0, 60.0])
    assert abs(r["chassis.x_c"][0]) < 1e-15 and r["chassis.x_c"][1] == pytest.approx(0.1, abs=1e-9)
    A, b = analytic.quartercar_matrix(analytic.QUARTERCAR)
    x = np.array([r[k][0] for k in ("wheel.x_w", "wheel.v_w", "chassis.x_c", "chassis.v_c")])
    assert np.allclose(analytic.quartercar([0.4])["chassis.x_c"],
                       (expm(0.4 * np.block([[A, b[:, None]], [np.zeros((1, 5))]])) @ [*x, 1.0])[2], atol=1e-13)


def test_loops_fixed_points():
    assert analytic.linloop() == {"a.y": 1.0, "b.y": 0.0}
    # x' = -x + u with u = beta x / (1 - alpha beta): the closed form solves the ODE
    r = analytic.loop([0.0, 1.0])
    g = analytic.LOOP["alpha"] * analytic.LOOP["beta"]
    assert r["s1.x"][1] == pytest.approx(math.exp(-1 + analytic.LOOP["beta"] / (1 - g)), rel=1e-15)
    u = analytic.LOOP["beta"] * r["s1.y"]          # u1 = y2 = beta y1
    assert np.allclose(r["s1.y"], r["s1.x"] + analytic.LOOP["alpha"] * u, atol=1e-15)


def test_rollback_step_save_step_restore_step_is_identical(fmus):
    for name, inp in (("dualmass_s2", "x1"), ("loop_s1", "u"), ("springs_s2", "u1")):
        s = Slave(fmus[name])
        outs = [v.name for v in s.md.modelVariables if v.causality == "output" and v.name != CALLS]
        s.set(**{inp: 0.3})
        s.set_derivs(inp, 0.5, -2.0)
        s.f.doStep(0.0, 0.01)
        state = s.f.getFMUstate()
        blob = s.f.serializeFMUstate(state)
        s.f.doStep(0.01, 0.02)
        first = s.get(*outs)
        s.set(**{inp: -5.0})
        s.f.doStep(0.03, 0.02)
        moved = s.get(*outs)
        s.f.setFMUstate(state)
        s.f.doStep(0.01, 0.02)
        restored = s.get(*outs)
        s.f.setFMUstate(s.f.deSerializeFMUstate(blob))
        s.f.doStep(0.01, 0.02)
        deserialized = s.get(*outs)
        s.f.freeFMUstate(state)
        assert first == restored == deserialized, name
        assert moved != first
        assert s.get(CALLS)[0] == 5.0            # the counter is not rolled back
        s.close()


def test_output_derivatives_match_finite_differences(fmus):
    """Orders 1 and 2 of states, a feedthrough output (F) and a quadratic one (E2) against
    one-sided differences (four points, third and second order) of steps of d, 2d, 3d from the
    same saved state (the inputs polynomials with set derivatives, so the outputs are smooth)."""
    s = Slave(fmus["dualmass_s2"])
    s.set(x1=0.1, v1=-0.4)
    s.f.setRealInputDerivatives([s.vr["x1"], s.vr["v1"], s.vr["v1"]], [1, 1, 2], [-0.4, 2.0, 3.0])
    s.f.doStep(0.0, 0.05)
    names = ("x2", "v2", "F", "E2")
    t, d = 0.05, 1e-4
    y = [np.array(s.get(*names))]
    exact = np.array([s.out_derivs(n) for n in names])
    state = s.f.getFMUstate()
    for k in (1, 2, 3):
        s.f.setFMUstate(state)
        s.f.doStep(t, k * d)
        y.append(np.array(s.get(*names)))
    d1 = (-11 * y[0] + 18 * y[1] - 9 * y[2] + 2 * y[3]) / (6 * d)
    d2 = (2 * y[0] - 5 * y[1] + 4 * y[2] - y[3]) / d ** 2
    scale = np.maximum(1.0, np.abs(exact))
    assert np.all(np.abs(d1 - exact[:, 0]) / scale[:, 0] < 1e-7), (d1, exact[:, 0])
    assert np.all(np.abs(d2 - exact[:, 1]) / scale[:, 1] < 1e-4), (d2, exact[:, 1])
    s.f.freeFMUstate(state)
    s.close()


def test_directional_derivatives_are_the_jacobian(fmus):
    p = analytic.DUALMASS
    s = Slave(fmus["dualmass_s2"])
    s.set(x1=0.2, v1=0.1)
    s.f.doStep(0.0, 0.1)
    vr = s.vr
    dF = s.f.getDirectionalDerivative([vr["F"]], [vr["x1"], vr["v1"]], [1.0, 0.0])
    assert dF == [-p["k2"]]
    dF = s.f.getDirectionalDerivative([vr["F"]], [vr["x1"], vr["v1"]], [0.0, 1.0])
    assert dF == [-p["c2"]]
    ddv = s.f.getDirectionalDerivative([vr["der(v2)"]], [vr["x2"]], [1.0])
    assert ddv == [-(p["k3"] + p["k2"]) / p["m2"]]
    # the energy's gradient against a central difference in the input
    g = s.f.getDirectionalDerivative([vr["E2"]], [vr["x1"]], [1.0])[0]
    e = 1e-6
    s.set(x1=0.2 + e)
    ep = s.get("E2")[0]
    s.set(x1=0.2 - e)
    em = s.get("E2")[0]
    assert g == pytest.approx((ep - em) / (2 * e), rel=1e-7)
    s.close()


def test_discarding_fmu_discards_long_steps_and_keeps_its_state(fmus):
    s = Slave(fmus["dualmass_s1_discard"])
    s.set(F=1.0)
    before = s.get("x1", "v1")
    assert s.raw_step(0.0, 0.0125) == 2                       # fmi2Discard
    assert any(st == 2 and "h_max_accepted" in msg for st, _, msg in s.logs)
    assert s.get("x1", "v1") == before
    assert s.raw_step(0.0, 0.01) == 0                         # the shorter one is accepted
    assert s.get("x1", "v1") != before
    s.close()


def test_misuse_is_reported_by_the_fmu(fmus):
    s = Slave(fmus["dualmass_s1"])
    assert s.raw_step(0.5, 0.01) == 3                         # not the FMU's time
    assert "t=0.5" in s.logs[-1][2]
    s.close()
    from fmpy.fmi1 import FMICallException
    bad = Slave.__new__(Slave)
    with pytest.raises(FMICallException):        # exitInitializationMode: fmi2Error
        Slave.__init__(bad, fmus["dualmass_s1"], params={"m1": 0.0})
    assert any("parameter m1 = 0: expected > 0" in m for _, _, m in bad.logs), bad.logs


def test_a_c_host_runs_a_benchmark_fmu(fmus, tmp_path):
    """The FMUs need no Python: the project's C host (fmi2host, dlopen + the FMI 2.0 C API)
    steps S1 with a constant force; x1, v1 equal scipy's expm to the 17 digits it prints."""
    import subprocess
    import zipfile
    from cosim.chost import compile_host
    host = compile_host(str(tmp_path))
    with zipfile.ZipFile(fmus["dualmass_s1"]) as zf:
        zf.extractall(tmp_path / "s1")
    (tmp_path / "in.csv").write_text("time,F\n0,1.0\n")
    proc = subprocess.run([str(host), str(tmp_path / "s1"), str(tmp_path / "in.csv"), str(tmp_path / "out.csv"),
                           "--step", "0.5", "--stop", "2"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    rows = [line.split(",") for line in (tmp_path / "out.csv").read_text().splitlines()]
    assert rows[0][:3] == ['"time"', '"x1"', '"v1"']
    M = np.zeros((3, 3))
    M[:2, :2] = [[0, 1], [-10.0, -0.2]]
    M[1, 2] = 1.0
    for r in rows[1:]:
        t = float(r[0])
        assert np.allclose([float(r[1]), float(r[2])], (expm(M * t) @ [0, 0, 1.0])[:2], rtol=0, atol=1e-14), t


def test_guid_follows_the_declaration():
    m = MODELS["dualmass_s1"]
    assert guid_of(m) in model_description(m, guid_of(m))
    assert guid_of(m) != guid_of(MODELS["dualmass_s1_discard"])


# ----------------------------------------------------------------------------- coupled, current master

def _inprocess(step, n, order=0, jacobi=True, stale_feedthrough=False):
    """An independent in-process co-simulation of the dual-mass oscillator: the subsystems'
    exact step maps (scipy expm), inputs extrapolated from the history at order 0..2.
    ``stale_feedthrough``: S2's F is read after its step with its input of the step start
    (as the current master's Jacobi does) instead of with x1, v1 at the new time."""
    p = analytic.DUALMASS
    A1 = np.array([[0, 1], [-p["k1"], -p["c1"]]])
    A2 = np.array([[0, 1], [-(p["k3"] + p["k2"]), -(p["c3"] + p["c2"])]])
    E1 = _augmented(A1, np.array([[0.0], [1.0]]), np.zeros(2), step)[:2]
    E2 = _augmented(A2, np.array([[0, 0], [p["k2"], p["c2"]]]), np.zeros(2), step)[:2]

    def force(x, y):
        return p["k2"] * (y[0] - x[0]) + p["c2"] * (y[1] - x[1])

    def poly(hist):
        o = min(order, len(hist) - 1)
        v = hist[-1]
        if o == 0:
            return v, 0 * v, 0 * v
        if o == 1:
            return v, (v - hist[-2]) / step, 0 * v
        return v, (3 * v - 4 * hist[-2] + hist[-3]) / (2 * step), (v - 2 * hist[-2] + hist[-3]) / step ** 2
    x, y = np.array([0.0, 0.0]), np.array([0.5, 0.0])
    Fs, Us, out = [np.array([force(x, y)])], [x.copy()], [[*x, *y]]
    for _ in range(n):
        f0, f1, f2 = poly(Fs)
        xn = E1 @ np.concatenate([x, f0, f1, f2, [1.0]])
        u = poly(Us) if jacobi else (xn, 0 * xn, 0 * xn)
        yn = E2 @ np.concatenate([y, u[0], u[1], u[2], [1.0]])
        Fs.append(np.array([force(Us[-1] if stale_feedthrough else xn, yn)]))
        x, y = xn, yn
        Us.append(x.copy())
        out.append([*x, *y])
    return np.array(out)


def test_current_master_matches_the_in_process_coupling(folder):
    """Gauss-Seidel and Jacobi through the master and the FMUs equal the in-process
    co-simulation (exact step maps) to 1e-12: the FMUs add nothing to the coupling error.
    The master's Jacobi reads S2's feedthrough output F after S2's step, with S2's inputs of
    the step start: one step staler than Jacobi with F(t) = F(x1(t), x2(t))."""
    h = 0.0125
    for alg, jac in (("gauss-seidel", False), ("jacobi", True)):
        r = systems.run("dualmass", alg, h, **folder)
        sim = np.column_stack([r.columns[c] for c in ("s1.x1", "s1.v1", "s2.x2", "s2.v2")])
        ref = _inprocess(h, len(r.time) - 1, jacobi=jac, stale_feedthrough=jac)
        assert np.max(np.abs(sim - ref)) < 1e-12, alg
        assert r.do_steps == 2 * r.macro_steps == 1600


def test_current_master_dualmass_errors_and_observed_orders(folder):
    """The current master (inputs held constant) is first order under Jacobi and Gauss-Seidel;
    printed: the max-norm errors over the whole trajectory (x1, v1, x2, v2, and positions
    alone) and the observed orders from an H sweep."""
    steps = [0.0125, 0.00625, 0.003125]
    for alg in ("jacobi", "gauss-seidel"):
        rs, orders = systems.sweep("dualmass", alg, steps, **folder)
        pos = [r.error_positions for r in rs]
        assert pos == [max(r.errors["s1.x1"], r.errors["s2.x2"]) for r in rs]
        p_pos = systems.observed_orders(steps, pos)
        for r, e in zip(rs, pos):
            print(f"dualmass {alg:12s} H={r.step:<8g} error(x1,v1,x2,v2)={r.error:.4g} "
                  f"error(x1,x2)={e:.4g} doSteps={r.do_steps}")
        print(f"dualmass {alg}: observed orders {['%.3f' % o for o in orders]} (positions {['%.3f' % o for o in p_pos]})")
        assert abs(orders[-1] - 1.0) < 0.05 and abs(p_pos[-1] - 1.0) < 0.1, (alg, orders, p_pos)
    # the issue's Jacobi figures (order 0/1/2: 1.53e-2 / 8.3e-4 / 6.3e-5 at H = 0.0125) are
    # positions' errors of Jacobi with F(t) from x1(t) (not the master's stale F): in-process
    e_pos = {}
    for order in (0, 1, 2):
        for h in (0.0125, 0.00625):
            n = int(round(10.0 / h))
            exact = analytic.dualmass(np.arange(n + 1) * h)
            ref = _inprocess(h, n, order=order, jacobi=True)
            e_pos[order, h] = max(np.max(np.abs(ref[:, 0] - exact["s1.x1"])), np.max(np.abs(ref[:, 2] - exact["s2.x2"])))
        print(f"in-process Jacobi, F(t) from x1(t), order {order} (backward differences from the first step on): "
              f"positions' error {e_pos[order, 0.0125]:.4g} at H=0.0125, {e_pos[order, 0.00625]:.4g} at H=0.00625, "
              f"observed order {math.log2(e_pos[order, 0.0125] / e_pos[order, 0.00625]):.3f}")
    assert e_pos[0, 0.0125] < 1.535e-2 and e_pos[1, 0.0125] < 8.35e-4     # the issue's 3 digits


def test_springs_gauss_seidel_conserves_the_total_energy(folder):
    """Displacement-displacement split, each step an exact Hamiltonian flow with the other
    position frozen: Gauss-Seidel keeps E1 + E2 constant to round-off (Jacobi does not)."""
    r = systems.run("springs", "gauss-seidel", 0.01, **folder)
    drift = systems.energy_drift(r)
    E0 = 10 * math.pi ** 2
    rj = systems.run("springs", "jacobi", 0.01, stop=1.0, **folder)
    print(f"springs H=0.01 T=10: Gauss-Seidel energy drift {drift:.3g} J ({drift / E0:.3g} relative), "
          f"error {r.error:.3g}; Jacobi drift over 1 s {systems.energy_drift(rj):.3g} J")
    assert r.columns["s1.E1"][0] + r.columns["s2.E2"][0] == pytest.approx(E0, rel=1e-14)
    assert drift <= 1e-13
    assert systems.energy_drift(rj) > 1e-3


def test_linear_loop_and_algebraic_loop_under_the_current_master(folder):
    r = systems.run("linloop", "gauss-seidel", **folder)
    assert r.status == "ok" and r.error < 1e-12
    # with the defaults the inputs' start values (0) are already the fixed point; with a0 = 2
    # (x1 = 2 - x3: x1 = 3, x3 = -1) the current master's two initialization passes of
    # fixed-point iteration (gain a1 c1 = 0.5) miss it by 0.5 at t = 0, the steps converge
    r = systems.run("linloop", "gauss-seidel", params={"a": {"a0": 2.0}}, **folder)
    assert analytic.linloop({"a0": 2.0}) == {"a.y": 3.0, "b.y": -1.0}
    assert r.status == "ok" and r.errors["a.y"] == pytest.approx(0.5, abs=1e-12)
    assert abs(r.columns["a.y"][-1] - 3.0) < 1e-3       # 0.5 per step: 4.9e-4 after 10 steps
    r = systems.run("loop", "jacobi", 0.01, stop=1.0, **folder)    # gain -1.5: diverges
    assert r.status != "ok" or r.error > 1e3


def test_discard_benchmark_under_the_current_master(folder):
    r = systems.run("discard", "gauss-seidel", 0.0125, **folder)
    assert r.status == "failed" and "fmi2Discard" in r.message and "h_max_accepted" in r.message
    ok = systems.run("discard", "gauss-seidel", 0.01, **folder)
    ref = systems.run("dualmass", "gauss-seidel", 0.01, **folder)
    assert ok.status == "ok" and ok.error == ref.error


def _quartercar_inprocess(h, n, order=0, gauss_seidel=True):
    """The default quarter-car split in-process: chassis (input F) stepped first, then the
    wheel with the suspension (inputs x_c, v_c; output F with feedthrough, read with its
    inputs of the new time); Jacobi extrapolates x_c, v_c and F from backward differences."""
    p = analytic.QUARTERCAR
    mc, mw, kc, dc, kw, z = (p[k] for k in ("m_c", "m_w", "k_c", "d_c", "k_w", "z_road"))
    E1 = _augmented(np.array([[0, 1], [0, 0.0]]), np.array([[0.0], [-1 / mc]]), np.zeros(2), h)[:2]
    E2 = _augmented(np.array([[0, 1], [-(kw + kc) / mw, -dc / mw]]), np.array([[0, 0], [kc / mw, dc / mw]]),
                    np.array([0, kw * z / mw]), h)[:2]

    def poly(hist):
        o, v = min(order, len(hist) - 1), hist[-1]
        return (v, 0 * v, 0 * v) if o == 0 else (v, (v - hist[-2]) / h, 0 * v)
    c, w = np.zeros(2), np.zeros(2)
    Fs, Cs, out = [np.zeros(1)], [c.copy()], [[*w, *c]]
    for _ in range(n):
        cn = E1 @ np.concatenate([c, *poly(Fs), [1.0]])
        u = (cn, 0 * cn, 0 * cn) if gauss_seidel else poly(Cs)
        w = E2 @ np.concatenate([w, *u, [1.0]])
        c = cn
        Fs.append(np.array([kc * (c[0] - w[0]) + dc * (c[1] - w[1])]))
        Cs.append(c.copy())
        out.append([*w, *c])
    return np.array(out)


def test_quartercar_under_the_current_master(folder):
    r = systems.run("quartercar", "gauss-seidel", 1e-3, **folder)
    print(f"quartercar gauss-seidel H=1e-3: error {r.error:.3g} {r.errors}, doSteps {r.do_steps}")
    assert r.status == "ok" and r.do_steps == 6000
    assert r.error < 1e-2                 # measured 6.45e-3; the other split (fast variables held): 6.7e-2
    sim = np.column_stack([r.columns[c] for c in ("wheel.x_w", "wheel.v_w", "chassis.x_c", "chassis.v_c")])
    assert np.max(np.abs(sim - _quartercar_inprocess(1e-3, 3000))) < 1e-11
    # the issue's "best fixed step: 1200 doSteps for 2.6e-4": order-1 Jacobi at H = 5e-3 on the
    # positions of this split (in-process; the master has no extrapolation yet)
    exact = analytic.quartercar(np.arange(601) * 5e-3)
    X = _quartercar_inprocess(5e-3, 600, order=1, gauss_seidel=False)
    e = max(np.max(np.abs(X[:, 0] - exact["wheel.x_w"])), np.max(np.abs(X[:, 2] - exact["chassis.x_c"])))
    print(f"quartercar in-process Jacobi order 1, H=5e-3 (1200 doSteps): positions' error {e:.3g}")
    assert e < 2.6e-4


def test_systems_refuse_bad_requests(folder):
    with pytest.raises(ConfigError, match="no benchmark named 'nope'"):
        systems.run("nope", **folder)
    with pytest.raises(ConfigError, match="step must be a positive number"):
        systems.run("dualmass", step=-1.0, **folder)
    with pytest.raises(ConfigError, match="no benchmark FMU named"):
        build("nope", folder["folder"])
    bad = systems.run("dualmass", params={"s1": {"m1": 0.0}}, stop=0.1, **folder)
    assert bad.status == "failed" and "m1" in bad.message
