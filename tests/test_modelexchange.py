"""The ME group (cosim.modelexchange.MEGroup, docs/modelexchange.md): Model Exchange FMUs
integrated together by one CVODE. Reference FMUs (FMI 2 and 3) alone, dcmotorMETest against
OMSimulator, an analytic pair of coupled C FMUs (with a direct feedthrough, and an algebraic
loop), rollback, and the errors it raises."""
import math
import shutil

import numpy as np
import pytest

from cosim.compare import Tolerance, compare_files, compare_frames, read_result
from cosim.errors import CosimError
from cosim.me_bench import (REF, THIRD, build_c_fmu, coupled_exact, dcmotor_case, fmpy_me,
                            load, reference_case, run_grid)
from cosim.modelexchange import MEGroup

pytestmark = pytest.mark.fmu
needs_ref = pytest.mark.skipif(not REF.is_dir(), reason=f"no Reference FMUs at {REF}")
needs_cc = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")

DISCRETE = [(v, m) for v in ("fmi2", "fmi3") for m in ("Stair", "Feedthrough", "Resource")]
CONTINUOUS = [(v, m) for v in ("fmi2", "fmi3") for m in ("BouncingBall", "Dahlquist", "VanDerPol")]
CONTINUOUS.append(("fmi3", "StateSpace"))


@needs_ref
@pytest.mark.parametrize("version, model", DISCRETE, ids=[f"{v}-{m}" for v, m in DISCRETE])
def test_reference_fmu_without_states_reproduces_its_published_result(version, model, tmp_path):
    """No continuous dynamics: the published (CS) result is exact, so the ME run must lie in
    cosim compare's default tube on every published signal the FMU has."""
    st, path, outs = reference_case(version, model, str(tmp_path))
    ref = read_result(str(REF / f"{model}_out.csv"))
    signals = [c for c in ref.columns if c != "time" and c.split("[")[0] in outs]
    assert len(signals) >= (len(ref.columns) - 1 if version == "fmi3" else 1)
    c = compare_files(path, str(REF / f"{model}_out.csv"), mapping={n: n for n in outs},
                      signals=None if version == "fmi3" else signals, tolerance=Tolerance())
    assert c.passed, [(s.name, s.reason) for s in c.failed]
    if model == "Stair":     # time events every second; asks to terminate at its 10th count
        assert st["ended_by"] == {"member": "Stair", "time": 9.0}
        assert [t for t, _ in st["events"]] == [float(k) for k in range(1, 10)]
        assert all(k == "time" for _, k in st["events"])
    else:
        assert st["ended_by"] is None


@needs_ref
@pytest.mark.parametrize("version, model", CONTINUOUS, ids=[f"{v}-{m}" for v, m in CONTINUOUS])
def test_reference_fmu_with_states_equals_fmpys_cvode_run(version, model, tmp_path):
    """The published results of these models come from their CS interface, explicit Euler at
    the FMU's fixed internal step (Dahlquist's x(1) = 0.9^10, below), so an ME run under
    CVODE differs from them by Euler's error. The ME result is checked against FMPy's own
    single-FMU CVODE run at the same tolerance, inside the default tube, on the published
    grid."""
    st, path, outs = reference_case(version, model, str(tmp_path))
    ours = read_result(path)
    grid = ours["time"].to_numpy()
    theirs = fmpy_me(version, model, grid, outs, st["rtol"])
    c = compare_frames(ours, theirs, tolerance=Tolerance())
    assert c.passed, [(s.name, s.reason) for s in c.failed]
    assert len(c.signals) >= 1 and st["steps"] > 0


