"""The co-simulation algorithms on fake FMUs: real ``Instance`` objects (their exchange,
step and read paths) whose FMI functions are small exact Python models, FMI 2 and FMI 3
labelled. FMU-free and fast; the FMU benchmarks with analytic solutions are in
tests/test_benchmarks.py."""
import math
from types import SimpleNamespace

import pytest

from cosim.approximation import History, taylor_at
from cosim.algorithms import make
from cosim.checking import Capabilities
from cosim.errors import ConfigError, FmiCallError, RunAborted
from cosim.instance import CALLS, Instance


def test_taylor_at_is_exact_on_polynomials_of_its_degree():
    # y = t^2 + t + 1 through three unevenly spaced points: value, slope, curvature anywhere
    ts = [0.0, 0.5, 2.0]
    ys = [[t * t + t + 1, 3 * t] for t in ts]
    for t0 in (-1.0, 0.5, 2.0, 3.25):
        v, d1, d2 = taylor_at(ts, ys, t0, 2)
        assert v == pytest.approx([t0 * t0 + t0 + 1, 3 * t0], abs=1e-12)
        assert d1 == pytest.approx([2 * t0 + 1, 3.0], abs=1e-12)
        assert d2 == pytest.approx([2.0, 0.0], abs=1e-12)
    v, d1 = taylor_at([1.0, 3.0], [[2.0], [6.0]], 4.0, 1)      # a line
    assert v == pytest.approx([8.0]) and d1 == pytest.approx([2.0])
    assert taylor_at([1.0], [[5.0]], 9.0, 0) == [[5.0]]


def test_history_keeps_the_last_points():
    seq = [SimpleNamespace(values=[0.0])]
    h = History(seq, 2)
    for k in range(4):
        seq[0].values = [float(k)]
        h.push(k * 0.1, seq)
    assert h.times == [0.2, 0.30000000000000004] and h.values == [[[2.0]], [[3.0]]]
    snap = h.snapshot()
    h.push(9.0, seq)
    h.restore(snap)
    assert h.times[-1] == pytest.approx(0.3)


class Linear(Instance):
    """A fake FMU: x' = a x + b u, y = c x + d u (scalars; d = 0 and a = b = 0 give a
    pure feedthrough y = d u), integrated exactly enough (RK4, 200 substeps) with the input
    held, or a polynomial when input derivatives were set. Supports FMU state."""

    def __init__(self, name, a=0.0, b=0.0, c=1.0, d=0.0, x0=0.0, inputs=(), fmi=2, interp=True,
                 discard_above=None):
        self.name, self.fmi3 = name, fmi == 3
        self.prefix, self.fn = ("fmi3" if self.fmi3 else "fmi2"), CALLS[self.fmi3]
        self.logs, self.c = [], object()
        self.inputs = list(inputs)
        self.n_in = len(self.inputs)
        self.in_vr, self.in_vals = [0] * self.n_in, [0.0] * max(1, self.n_in)
        self.input_names = [f"u{i}" for i in range(self.n_in)]
        self.n_out, self.out_vr, self.out_vals = 1, [0], [0.0]
        self.fast_in, self.fast_out = self.n_in > 0, True
        self.values = [0.0]
        self.setters, self.getters = [], []
        self.capabilities = Capabilities(True, False, interp, 0, True, False)
        self.a, self.b, self.cc, self.d, self.x = a, b, c, d, x0
        self.u, self.du = 0.0, [0.0, 0.0]
        self.discard_above = discard_above
        self.steps = 0

    def termination_time(self):
        return None

    def _set_real(self, c, vr, n, vals):
        self.u = sum(vals[:n])                 # one input, or the sum of several
        self.du = [0.0, 0.0]
        return 0

    def set_input_derivatives(self, order, values, t=None):
        self.du[order - 1] = sum(values)

    def _do_step(self, c, t, h, flag):
        if self.discard_above is not None and h > self.discard_above:
            self.logs.append((2, f"{self.name}: step {h} longer than {self.discard_above}"))
            return 2
        n = 200
        dt = h / n
        u = lambda s: self.u + self.du[0] * s + 0.5 * self.du[1] * s * s
        f = lambda s, x: self.a * x + self.b * u(s)
        x = self.x
        for i in range(n):
            s = i * dt
            k1 = f(s, x)
            k2 = f(s + dt / 2, x + dt / 2 * k1)
            k3 = f(s + dt / 2, x + dt / 2 * k2)
            k4 = f(s + dt, x + dt * k3)
            x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.x = x
        self.u = u(h)                           # the input now (for the output's feedthrough)
        self.du = [0.0, 0.0]
        self.steps += 1
        return 0

    def _get_real(self, c, vr, n, out):
        out[0] = self.cc * self.x + self.d * self.u
        return 0

    def get_state(self, t=None):
        return (self.x, self.u, list(self.du))

    def set_state(self, s, t=None):
        self.x, self.u, self.du = s[0], s[1], list(s[2])

    def free_state(self, s):
        pass


