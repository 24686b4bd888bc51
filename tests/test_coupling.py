"""The coupling schemes' acceptance on the benchmark FMUs with analytic solutions (cosim.benchmarks):
the coupling schemes' errors (max norm over the whole trajectory, the positions as the
issue's figures), observed orders, iteration counts and stability, measured through the
master itself."""

import pytest

from cosim.benchmarks import systems as S

pytestmark = pytest.mark.fmu
H = 0.0125


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("coupling")


def _run(folder, name, algorithm, step, **kw):
    r = S.run(name, algorithm, step, folder=folder, **kw)
    assert r.status == "ok", r.message
    return r


@pytest.mark.parametrize("order, bound, rate", [(0, 1.535e-2, 1.0), (1, 8.3e-4, 2.0), (2, 6.3e-5, 3.0)])
def test_jacobi_with_order_p_inputs_has_order_p_plus_1_on_the_dual_mass_oscillator(folder, order, bound, rate):
    """Jacobi (feedthrough refreshed at the communication points, the textbook scheme) with
    inputs extrapolated to order 0/1/2: the positions' error at H = 0.0125 and the observed
    order from H, H/2, H/4 (issue: <= 1.53e-2 / 8.3e-4 / 6.3e-5, orders 1/2/3 +- 0.05)."""
    steps = [H, H / 2, H / 4]
    rs = [_run(folder, "dualmass", "jacobi", h, options={"order": order, "refresh": True}) for h in steps]
    errs = [r.error_positions for r in rs]
    assert errs[0] <= bound
    orders = S.observed_orders(steps, errs)
    assert orders == pytest.approx([rate, rate], abs=0.05), (errs, orders)


def test_plain_jacobi_lags_the_feedthrough_and_is_worse(folder):
    """Without refresh (as libcosim's and FMPy's Jacobi) S1 gets F computed from x1 one step old."""
    plain = _run(folder, "dualmass", "jacobi", H)
    fresh = _run(folder, "dualmass", "jacobi", H, options={"refresh": True})
    assert plain.error_positions > 1.5 * fresh.error_positions


@pytest.mark.parametrize("method, evaluations", [("fixed-point", 5.0), ("newton", 3.0)])
def test_implicit_coupling_with_order_2_inputs(folder, method, evaluations):
    """Iterative Gauss-Seidel with rollback and order-2 inputs: positions' error <= 3.7e-6
    with at most 5 iterations per step (fixed-point), Newton with a reused Jacobian at most 3
    residual evaluations per step."""
    from cosim.master import simulate
    from cosim.ssp import load_system
    ssd = S.write_ssd("dualmass", folder, step=H, stop=10.0)
    r = simulate(load_system(str(ssd)), algorithm="implicit", step=H,
                 algorithm_options={"method": method, "order": 2})
    assert r.ok, r.message
    a = r.algorithm
    assert a["evaluations"] / a["steps"] <= evaluations, a
    res = _run(folder, "dualmass", "implicit", H, options={"method": method, "order": 2})
    assert res.error_positions <= 3.7e-6


def test_implicit_coupling_is_stable_where_jacobi_is_not(folder):
    """H = 0.5 over 30 s: order-1 Jacobi diverges (already from H = 0.3); implicit coupling with
    the inputs linear between t and the iterate at t + h stays within 0.1 (order-2 inputs, a
    quadratic through the history at half the fast mode's period, give 0.17)."""
    for h in (0.3, 0.5):
        bad = S.run("dualmass", "jacobi", h, stop=30.0, options={"order": 1, "refresh": True}, folder=folder)
        assert bad.error > 1e3
    ok = _run(folder, "dualmass", "implicit", 0.5, stop=30.0, options={"method": "newton", "order": 1})
    assert ok.error_positions <= 0.1                # the bound (0.081: inputs linear over the step)


def test_an_algebraic_loop_of_gain_minus_1_5(folder):
    """Every explicit scheme diverges; Newton at H = 0.01 is within 1.2e-3; plain fixed-point
    iteration is reported as divergent, naming the loop and the time (exit 1)."""
    for alg in ("jacobi", "gauss-seidel"):
        assert S.run("loop", alg, 0.01, folder=folder).error > 1e10
    assert _run(folder, "loop", "implicit", 0.01, options={"method": "newton"}).error <= 1.2e-3
    r = S.run("loop", "implicit", 0.01, options={"method": "fixed-point"}, folder=folder)
    assert r.status == "failed"
    assert "the coupling iteration diverges at t=0.0 in the loop of s1, s2" in r.message


def test_a_linear_loop_is_solved_by_one_newton_update(folder):
    r = _run(folder, "linloop", "implicit", 0.1, options={"method": "newton", "tol": 1e-14},
             params={"a": {"a0": 2.0}})
    assert r.error <= 1e-12                         # x1 = 3, x3 = -1