@needs_ref
@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
def test_dahlquist_is_exact_and_the_published_result_is_euler(version, tmp_path):
    """x' = -k x, k = 1, x(0) = 1: the ME run gives e^{-t} to 1e-5 (rtol 1e-6); the
    published result is forward Euler at h = 0.1, x_n = 0.9^n, to print precision."""
    st, path, outs = reference_case(version, "Dahlquist", str(tmp_path))
    ours = read_result(path)
    t = ours["time"].to_numpy()
    assert np.max(np.abs(ours["x"].to_numpy() - np.exp(-t))) < 1e-5
    pub = read_result(str(REF / "Dahlquist_out.csv"))
    n = np.round(pub["time"].to_numpy() / 0.1)
    assert np.max(np.abs(pub["x"].to_numpy() - 0.9 ** n)) < 1e-9


@needs_ref
@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
def test_bouncing_ball_first_impact_from_the_state_event(version, tmp_path):
    """h(0) = 1, g = 9.81: the first impact is at sqrt(2/9.81) = 0.45152364 s; CVODE's root
    finding on the event indicator h locates it to 1e-6 (the output grid is 0.01 s). After
    it, v = -e·v_impact with e = 0.7 (the FMU's coefficient of restitution)."""
    fmu = REF / version / "BouncingBall.fmu"
    md, unzip = load(str(fmu), str(tmp_path / "bb"))
    g = MEGroup([("ball", md, unzip)])
    g.instantiate()
    g.initialize(0.0, 3.0)
    t = 0.0
    while not g.events and t < 1.0:
        t = g.do_step(t, 0.01)
    assert g.events, "no event in the first second"
    t_impact, kind = g.events[0]
    assert kind == "state"
    exact = math.sqrt(2 * 1.0 / 9.81)
    assert abs(t_impact - exact) < 1e-6, t_impact
    assert t == pytest.approx(0.46, abs=1e-12)   # the step that contained it
    v_after = g.get("ball", "v")     # at 0.46, after the bounce: 0.7·9.81·t_i - 9.81·(0.46 - t_i)
    assert v_after == pytest.approx(0.7 * 9.81 * exact - 9.81 * (0.46 - exact), abs=1e-5)
    g.terminate()
    g.free()


DCM = THIRD / "dcmotorMETest" / "omsimulator_result.csv"


@pytest.mark.skipif(not DCM.is_file(), reason=f"no {DCM}")
def test_dcmotor_me_equals_omsimulator(tmp_path):
    """dcmotorMETest: the three Dymola FMUs of dcmotor.ssp as ME in one CVODE (rtol 1e-4, as
    its OMSimulator script), every signal both record inside the default tube."""
    st, path, names = dcmotor_case(str(tmp_path), rtol=1e-4, step=0.01)
    c = compare_files(path, str(DCM), tolerance=Tolerance())
    assert c.passed, [(s.name, s.reason) for s in c.failed]
    ref_cols = [n for n in read_result(str(DCM)).columns if n != "time"]
    assert {s.name for s in c.signals} == set(ref_cols) and len(ref_cols) == 19
    assert set(names) == set(ref_cols)


# -- the coupled analytic pair ---------------------------------------------------------------
@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    d = tmp_path_factory.mktemp("me_pair")
    return {n: build_c_fmu(n, str(d)) for n in ("S1", "S2")}


def _group(pair, tmp_path, conns, members=(("S1", "S1"), ("S2", "S2")), rtol=1e-8):
    ms = []
    for name, fmu in members:
        # a fresh folder each time: extracting over a binary still loaded would crash
        folder = tmp_path / f"{name}_{len(list(tmp_path.iterdir()))}"
        md, unzip = load(pair[fmu], str(folder))
        ms.append((name, md, unzip))
    return MEGroup(ms, conns, rtol=rtol)


def _run_pair(g, values, stop=5.0, step=0.01, names=("S1", "S2")):
    g.instantiate()
    g.initialize(0.0, stop, values)
    grid = [i * step for i in range(int(round(stop / step)) + 1)]
    rows = np.array(run_grid(g, grid, {names[0]: ["x", "y"], names[1]: ["x", "y"]}), dtype=float)
    stats = g.stats()
    g.terminate()
    g.free()
    return rows, stats