def _system(*insts, h=0.01):
    return SimpleNamespace(seq=list(insts), start=0.0, stop=1.0, h=h, checked=SimpleNamespace(loops=[]))


def _run(alg, insts, h, stop):
    sys_ = _system(*insts, h=h)
    alg.setup(sys_)
    for i in insts:
        i.set_inputs(insts)
        i.read_outputs()
    alg.initialize(0.0)
    t, k = 0.0, 0
    while t < stop - 1e-12:
        hh = alg.step(t, min(h, stop - t))
        k += 1
        t = round(t + hh, 12) if alg.fixed_step else t + hh
    return t


def _loop(alpha, beta, fmi=2):
    """S1: x' = -x + u, y = x + alpha u; S2: y = beta u; u1 = y2, u2 = y1 (gain alpha*beta)."""
    s1 = Linear("S1", a=-1.0, b=1.0, c=1.0, d=alpha, x0=1.0, inputs=[(1, 0, 1.0, 0.0)], fmi=fmi)
    s2 = Linear("S2", d=beta, inputs=[(0, 0, 1.0, 0.0)], fmi=fmi)
    return s1, s2


@pytest.mark.parametrize("method", ["newton", "iqn-ils"])
def test_implicit_solves_an_algebraic_loop_of_gain_minus_1_5(method):
    """x' = -x + u, y1 = x + a u, u = b y1 -> u = b x / (1 - a b): x = exp((-1 + b/(1 - ab)) t).
    Every explicit scheme diverges (gain |ab| = 1.5 > 1); the iterations converge."""
    a, b = -1.0, 1.5
    s1, s2 = _loop(a, b)
    alg = make("implicit", {"method": method, "tol": 1e-12})
    _run(alg, [s1, s2], 0.01, 1.0)
    exact = math.exp((-1 + b / (1 - a * b)) * 1.0)
    assert abs(s1.x - exact) < 1.2e-3                     # the bound at H = 0.01
    assert abs(s1.x - exact) > 1e-6                       # ... and it is the coupling's O(h) error
    st = alg.stats()
    assert st["steps"] == 100 and st["max_iterations"] <= 30 and st["loops"] == [["S1", "S2"]]


def test_aitken_accelerates_the_fixed_point_iteration_where_it_converges():
    """A loop of gain 0.81 (alpha = beta = 0.9): plain fixed-point iteration contracts slowly
    (|eigenvalues| 0.9), Aitken's relaxation needs fewer iterations, both reach the same x."""
    its, xs = {}, {}
    for method in ("fixed-point", "aitken"):
        s1, s2 = _loop(0.9, 0.9)
        alg = make("implicit", {"method": method, "tol": 1e-11, "max_iter": 400})
        _run(alg, [s1, s2], 0.05, 0.5)
        its[method], xs[method] = alg.stats()["iterations"], s1.x
    assert its["aitken"] < its["fixed-point"] / 2, its
    assert xs["aitken"] == pytest.approx(xs["fixed-point"], abs=1e-8)


def test_plain_fixed_point_on_that_loop_is_reported_as_divergent():
    s1, s2 = _loop(-1.0, 1.5)
    alg = make("implicit", {"method": "fixed-point"})
    with pytest.raises(RunAborted, match=r"the coupling iteration diverges at t=0\.0 in the loop of S1, S2 \(iteration \d+; largest residuals S[12]\.u0"):
        _run(alg, [s1, s2], 0.01, 1.0)


