"""The generic master: checks that report everything, failures mid-run, settings."""
import numpy as np
import pytest

from cosim import ConfigError, load_system, simulate
from cosim.master import check_system, parse_overrides, stepping_order

HEAD = '''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="t"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="t"><ssd:Elements>'''


def _ssd(tmp_path, elements, connections):
    p = tmp_path / "t.ssd"
    cons = f"<ssd:Connections>{connections}</ssd:Connections>" if connections else ""
    p.write_text(HEAD + elements + "</ssd:Elements>" + cons
                 + "</ssd:System></ssd:SystemStructureDescription>")
    return str(p)


def test_check_reports_every_problem_at_once(built_fmus, tmp_path):
    el = (f'<ssd:Component name="plant" source="{built_fmus}/LegSeaPlant.fmu"/>'
          f'<ssd:Component name="ctrl" source="{built_fmus}/MracBacksteppingController.fmu"/>'
          f'<ssd:Component name="ghost" source="{tmp_path}/missing.fmu"/>')
    con = ('<ssd:Connection startElement="plant" startConnector="phi" endElement="ctrl" endConnector="x1"/>'
           '<ssd:Connection startElement="plant" startConnector="phi_dot" endElement="ctrl" endConnector="x1"/>'
           '<ssd:Connection startElement="plant" startConnector="angle" endElement="ctrl" endConnector="x2"/>'
           '<ssd:Connection startElement="ctrl" startConnector="x2" endElement="plant" endConnector="U_eq"/>'
           '<ssd:Connection startElement="ctrl" startConnector="U_eq" endElement="nobody" endConnector="u"/>')
    with pytest.raises(ConfigError) as ei:
        check_system(load_system(_ssd(tmp_path, el, con)), {"plant.mass": "3"})
    text = " | ".join(ei.value.problems)
    for expected in ("FMU", "missing.fmu", "does not exist",
                     "'plant' has no variable 'angle'",
                     "ctrl.x2 has causality 'input', expected 'output'",
                     "input ctrl.x1 is driven twice",
                     "no component named 'nobody'",
                     "--set plant.mass: 'plant' has no variable 'mass'",
                     "input ctrl.r is not connected"):
        assert expected in text, expected
    # plant.U_eq is the end of the broken ctrl.x2 connection: reported there, not twice
    assert "input plant.U_eq is not connected" not in text
    assert len(ei.value.problems) == 13, ei.value.problems   # + 6 other unconnected ctrl inputs (r_dddot too)


def test_schema_and_xml_errors_name_the_file_and_line(tmp_path):
    bad = tmp_path / "bad.ssd"
    bad.write_text("<ssd:SystemStructureDescription")
    with pytest.raises(ConfigError, match="not well-formed XML"):
        load_system(str(bad))
    bad.write_text(HEAD.replace('<ssd:System name="t">', "<ssd:System>")
                   + "</ssd:Elements></ssd:System></ssd:SystemStructureDescription>")
    with pytest.raises(ConfigError, match=r"SSP 1.0 schema: .*bad.ssd:\d+: .*'name' is required"):
        load_system(str(bad))
    with pytest.raises(ConfigError, match="does not exist"):
        load_system(str(tmp_path / "none.ssd"))


def test_settings_are_validated(walking_ssd):
    spec = load_system(str(walking_ssd))
    with pytest.raises(ConfigError, match="`step` must be positive, got 0.0"):
        simulate(spec, step=0.0)
    with pytest.raises(ConfigError, match="`stop` must be greater than `start`"):
        simulate(spec, start=1.0, stop=0.5)
    with pytest.raises(ConfigError, match="whole multiple"):
        simulate(spec, stop=0.1, output_interval=0.0015)
    with pytest.raises(ConfigError, match="algorithm"):
        simulate(spec, stop=0.1, algorithm="newton")
    with pytest.raises(ConfigError, match="INSTANCE.VARIABLE=VALUE"):
        parse_overrides(["plantD=1"])
    with pytest.raises(ConfigError, match="not a valid Real"):
        simulate(spec, stop=0.1, overrides={"plant.D": "fast"})


