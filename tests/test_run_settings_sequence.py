"""What the master hands the FMUs and when: values before initialization mode, Jacobi's
``refresh=all``, the ``clock`` of fixed-step runs, and the settings a system file's annotation
carries (ours and OMSimulator's). The third-party case that needs all of them is
tests/test_thirdparty.py (embrace); docs/interop.md, "embrace", says why."""
from __future__ import annotations

import pytest

import cosim.instance as instance_mod
from cosim import load_system, simulate
from cosim.errors import ConfigError

pytestmark = pytest.mark.fmu


@pytest.fixture
def calls(monkeypatch):
    """Every FMI call of every in-process instance, as (instance, function name)."""
    log = []
    orig = instance_mod.Instance.call

    def call(self, function, *args, t=None):
        log.append((self.name, function))
        return orig(self, function, *args, t=t)
    monkeypatch.setattr(instance_mod.Instance, "call", call)
    return log


def test_parameters_and_inputs_are_set_before_initialization_mode(walking_ssd, calls):
    """fmpy's and OMSimulator's order (FMI 2.0.4 p. 111: what has initial exact/approx, and
    inputs, may be set in state Instantiated): a Dymola FMU computes what depends on its
    parameters when it enters initialization mode."""
    spec = load_system(str(walking_ssd))
    r = simulate(spec, stop=0.002, overrides={"plant.m": 2.5, "controller.k1": 30.0})
    assert r.ok, r.message
    for name in ("plant", "controller"):
        seq = [f for n, f in calls if n == name]
        enter = seq.index("fmi2EnterInitializationMode")
        setup = seq.index("fmi2SetupExperiment")
        sets = [i for i, f in enumerate(seq) if f.startswith("fmi2Set") and f != "fmi2SetupExperiment"]
        assert sets and all(i < setup < enter for i in sets), (name, seq[:enter + 2])
    # and the values took effect: plant.m = 2.5 changes the run
    base = simulate(spec, stop=0.002)
    assert list(r.rows)[-1] != list(base.rows)[-1]


_SET_INPUTS = instance_mod.Instance.set_inputs


def _set_inputs_counts(monkeypatch, spec, **kw):
    counts = {}
    orig = _SET_INPUTS

    def set_inputs(self, seq, t=None):
        counts[self.name] = counts.get(self.name, 0) + 1
        return orig(self, seq, t)
    monkeypatch.setattr(instance_mod.Instance, "set_inputs", set_inputs)
    r = simulate(spec, **kw)
    assert r.ok, r.message
    return r, counts


def test_refresh_all_updates_every_fmu_after_each_step(walking_ssd, monkeypatch):
    """refresh=true refreshes the FMUs that declare direct feedthrough (the controller, and the
    reference which has no inputs), refresh=all every FMU once, in stepping order, as
    OMSimulator's updateInputs; where every FMU declares its feedthrough truthfully (ours)
    both give the same run."""
    spec = load_system(str(walking_ssd))
    n = 20
    kw = dict(stop=n * 1e-3, algorithm="jacobi")
    r_true, c_true = _set_inputs_counts(monkeypatch, spec, algorithm_options={"refresh": True}, **kw)
    r_all, c_all = _set_inputs_counts(monkeypatch, spec, algorithm_options={"refresh": "all"}, **kw)
    r_off, c_off = _set_inputs_counts(monkeypatch, spec, algorithm_options={"refresh": False}, **kw)
    init = {k: c_off[k] - n for k in c_off}               # the initialization's passes
    assert all(c_all[k] - init[k] == 2 * n for k in c_all), (c_all, init)   # before and after each step
    assert c_true["plant"] - init["plant"] == n              # no feedthrough declared: not refreshed
    assert c_true["controller"] - init["controller"] > n
    assert list(r_all.rows) == list(r_true.rows)
    assert list(r_all.rows) != list(r_off.rows)


def test_refresh_takes_true_false_or_all():
    spec = load_system("scenarios/walking.ssd")
    with pytest.raises(ConfigError, match="option `refresh` must be true, false or all, got 'some'"):
        simulate(spec, stop=0.01, algorithm="jacobi", algorithm_options={"refresh": "some"})
    with pytest.raises(ConfigError, match="'adaptive': option `refresh` must be true or false, got 'all'"):
        simulate(spec, stop=0.01, algorithm="adaptive", algorithm_options={"refresh": "all"})


def test_clock_sum_hands_on_the_running_sum_and_its_float_steps(walking_ssd, monkeypatch):
    """clock sum: t_k+1 = fl(t_k + h), each step fl(t_k+1 - t_k) (OMSimulator's SystemWC);
    grid: t_k = start + k*h and every step exactly h. The recorded times are the FMUs' times."""
    steps = []
    orig = instance_mod.Instance.step

    def step(self, t, h):
        if self.name == "plant":
            steps.append((t, h))
        return orig(self, t, h)
    monkeypatch.setattr(instance_mod.Instance, "step", step)
    spec = load_system(str(walking_ssd))
    n, h = 1200, 1e-3
    r = simulate(spec, stop=n * h, step=h, clock="sum", output_interval=0.1)
    assert r.ok, r.message
    t, want = 0.0, []
    for k in range(n):
        nxt = t + h if k < n - 1 else n * h                   # the last step ends on stop
        want.append((t, nxt - t))
        t = nxt
    assert steps == want
    assert any(hk != h for _, hk in steps)                  # the float steps are not all h
    times = [row[0] for row in r.rows]
    assert times[10] == want[1000][0] == 1.0000000000000007
    assert times[-1] == n * h and want[-1][0] + h != n * h  # the sum overshoots; the last step ends on stop
    steps.clear()
    g = simulate(spec, stop=n * h, step=h, clock="grid", output_interval=0.1)
    assert steps == [(k * h, h) for k in range(n)]
    assert [row[0] for row in g.rows][-1] == n * h