def test_newton_on_a_linear_loop_converges_in_one_iteration_to_round_off():
    """x1 = 1 - x3, x3 = (1 - x1)/2 (two pure feedthroughs): (x1, x3) = (1, 0)."""
    f1 = Linear("F1", d=-1.0, inputs=[(1, 0, 1.0, 0.0)])      # y1 = -u ... + 1 via the offset below
    f2 = Linear("F2", d=-0.5, inputs=[(0, 0, 1.0, 0.0)])
    # y1 = 1 - y2 and y2 = (1 - y1)/2 as u1 = y2, y1 = -u1 + 1: put the constants in the links
    f1.inputs = [(1, 0, -1.0, 1.0)]     # F1's input is 1 - y2, F1: y = u (d = 1)
    f1.d = 1.0
    f2.inputs = [(0, 0, -0.5, 0.5)]     # F2's input is (1 - y1)/2, F2: y = u
    f2.d = 1.0
    alg = make("implicit", {"method": "newton", "tol": 1e-14})
    alg.setup(_system(f1, f2))
    for i in (f1, f2):
        i.set_inputs([f1, f2])
        i.read_outputs()
    alg.initialize(0.0)
    assert f1.values[0] == pytest.approx(1.0, abs=1e-12) and f2.values[0] == pytest.approx(0.0, abs=1e-12)
    assert alg.stats()["max_iterations"] == 1


def test_implicit_requires_fmu_state_and_says_which_fmu_lacks_it():
    alg = make("implicit")
    models = {"plant": SimpleNamespace(capabilities=Capabilities(False), spec=SimpleNamespace(source="/x/P.fmu")),
              "ctl": SimpleNamespace(capabilities=Capabilities(True), spec=SimpleNamespace(source="/x/C.fmu"))}
    assert alg.check(models) == ["component 'plant' (/x/P.fmu): canGetAndSetFMUstate is false, which "
                                 "algorithm 'implicit' needs"]
    with pytest.raises(ConfigError, match="option `method` must be one of fixed-point, aitken, iqn-ils, newton"):
        make("implicit", {"method": "broyden"})


def _dahlquist_pair(fmi=2, interp=True):
    """S1: x1' = -x1 + u1 (u1 = y2), S2: x2' = -2 x2 + u2 (u2 = y1); x(0) = (1, 0)."""
    s1 = Linear("S1", a=-1.0, b=1.0, x0=1.0, inputs=[(1, 0, 1.0, 0.0)], fmi=fmi, interp=interp)
    s2 = Linear("S2", a=-2.0, b=1.0, x0=0.0, inputs=[(0, 0, 1.0, 0.0)], fmi=fmi, interp=interp)
    return s1, s2


def _exact_pair(t):
    # x' = A x, A = [[-1, 1], [1, -2]]: eigen-decomposition
    import numpy as np
    A = np.array([[-1.0, 1.0], [1.0, -2.0]])
    w, V = np.linalg.eig(A)
    return (V @ np.diag(np.exp(w * t)) @ np.linalg.solve(V, [1.0, 0.0])).real