A, B, K, C2 = 1.0, 2.0, 0.8, 0.5
VALUES = {"S1": {"a": A, "x0": 1.0}, "S2": {"a": B, "c": C2, "x0": 0.0}}


@pytest.mark.parametrize("listed", ["source-first", "reversed"])
def test_two_coupled_me_fmus_equal_the_exact_solution(pair, tmp_path, listed):
    """S1: x1' = -x1 + u1, y1 = x1; S2: x2' = -2 x2 + u2, y2 = x2 + 0.5 u2 (feedthrough);
    u2 = 0.8 y1, u1 = y2. The exact x(t) = V e^{Λt} V⁻¹ x0 (A = [[-0.6, 1], [0.8, -2]]); within
    1e-6 on every communication point over 5 s at rtol 1e-8, whichever order the connections
    are listed in: S2's y must be read after its u is set from S1 in every RHS evaluation."""
    conns = [("S1", "y", "S2", "u", K, 0.0), ("S2", "y", "S1", "u", 1.0, 0.0)]
    if listed == "reversed":
        conns = conns[::-1]
    g = _group(pair, tmp_path, conns)
    assert [ln.label for links, loop in g.stages for ln in links] == \
        ["S1.y -> S2.u", "S2.y -> S1.u"]
    rows, stats = _run_pair(g, VALUES)
    exact = coupled_exact(rows[:, 0], (1.0, 0.0), A, B, K, C2)
    assert np.max(np.abs(rows[:, [1, 3]] - exact)) < 1e-6
    assert np.max(np.abs(rows[:, 4] - (exact[:, 1] + C2 * K * exact[:, 0]))) < 1e-6
    assert np.max(np.abs(rows[:, 2] - exact[:, 0])) < 1e-6
    assert stats["loop_solves"] == 0


def test_the_pair_check_sees_a_wrong_factor(pair, tmp_path):
    """The 1e-6 check above has teeth: a connection factor 1 % off moves x by more than 1e-4."""
    g = _group(pair, tmp_path, [("S1", "y", "S2", "u", 1.01 * K, 0.0),
                                ("S2", "y", "S1", "u", 1.0, 0.0)])
    rows, _ = _run_pair(g, VALUES)
    exact = coupled_exact(rows[:, 0], (1.0, 0.0), A, B, K, C2)
    assert np.max(np.abs(rows[:, [1, 3]] - exact)) > 1e-4


def test_an_algebraic_loop_among_me_fmus_is_solved(pair, tmp_path):
    """Both members with a feedthrough (two S2 instances, c1 = 0.4, c2 = 0.5, k = 0.5): the
    connections form a loop u1 = y2(u2), u2 = k y1(u1), solved by Newton in each RHS
    evaluation; the result equals the exact solution of the reduced linear system."""
    c1, k = 0.4, 0.5
    conns = [("P", "y", "Q", "u", k, 0.0), ("Q", "y", "P", "u", 1.0, 0.0)]
    g = _group(pair, tmp_path, conns, members=(("P", "S2"), ("Q", "S2")))
    assert len(g.stages) == 1 and g.stages[0][1]
    rows, stats = _run_pair(g, {"P": {"a": A, "c": c1, "x0": 1.0},
                                "Q": {"a": B, "c": C2, "x0": 0.5}}, names=("P", "Q"))
    exact = coupled_exact(rows[:, 0], (1.0, 0.5), A, B, k, C2, c1)
    assert np.max(np.abs(rows[:, [1, 3]] - exact)) < 1e-6
    assert stats["loop_solves"] > 0