def test_order_and_output_interval(walking_ssd):
    spec = load_system(str(walking_ssd))
    assert stepping_order(check_system(spec)) == ["reference", "disturbance", "plant", "controller"]
    every = simulate(spec, stop=0.1, step=1e-3)
    r = simulate(spec, stop=0.1, step=1e-3, output_interval=1e-2)
    assert r.steps == 100 and every.steps == 100
    # exactly the grid times t_k = k*h of every 10th step, and the same values as a full record
    assert [row[0] for row in r.rows] == [k * 10 * 1e-3 for k in range(11)]
    assert r.rows == every.rows[::10]
    assert r.settings["output_interval"] == 1e-2
    assert r.columns[0] == "time" and "controller.U_eq" in r.columns
    assert len(r.columns) == 26   # time + 4 reference + 12 controller + 8 plant + disturbance.y


def test_failure_mid_run_keeps_the_rows_and_names_fmu_and_time(walking_ssd):
    r = simulate(load_system(str(walking_ssd)), stop=5.0, step=5e-2)
    assert r.status == "failed" and r.failed_in == "step"
    assert r.message.startswith("component 'plant' failed in fmi2DoStep at t=")
    t_fail = float(r.message.split("at t=")[1].split()[0])
    # the rows are t_0 .. t_k of the steps that completed; the failing step started at t_k
    assert len(r.rows) == r.steps + 1
    assert r.rows[-1][0] == r.steps * 5e-2 and round(r.rows[-1][0], 12) == t_fail


def test_bad_parameter_fails_initialization_with_the_fmus_message(walking_ssd):
    r = simulate(load_system(str(walking_ssd)), stop=0.1, overrides={"plant.m": "-1"})
    assert r.status == "failed" and r.failed_in == "initialization"
    assert r.message.startswith("initialization failed: component 'plant' logged an error: ")
    assert "`m` must be positive, got -1.0" in r.message
    assert r.rows == [] and r.steps == 0


def test_linear_transformation_is_applied(built_fmus, tmp_path):
    el = (f'<ssd:Component name="a" source="{built_fmus}/GaitReference.fmu"/>'
          f'<ssd:Component name="p" source="{built_fmus}/LegSeaPlant.fmu"/>')
    con = ('<ssd:Connection startElement="a" startConnector="r" endElement="p" endConnector="tau_D">'
           '<ssc:LinearTransformation factor="0.0" offset="0.25"/></ssd:Connection>')
    spec = load_system(_ssd(tmp_path, el, con))
    assert spec.connections[0].factor == 0.0 and spec.connections[0].offset == 0.25
    r = simulate(spec, stop=0.05, step=1e-3, overrides={"p.U_eq": "0"})
    assert r.ok
    # the same plant driven by tau_D = 0.25 set directly: identical rows (end = 0*r + 0.25)
    el2 = f'<ssd:Component name="p" source="{built_fmus}/LegSeaPlant.fmu"/>'
    (tmp_path / "d").mkdir()
    alone = load_system(_ssd(tmp_path / "d", el2, ""))
    direct = simulate(alone, stop=0.05, step=1e-3, overrides={"p.U_eq": "0", "p.tau_D": "0.25"})
    cols = [i for i, c in enumerate(r.columns) if c.startswith("p.")]
    assert [[row[i] for i in cols] for row in r.rows] == [list(row[1:]) for row in direct.rows]
    undisturbed = simulate(alone, stop=0.05, step=1e-3,
                           overrides={"p.U_eq": "0", "p.tau_D": "0"})
    assert [list(row[1:]) for row in undisturbed.rows] != [list(row[1:]) for row in direct.rows]


def test_zipped_ssp_with_fmus_inside_runs(built_fmus, tmp_path):
    import zipfile
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "scenarios" / "walking.ssd").read_text()
    text = text.replace('source="../fmus/', 'source="resources/')
    ssp = tmp_path / "walking.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", text)
        for name in ("LegSeaPlant", "MracBacksteppingController", "GaitReference", "SignalSource"):
            zf.write(built_fmus / f"{name}.fmu", f"resources/{name}.fmu")
    spec = load_system(str(ssp))
    assert spec.step_size == 1e-3 and spec.stop_time == 10.0 and spec.algorithm == "gauss-seidel"
    r = simulate(spec, stop=0.2)
    assert r.ok and len(r.rows) == 201 and r.steps == 200