@pytest.mark.parametrize("scheme", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("order, rate", [(0, 1.0), (1, 2.0), (2, 3.0)])
def test_inputs_approximated_to_order_p_converge_with_order_p_plus_1(scheme, order, rate):
    """Jacobi extrapolates, Gauss-Seidel interpolates (the upstream FMU's new output); order 2
    needs its implicit first step in both."""
    errs = []
    for h in (0.04, 0.02, 0.01):
        s1, s2 = _dahlquist_pair()
        _run(make(scheme, {"order": order}), [s1, s2], h, 2.0)
        errs.append(abs(s1.x - _exact_pair(2.0)[0]))
    observed = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert observed[-1] == pytest.approx(rate, abs=0.15), (errs, observed)


def test_fmus_that_cannot_interpolate_get_the_value_at_the_step_start():
    a = _dahlquist_pair(interp=False)
    b = _dahlquist_pair(interp=False)
    _run(make("jacobi", {"order": 2}), list(a), 0.01, 0.5)
    _run(make("jacobi"), list(b), 0.01, 0.5)
    assert a[0].x == b[0].x and a[1].x == b[1].x


def test_adaptive_retries_a_discarded_step_smaller_and_completes():
    s1, s2 = _dahlquist_pair()
    s2.discard_above = 0.004
    alg = make("adaptive", {"order": 1, "rtol": 1e-4, "h0": 0.01})
    t = _run(alg, [s1, s2], 0.01, 0.1)
    st = alg.stats()
    assert t == pytest.approx(0.1) and st["rejected_discard"] >= 1
    assert st["rejections"][0]["why"] == "S2 discarded the step" and st["h_largest"] <= 0.004


def test_adaptive_meets_its_tolerance_and_rejects_what_does_not():
    errs = []
    for rtol in (1e-4, 1e-6):
        s1, s2 = _dahlquist_pair()
        alg = make("adaptive", {"order": 1, "rtol": rtol, "atol": rtol, "h0": 0.1})
        _run(alg, [s1, s2], 0.1, 2.0)
        errs.append(abs(s1.x - _exact_pair(2.0)[0]))
        assert alg.stats()["accepted"] > 0
    assert errs[1] < errs[0] / 10           # tighter tolerance, smaller error
    assert errs[1] < 1e-5


def test_an_algorithm_failure_names_the_fmi3_function():
    s1, s2 = _dahlquist_pair(fmi=3)
    s2.discard_above = 0.0

    alg = make("jacobi")
    with pytest.raises(FmiCallError, match="failed in fmi3DoStep at t=0.0 with fmi3Discard"):
        _run(alg, [s1, s2], 0.01, 0.1)


def test_implicit_iterates_only_the_loops_and_steps_what_feeds_them_once():
    """A source upstream of a loop is in a group of its own: stepped once per step; the loop's
    two FMUs are iterated (more doSteps)."""
    src = Linear("src", c=1.0, x0=0.5)                                   # y = 0.5, no input
    s2 = Linear("S2", d=1.5, inputs=[(2, 0, 1.0, 0.0)])                  # y2 = 1.5 y1
    s1 = Linear("S1", a=-1.0, b=1.0, d=-1.0, x0=1.0,                     # u1 = y2 + y_src
                inputs=[(1, 0, 1.0, 0.0), (0, 0, 1.0, 0.0)])
    alg = make("implicit", {"method": "newton", "tol": 1e-12})
    _run(alg, [src, s2, s1], 0.01, 0.2)
    st = alg.stats()
    assert src.steps == 20 and s1.steps > 20 and s2.steps == s1.steps
    assert st["loops"] == [["S2", "S1"]]


def test_adaptive_on_implicit_halves_a_step_whose_iteration_does_not_converge():
    """base=implicit: an attempt whose coupling iteration does not converge (here: max_iter
    forced to 1 by a loop the first Newton update cannot close) is rejected and halved, and
    the run goes on; the algebraic loop of gain -1.5 is solved on every accepted step."""
    a, b = -1.0, 1.5
    s1, s2 = _loop(a, b)
    alg = make("adaptive", {"base": "implicit", "order": 0, "rtol": 1e-3, "atol": 1e-6, "h0": 0.05})
    _run(alg, [s1, s2], 0.05, 1.0)
    exact = math.exp((-1 + b / (1 - a * b)) * 1.0)
    assert abs(s1.x - exact) < 5e-3
    st = alg.stats()
    assert st["accepted"] > 0 and st["base"] == "implicit"
    # an inner iteration that cannot converge in one update is a rejection, not the end
    from cosim.errors import RunAborted
    calls = []
    inner_step = alg.inner.step

    def flaky(t, h):
        if h > 0.03 and not calls:
            calls.append(h)
            raise RunAborted("algorithm 'implicit' (newton): the coupling iteration did not converge "
                             "at t=0.0 in the loop of S1, S2 (iteration 30; largest residuals ...)")
        return inner_step(t, h)
    s1, s2 = _loop(a, b)
    alg = make("adaptive", {"base": "implicit", "order": 0, "rtol": 1e-3, "atol": 1e-6, "h0": 0.05})
    alg.setup(_system(s1, s2, h=0.05))
    alg.inner.step = flaky
    for i in (s1, s2):
        i.set_inputs([s1, s2])
        i.read_outputs()
    alg.initialize(0.0)
    h = alg.step(0.0, 0.05)
    st = alg.stats()
    assert calls and st["rejected_iteration"] == 1 and h <= 0.025
    assert st["rejections"][0]["why"].endswith("in the loop of S1, S2")