def test_a_singular_algebraic_loop_is_named(pair, tmp_path):
    """c1·c2·k = 1: I - dg/du is singular, no solution; one error naming the loop and time."""
    conns = [("P", "y", "Q", "u", 2.0, 0.0), ("Q", "y", "P", "u", 1.0, 0.0)]
    g = _group(pair, tmp_path, conns, members=(("P", "S2"), ("Q", "S2")))
    g.instantiate()
    with pytest.raises(CosimError, match=r"algebraic loop P\.y -> Q\.u, Q\.y -> P\.u at t=0\.0"):
        g.initialize(0.0, 1.0, {"P": {"c": 1.0, "x0": 1.0}, "Q": {"c": 0.5}})
    g.free()


def test_rollback_repeats_the_step_exactly(pair, tmp_path):
    """get_state at t = 1, two steps, set_state, the same two steps: identical outputs (bit
    for bit), and the group is back at t = 1 in between."""
    g = _group(pair, tmp_path, [("S1", "y", "S2", "u", K, 0.0), ("S2", "y", "S1", "u", 1.0, 0.0)])
    g.instantiate()
    g.initialize(0.0, 5.0, VALUES)
    t = 0.0
    for i in range(10):
        t = g.do_step(t, 0.1)
    t1 = t                  # 0.1 added ten times: 0.9999999999999999
    s = g.get_state()

    def two_steps():
        tt = t1
        out = []
        for _ in range(2):
            tt = g.do_step(tt, 0.25)
            out.append((tt, g.get("S1", "x"), g.get("S2", "x"), g.get("S2", "y")))
        return out

    first = two_steps()
    g.set_state(s)
    assert g.time == t1 and g.get("S1", "x") == pytest.approx(coupled_exact(
        np.array([1.0]), (1.0, 0.0), A, B, K, C2)[0, 0], abs=1e-6)
    second = two_steps()
    g.free_state(s)
    assert first == second
    exact = coupled_exact(np.array([t1 + 0.5]), (1.0, 0.0), A, B, K, C2)[0]
    assert abs(second[-1][1] - exact[0]) < 1e-6
    g.terminate()
    g.free()


def test_failures_name_the_member_the_function_the_time_and_the_status(pair, tmp_path):
    g = _group(pair, tmp_path, [])
    with pytest.raises(CosimError, match=r"no member 'S3'"):
        g.get("S3", "x")
    g.instantiate()
    g.initialize(0.0, 1.0, VALUES)
    m = g.member("S1")
    with pytest.raises(CosimError, match=r"^S1: fmi2SetReal failed at t=0\.0 with status error"):
        m.set(m.variable("y"), 1.0)       # an output: the FMU refuses it
    with pytest.raises(CosimError, match=r"S1\.y: not an input"):
        g.set_input("S1", "y", 1.0)
    with pytest.raises(CosimError, match=r"do_step from t=0\.5 but the group is at t=0\.0"):
        g.do_step(0.5, 0.1)
    g.free()
    with pytest.raises(CosimError, match=r"connection .*: expected \(src, src_var"):
        _group(pair, tmp_path, [("S1", "y", "S2", "u")])
    with pytest.raises(CosimError, match=r"S2\.u is driven by two connections"):
        _group(pair, tmp_path, [("S1", "y", "S2", "u", 1, 0), ("S1", "x", "S2", "u", 1, 0)])


def test_an_external_input_is_held_over_the_step(pair, tmp_path):
    """S1 alone, u = 2 set from outside after 1 s of u = 0: x(t) = e^{-t} for t ≤ 1, then
    x = 2 + (e^{-1} - 2) e^{-(t-1)}: the input change restarts CVODE."""
    g = _group(pair, tmp_path, [], members=(("S1", "S1"),))
    g.instantiate()
    g.initialize(0.0, 2.0, {"S1": {"x0": 1.0}})
    t = 0.0
    for _ in range(10):
        t = g.do_step(t, 0.1)
    assert abs(g.get("S1", "x") - math.exp(-1.0)) < 1e-6
    g.set_input("S1", "u", 2.0)
    for _ in range(10):
        t = g.do_step(t, 0.1)
    assert abs(g.get("S1", "x") - (2 + (math.exp(-1.0) - 2) * math.exp(-1.0))) < 1e-6
    g.terminate()
    g.free()