def test_ssp_and_loose_ssd_give_identical_results(built_fmus, walking_ssd, tmp_path):
    import zipfile
    text = walking_ssd.read_text().replace(f'source="{built_fmus}/', 'source="resources/')
    ssp = tmp_path / "w.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", text)
        for f in built_fmus.glob("*.fmu"):
            zf.write(f, f"resources/{f.name}")
    a = simulate(load_system(str(ssp)), stop=0.2)
    b = simulate(load_system(str(walking_ssd)), stop=0.2)
    assert np.array_equal(a.df.to_numpy(), b.df.to_numpy())


def test_ssp_without_system_structure_is_reported(tmp_path):
    import zipfile
    ssp = tmp_path / "empty.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("readme.txt", "nothing")
    with pytest.raises(ConfigError, match="has no SystemStructure.ssd"):
        load_system(str(ssp))


# ----------------------------------------------------------------------------- the master's parts


from cosim.instance import CALLS, Instance  # noqa: E402


class FakeInstance(Instance):
    """A real Instance (its exchange, step and read methods, its failure messages) whose raw
    FMI functions are fakes that record every call; FMI 2 or FMI 3 (``fmi``)."""

    def __init__(self, name, log, n_out=1, inputs=(), statuses=None, fmi=2):
        self.name = name
        self.fmi3 = fmi == 3
        self.prefix = "fmi3" if self.fmi3 else "fmi2"
        self.fn = CALLS[self.fmi3]
        self.log = log
        self.logs = [(3, f"{name} says why")]
        self.c = object()
        self.inputs = list(inputs)
        self.n_in = len(self.inputs)
        self.in_vr = list(range(self.n_in))
        self.in_vals = [0.0] * max(1, self.n_in)
        self.n_out = n_out
        self.fast_in, self.fast_out = self.n_in > 0, n_out > 0
        self.out_vr = list(range(n_out))
        self.out_vals = [0.0] * n_out
        self.values = [0.0] * n_out
        self.state = 0.0
        self.received = []
        self.statuses = statuses or {}
        self.setters, self.getters = [], []

    def termination_time(self):
        return None

    def _set_real(self, c, vr, n, vals):
        self.received.append(list(vals[:n]))
        self.log.append((self.name, "set"))
        return self.statuses.get("set", 0)

    def _do_step(self, c, t, h, flag):
        self.log.append((self.name, "step", t, h))
        self.state += 1.0 + (self.received[-1][0] if self.received else 0.0)
        return self.statuses.get("step", 0)

    def _get_real(self, c, vr, n, out):
        self.log.append((self.name, "get"))
        for i in range(n):
            out[i] = self.state + i
        return self.statuses.get("get", 0)


def _pair(fmi=2, **statuses):
    log = []
    a = FakeInstance("a", log, statuses=statuses.get("a"), fmi=fmi)
    b = FakeInstance("b", log, inputs=[(0, 0, 2.0, 0.5)], statuses=statuses.get("b"), fmi=fmi)
    return log, [a, b]


def _algorithm(name, seq, h=0.1):
    from types import SimpleNamespace
    from cosim.algorithms import make
    alg = make(name)
    alg.setup(SimpleNamespace(seq=seq, start=0.0, stop=1.0, h=h, checked=None))
    return alg