def test_the_adaptive_step_beats_the_best_fixed_step_on_the_quarter_car(folder):
    """Error <= 2.6e-4 (positions) with <= 830 doStep calls; the fixed step needs 1200."""
    fixed = _run(folder, "quartercar", "jacobi", 5e-3, options={"order": 1, "refresh": True})
    assert fixed.error_positions <= 2.6e-4 and fixed.do_steps == 1200
    ad = _run(folder, "quartercar", "adaptive", 5e-3,
              options={"order": 2, "rtol": 3e-3, "atol": 3e-5})
    assert ad.error_positions <= 2.6e-4 and ad.do_steps <= 830, (ad.error_positions, ad.do_steps)


@pytest.mark.parametrize("h", [0.01, 0.001])
def test_gauss_seidel_conserves_the_springs_energy(folder, h):
    """The issue's bound, 1e-13 (J, absolute: 1e-15 of E = 10 pi^2) over 10 s, 1000 and 10000
    steps: each step is an exact flow with the other position frozen, so only round-off is
    left (the FMUs step in long double; in double their expm alone drifted 8e-11 J)."""
    r = _run(folder, "springs", "gauss-seidel", h)
    e = r.columns["s1.E1"] + r.columns["s2.E2"]
    assert abs(e - e[0]).max() <= 1e-13


def test_a_discarded_step_is_retried_smaller_and_the_run_completes(folder):
    r = _run(folder, "discard", "adaptive", 0.0125, options={"order": 1, "rtol": 1e-4})
    assert r.error < 1e-2


def test_implicit_coupling_holds_the_papers_10_ms_step_on_the_walking_loop(walking_ssd):
    """Gauss-Seidel diverges above 7 ms (the plant leaves the SEA's working range at 0.13 s);
    the plant-controller loop iterated to its fixed point each step holds 10 ms, the paper's
    sampling time, with the tracking of the 1 ms run."""
    from cosim.master import simulate
    from cosim.ssp import load_system
    spec = load_system(str(walking_ssd))
    gs = simulate(spec, stop=3.0, step=0.01)
    assert gs.status == "failed" and "left the SEA's working range" in gs.message
    im = simulate(spec, stop=3.0, step=0.01, algorithm="implicit")
    assert im.ok, im.message
    assert im.algorithm["loops"] == [["plant", "controller"]]
    c = im.columns
    e1 = [abs(r[c.index("plant.phi")] - r[c.index("controller.xm1")]) for r in im.rows if r[0] >= 2.0]
    assert max(e1) < 0.02                                   # 0.0151 rad at 1 ms (README)


@pytest.mark.parametrize("order, bound, rate", [(1, 3.2e-4, 2.0), (2, 6.4e-6, 3.0)])
def test_jacobi_with_the_sources_output_derivatives(folder, order, bound, rate):
    """Hermite data: the inputs' derivatives from the sources' fmi2GetRealOutputDerivatives (the
    feedthrough FMU given its inputs' derivatives first, the chain rule), exact from the first
    step: the same orders as the history's polynomials, 2.6x / 7x smaller errors."""
    steps = [H, H / 2, H / 4]
    rs = [_run(folder, "dualmass", "jacobi", h, options={"order": order, "refresh": True, "hermite": True})
          for h in steps]
    errs = [r.error_positions for r in rs]
    assert errs[0] <= bound
    assert S.observed_orders(steps, errs) == pytest.approx([rate, rate], abs=0.05), errs


def test_the_sidecar_holds_the_steps_taken_and_rejected_and_why(folder, tmp_path):
    """The adaptive scheme's counters and its rejections with their reasons reach the result's
    sidecar (the JSON a user keeps beside the CSV), not only Result.algorithm."""
    import json
    from cosim.master import simulate
    from cosim.results import CsvRecorder
    from cosim.ssp import load_system
    spec = load_system(str(S.write_ssd("discard", folder / "sidecar")))
    rec = CsvRecorder(str(tmp_path / "discard.csv"))
    r = simulate(spec, step=0.0125, stop=1.0, algorithm="adaptive", algorithm_options={"order": 1, "rtol": 1e-4},
                 recorder=rec)
    rec.commit(r)
    side = json.loads((tmp_path / "discard.json").read_text())["algorithm"]
    assert side["accepted"] == r.algorithm["accepted"] > 0
    assert side["rejected_discard"] >= 1 and side["rejected_discard"] == r.algorithm["rejected_discard"]
    assert side["rejections"] == r.algorithm["rejections"]
    assert any(x["why"] == "s1 discarded the step" for x in side["rejections"]), side["rejections"][:3]