@needs_ref
@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
def test_time_events_between_communication_points(version, tmp_path):
    """Stair counts at t = 1, 2, ... (nextEventTime); on a 0.3 s grid CVODE's stop time is
    set to each event, so the events are handled at exactly 1.0, 2.0, ..., and the step
    that holds t = 9 (its request to terminate) returns 9.0, not the step's end 9.3."""
    md, unzip = load(str(REF / version / "Stair.fmu"), str(tmp_path / "stair"))
    g = MEGroup([("stair", md, unzip)])
    g.instantiate()
    g.initialize(0.0, 10.0)
    t, seen = 0.0, []
    for k in range(1, 40):
        tn = g.do_step(t, 0.3)
        seen.append((round(tn, 9), g.get("stair", "counter")))
        if g.ended_by:
            break
        t = round(0.3 * k, 12)
    assert [te for te, _ in g.events] == [float(i) for i in range(1, 10)]
    assert g.ended_by == {"member": "stair", "time": 9.0} and seen[-1][0] == 9.0
    assert dict(seen)[1.2] == 2 and dict(seen)[0.9] == 1 and dict(seen)[8.7] == 9
    g.free()


def test_a_step_event_resets_the_state(tmp_path):
    """S3 (S1 with a step event): x' = -x + 2 from x = 0 reaches xmax = 1 at ln 2; the first
    accepted step that ends above 1 makes fmi2CompletedIntegratorStep ask for Event Mode, the
    event iteration resets x to 0 and CVODE restarts: x = 2 (1 - e^{-(t - t_e)}) after it."""
    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    md, unzip = load(build_c_fmu("S3", str(tmp_path)), str(tmp_path / "s3"))
    assert md.modelExchange.needsCompletedIntegratorStep
    g = MEGroup([("S3", md, unzip)], rtol=1e-8)
    g.instantiate()
    g.initialize(0.0, 3.0, {"S3": {"u": 2.0, "xmax": 1.0}})
    t, rows = 0.0, []
    for k in range(1, 31):
        g.do_step(t, 0.1)
        t = round(0.1 * k, 12)
        rows.append((t, g.get("S3", "x")))
    kinds = [kind for _, kind in g.events]
    assert kinds and set(kinds) == {"step"} and g.stats()["step_events"] == len(kinds)
    te = g.events[0][0]
    assert math.log(2) < te < math.log(2) + 0.1      # after the crossing, within one step
    te2 = g.events[1][0] if len(g.events) > 1 else math.inf
    for tk, x in rows:
        if tk < math.log(2):
            assert abs(x - 2 * (1 - math.exp(-tk))) < 1e-6
        elif te < tk < te2 - 1e-9:
            assert abs(x - 2 * (1 - math.exp(-(tk - te)))) < 1e-6
    g.terminate()
    g.free()


def test_the_relative_tolerance_is_the_members_default_experiment_else_1e_6(pair, tmp_path):
    """rtol: the smallest DefaultExperiment tolerance among the members, else 1e-6; an rtol given
    (--tolerance, the annotation's tolerance) wins."""
    from types import SimpleNamespace
    conns = [("S1", "y", "S2", "u", K, 0.0), ("S2", "y", "S1", "u", 1.0, 0.0)]
    ms = []
    for name in ("S1", "S2"):
        md, unzip = load(pair[name], str(tmp_path / f"{name}_tol"))
        ms.append((name, md, unzip))
    for _, md, _ in ms:
        md.defaultExperiment = None
    assert MEGroup(ms, conns).rtol == 1e-6
    ms[0][1].defaultExperiment = SimpleNamespace(tolerance="1e-5")
    ms[1][1].defaultExperiment = SimpleNamespace(tolerance="3e-7")
    assert MEGroup(ms, conns).rtol == 3e-7
    assert MEGroup(ms, conns, rtol=1e-9).rtol == 1e-9