@pytest.mark.parametrize("fmi", [2, 3])
def test_gauss_seidel_passes_the_new_outputs_jacobi_the_old(fmi):
    for name, seen in (("gauss-seidel", [[2.0 * 1 + 0.5], [2.0 * 2 + 0.5]]),
                       ("jacobi", [[2.0 * 0 + 0.5], [2.0 * 1 + 0.5]])):
        log, (a, b) = _pair(fmi)
        alg = _algorithm(name, [a, b])
        assert alg.step(0.0, 0.1) == 0.1
        alg.step(0.1, 0.1)
        assert b.received == seen, name
        assert a.values == [2.0]
    log, seq = _pair(fmi)
    _algorithm("jacobi", seq).step(0.0, 0.1)
    assert log == [("b", "set"), ("a", "step", 0.0, 0.1), ("b", "step", 0.0, 0.1), ("a", "get"), ("b", "get")]
    log, seq = _pair(fmi)
    _algorithm("gauss-seidel", seq).step(0.0, 0.1)
    assert log == [("a", "step", 0.0, 0.1), ("a", "get"), ("b", "set"), ("b", "step", 0.0, 0.1), ("b", "get")]


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("who, call, function", [("a", "step", "DoStep"), ("b", "set", "Set"),
                                                 ("b", "get", "Get"), ("b", "step", "DoStep")])
@pytest.mark.parametrize("status, label", [(2, "Discard"), (3, "Error"), (4, "Fatal")])
def test_every_failed_status_stops_the_step(fmi, algorithm, who, call, function, status, label):
    """The message names the function of the FMU's own FMI version (fmi3SetFloat64, not fmi2SetReal)."""
    from cosim.errors import CosimError, FmiCallError
    p = f"fmi{fmi}"
    function = {"DoStep": "DoStep", "Set": "SetReal" if fmi == 2 else "SetFloat64",
                "Get": "GetReal" if fmi == 2 else "GetFloat64"}[function]
    log, seq = _pair(fmi, **{who: {call: status}})
    with pytest.raises(FmiCallError) as ei:
        _algorithm(algorithm, seq).step(0.25, 0.05)
    assert str(ei.value) == f"component {who!r} failed in {p}{function} at t=0.25 with {p}{label}: {who} says why"
    e = ei.value
    assert isinstance(e, CosimError)
    assert (e.component, e.function, e.status, e.time) == (who, p + function, status, 0.25)
    assert e.discarded == (status == 2)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_warning_status_does_not_stop(algorithm):
    log, seq = _pair(a={"step": 1, "get": 1}, b={"set": 1, "step": 1})
    _algorithm(algorithm, seq).step(0.0, 0.1)
    assert seq[1].values == [seq[1].state]


def test_an_unknown_algorithm_or_option_is_one_clear_error():
    from cosim.algorithms import make
    with pytest.raises(ConfigError, match="`algorithm` must be one of gauss-seidel, jacobi.*got 'newton-raphson'"):
        make("newton-raphson")
    with pytest.raises(ConfigError, match="algorithm 'jacobi' has no option 'tol' \\(its options: order, refresh, hermite\\)"):
        make("jacobi", {"tol": 1})
    with pytest.raises(ConfigError, match="option `order` \\(input approximation\\) must be 0, 1 or 2, got 3"):
        make("gauss-seidel", {"order": 3})


def _bare_sim(seq, start, h, n_steps, every=1, algorithm="gauss-seidel"):
    from cosim.algorithms import make
    from cosim.master import CoSimulation
    from types import SimpleNamespace
    sim = object.__new__(CoSimulation)
    sim.start, sim.h, sim.stop, sim.seq, sim.col_inst = start, h, start + n_steps * h, seq, seq
    sim.output_interval, sim.t, sim.steps_done = every * h, start, 0
    sim.algorithm = make(algorithm)
    sim.algorithm.setup(SimpleNamespace(seq=seq, start=start, stop=sim.stop, h=h, checked=None))
    return sim


def _bare_run(n_steps, every, flag=()):
    log, seq = _pair()
    sim = _bare_sim(seq, 1.0, 0.25, n_steps, every)
    rows = []
    done = sim.run(rows.append, None, flag)
    return done, rows, log, sim


def test_the_step_counter_and_the_recording_interval():
    done, rows, log, sim = _bare_run(10, 3)
    assert done == 10 and sim.steps_done == 10
    assert [e[2] for e in log if e[1] == "step" and e[0] == "a"] == [1.0 + k * 0.25 for k in range(10)]
    assert [r[0] for r in rows] == [1.0, 1.75, 2.5, 3.25]
    assert rows[0] == (1.0, 0.0, 0.0)           # the start, before any step
    assert rows[1][1] == 3.0                    # a after its 3rd step