def test_clock_needs_a_fixed_step_algorithm_and_a_known_name():
    spec = load_system("scenarios/walking.ssd")
    with pytest.raises(ConfigError, match="`clock` sum needs a fixed-step algorithm; 'adaptive'"):
        simulate(spec, stop=0.01, algorithm="adaptive", clock="sum")
    with pytest.raises(ConfigError, match="`clock` must be one of grid, sum, got 'wall'"):
        simulate(spec, stop=0.01, clock="wall")


def _with_annotation(tmp_path, walking_ssd, settings, extra=""):
    text = walking_ssd.read_text().replace('<cosim:Settings stepSize="0.001" algorithm="gauss-seidel"/>',
                                           settings)
    assert settings in text
    text = text.replace("</ssd:System>", extra + "</ssd:System>", 1) if extra else text
    p = tmp_path / "annotated.ssd"
    p.write_text(text)
    return p


def test_the_annotation_carries_tolerance_clock_and_the_algorithms_options(tmp_path, walking_ssd):
    p = _with_annotation(tmp_path, walking_ssd, '<cosim:Settings stepSize="0.002" algorithm="jacobi" '
                         'algorithmOptions="refresh=all, order=1" tolerance="1e-5" clock="sum"/>')
    spec = load_system(str(p))
    assert (spec.step_size, spec.algorithm, spec.algorithm_options, spec.tolerance, spec.clock) == \
        (0.002, "jacobi", {"refresh": "all", "order": 1}, 1e-5, "sum")
    r = simulate(spec, stop=0.02)
    assert r.ok, r.message
    assert r.settings["algorithm_options"]["refresh"] == "all" and r.settings["algorithm_options"]["order"] == 1
    assert r.settings["tolerance"] == 1e-5 and r.settings["clock"] == "sum"
    # the command line wins, option by option; another algorithm does not get the file's options
    r = simulate(spec, stop=0.02, algorithm_options={"order": 0}, clock="grid", tolerance=1e-3)
    assert r.settings["algorithm_options"]["refresh"] == "all" and r.settings["algorithm_options"]["order"] == 0
    assert r.settings["tolerance"] == 1e-3 and "clock" not in r.settings
    r = simulate(spec, stop=0.02, algorithm="gauss-seidel")
    assert r.ok and "refresh" not in r.settings.get("algorithm_options", {})


def test_a_bad_annotation_value_is_named(tmp_path, walking_ssd):
    p = _with_annotation(tmp_path, walking_ssd, '<cosim:Settings stepSize="0.001" clock="fast" '
                         'algorithmOptions="refresh" tolerance="tight"/>')
    with pytest.raises(ConfigError) as e:
        load_system(str(p))
    msg = str(e.value)
    assert "clock must be one of grid, sum, got 'fast'" in msg
    assert "algorithmOptions 'refresh': expected KEY=VALUE" in msg
    assert "tolerance='tight' is not a number" in msg


def test_omsimulators_fixed_step_master_gives_the_step_but_not_its_tolerance(tmp_path, walking_ssd):
    """A file OMSimulator wrote carries its master's settings in its own annotation (ours carry
    one too, for OMSimulator): its step is read where neither ours nor libcosim's gives one;
    its relative tolerance is OMSimulator's setting, not taken (ours: ``tolerance``)."""
    spec = load_system(str(_with_annotation(tmp_path, walking_ssd, '<cosim:Settings algorithm="gauss-seidel"/>')))
    assert (spec.step_size, spec.tolerance) == (0.001, None)    # libcosim's baseStepSize comes first
    text = walking_ssd.read_text().replace('<cosim:Settings stepSize="0.001" algorithm="gauss-seidel"/>',
                                           '<cosim:Settings algorithm="gauss-seidel"/>')
    text = text.replace('description="oms-ma" stepSize="0.001"', 'description="oms-ma" stepSize="0.004"')
    text = text.replace('baseStepSize="0.001"', 'baseStepSize=""')       # libcosim's annotation: none
    assert 'stepSize="0.004"' in text and 'baseStepSize=""' in text
    p = tmp_path / "oms_step.ssd"
    p.write_text(text)
    spec = load_system(str(p))
    assert (spec.step_size, spec.tolerance) == (0.004, None)
    assert not any("org.openmodelica" in w for w in spec.warnings)
    r = simulate(spec, stop=0.02)
    assert r.ok and r.settings["step"] == 0.004 and "tolerance" not in r.settings