def test_the_loop_stops_between_steps_when_flagged():
    from cosim.master import Interrupted

    class Flag(list):
        pass
    flag = Flag()
    log, seq = _pair()
    sim = _bare_sim(seq, 0.0, 0.5, 10)
    inner = sim.algorithm.step

    def advance(t, h):
        inner(t, h)
        if t == 1.5:
            flag.append(2)
        return h
    sim.algorithm.step = advance
    rows = []
    with pytest.raises(Interrupted):
        sim.run(rows.append, None, flag)
    assert sim.steps_done == 4 and [r[0] for r in rows] == [0.0, 0.5, 1.0, 1.5, 2.0]


def test_a_variable_step_algorithm_lands_on_the_output_times_and_the_stop():
    """The loop in time: an algorithm that takes at most 0.3 s is asked for at most what is
    left to the next output time (every 0.5 s) and to the stop, and lands on them exactly."""
    from cosim.algorithms import Algorithm
    log, seq = _pair()
    sim = _bare_sim(seq, 0.0, 0.5, 4)
    asked = []

    class Short(Algorithm):
        name, fixed_step = "short", False

        def step(self, t, h_max):
            asked.append((round(t, 12), round(h_max, 12)))
            h = min(0.3, h_max)
            for inst in self.seq:
                inst.set_inputs(self.seq, t)
                inst.step(t, h)
                inst.read_outputs(t)
            return h
    sim.algorithm = Short()
    sim.algorithm.setup(sim)
    rows = []
    sim.run(rows.append, None, ())
    assert [r[0] for r in rows] == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert asked == [(0.0, 0.5), (0.3, 0.2), (0.5, 0.5), (0.8, 0.2), (1.0, 0.5), (1.3, 0.2), (1.5, 0.5), (1.8, 0.2)]
    assert sim.steps_done == 8


def test_profile_is_the_same_run_with_timers(walking_ssd):
    spec = load_system(str(walking_ssd))
    plain = simulate(spec, stop=0.1)
    prof = simulate(spec, stop=0.1, profile=True)
    assert prof.rows == plain.rows and plain.step_cost == {}
    assert list(prof.step_cost) == ["reference", "controller", "plant", "disturbance"]
    assert all(0 < c for c in prof.step_cost.values())
    assert sum(prof.step_cost.values()) * prof.steps < prof.wall_time


def test_explicit_order_is_used_and_changes_the_coupling(walking_ssd):
    spec = load_system(str(walking_ssd))
    default = simulate(spec, stop=0.05)
    same = simulate(spec, stop=0.05, order=["reference", "disturbance", "plant", "controller"])
    other = simulate(spec, stop=0.05, order=["controller", "reference", "disturbance", "plant"])
    assert same.rows == default.rows
    assert other.settings["order"] == ["controller", "reference", "disturbance", "plant"]
    assert other.rows != default.rows and other.rows[0] == default.rows[0]
    jac = simulate(spec, stop=0.05, algorithm="jacobi")
    assert jac.rows != default.rows and jac.settings["algorithm"] == "jacobi"
    with pytest.raises(ConfigError, match="must name every component exactly once"):
        simulate(spec, stop=0.05, order=["plant", "controller"])


def test_allow_unconnected_keeps_start_values_with_a_warning(built_fmus, tmp_path):
    el = f'<ssd:Component name="p" source="{built_fmus}/LegSeaPlant.fmu"/>'
    spec = load_system(_ssd(tmp_path, el, ""))
    with pytest.raises(ConfigError) as ei:
        simulate(spec, stop=0.01, step=1e-3)
    assert ei.value.problems == [
        "input p.U_eq is not connected and has no value (connect it, bind it in the .ssd, --set it, "
        "or allow unconnected inputs)",
        "input p.tau_D is not connected and has no value (connect it, bind it in the .ssd, --set it, "
        "or allow unconnected inputs)"]
    r = simulate(spec, stop=0.01, step=1e-3, allow_unconnected=True)
    assert r.ok and r.warnings == ["input p.U_eq is not connected and has no value; it keeps its start value 0",
                                   "input p.tau_D is not connected and has no value; it keeps its start value 0"]
    z = simulate(spec, stop=0.01, step=1e-3, overrides={"p.U_eq": "0", "p.tau_D": "0"})
    assert z.rows == r.rows and z.warnings == []


def test_an_algebraic_loop_is_warned_about(built_fmus, tmp_path):
    el = (f'<ssd:Component name="c1" source="{built_fmus}/MracBacksteppingController.fmu"/>'
          f'<ssd:Component name="c2" source="{built_fmus}/MracBacksteppingController.fmu"/>')
    con = ('<ssd:Connection startElement="c1" startConnector="U_eq" endElement="c2" endConnector="x1"/>'
           '<ssd:Connection startElement="c2" startConnector="U_eq" endElement="c1" endConnector="x1"/>')
    cs = check_system(load_system(_ssd(tmp_path, el, con)), allow_unconnected=True)
    loops = [w for w in cs.warnings if w.startswith("algebraic loop")]
    assert loops == ["algebraic loop through direct feedthrough: c1.U_eq -> c2.x1 -> c2.U_eq -> c1.x1 -> c1.U_eq; "
                     "it is broken by the stepping order (values one step old)"]
    plain = check_system(load_system(_ssd(tmp_path, el, con.split("/>")[0] + "/>")), allow_unconnected=True)
    assert not [w for w in plain.warnings if w.startswith("algebraic loop")]


@pytest.mark.parametrize("status, raises", [(0, False), (1, False), (2, True), (3, True), (4, True)])
def test_the_call_funnel_checks_every_status(status, raises):
    """Calls outside the hot loop (setup, initialization, setting values) go through _Instance.call."""
    from types import SimpleNamespace
    from cosim.master import StepFailure, _Instance
    from cosim.instance import CALLS
    calls = []

    def fn(c, *args):
        calls.append((c, args))
        return status
    inst = object.__new__(_Instance)
    inst.name, inst.c, inst.logs = "p", "handle", [(3, "p: `D` must be positive,\n  got -1.0")]
    inst.fn = CALLS[False]
    inst.fmu = SimpleNamespace(_functions={"fmi2ExitInitializationMode": fn, "fmi2SetReal": fn})
    var = SimpleNamespace(valueReference=7, type="Real")
    if raises:
        label = {2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal"}[status]
        with pytest.raises(StepFailure) as ei:
            inst.call("fmi2ExitInitializationMode")
        assert str(ei.value) == f"component 'p' failed in fmi2ExitInitializationMode with {label}: " \
                                "p: `D` must be positive, got -1.0"
        with pytest.raises(StepFailure, match="failed in fmi2SetReal with"):
            inst.set_value(var, 0.5)
    else:
        assert inst.call("fmi2ExitInitializationMode") == status
        inst.set_value(var, 0.5)
    c, (vr, n, vals) = calls[-1]
    assert c == "handle" and list(vr) == [7] and n == 1 and list(vals) == [0.5]


def test_the_names_before_the_renames_are_still_accepted():
    """TerminationRequest (was Terminated), Result.ended_by (was .terminated), kind() of a type name
    (was kind_of_type()): the old names give the same things, the latter two with a DeprecationWarning."""
    from types import SimpleNamespace

    from cosim import master
    from cosim.driver import Result
    assert master.Terminated is master.TerminationRequest
    assert [master.kind(t) for t in ("Float64", "Int32", "Enumeration", "Foo")] == ["Real", "Integer", "Enumeration", "Foo"]
    assert master.kind(SimpleNamespace(type="UInt8")) == "Integer"
    with pytest.warns(DeprecationWarning, match="kind_of_type"):
        assert master.kind_of_type("Float32") == "Real"
    r = Result(columns=[], rows=[], status=master.Status.OK, message="", settings={}, components={}, warnings=[],
               wall_time=0.0, steps=0, ended_by={"component": "Stair", "time": 9.0})
    with pytest.warns(DeprecationWarning, match="ended_by"):
        assert r.terminated == {"component": "Stair", "time": 9.0}
